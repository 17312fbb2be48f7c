"""Benchmarks (``trailnav bench``): each figure with a baseline measured in the same process.

- :mod:`trailnav.bench.planner`: the navigation stack per frame, and the whole pipeline.
- :mod:`trailnav.bench.segment`: the segmenters (ONNX Runtime fp32 / int8, torch).
- :mod:`trailnav.bench.sim`: the simulator's renderer.

The ROS benchmarks live in :mod:`trailnav.ros` (only that package imports ROS).
"""
