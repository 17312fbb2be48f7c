"""Benchmarks (``trailnav bench``): each figure with a baseline measured in the same process.

- :mod:`trailnav.bench.planner`: the navigation stack per frame, and the whole pipeline.
- :mod:`trailnav.bench.segment`: the segmenters (ONNX Runtime fp32 / int8, torch).
- :mod:`trailnav.bench.sim`: the simulator's renderer.
- :mod:`trailnav.bench.ros1`, :mod:`trailnav.bench.ros2`: camera image published to Twist
  received, through the ROS 1 and ROS 2 nodes; :mod:`trailnav.bench.latency`: what both share.
  They import ROS inside the functions that use it.
"""
