"""Meadow and forest trails: grass over the edges, two tracks, branch trails.

The garden's trail (:mod:`~trailnav.sim.garden`) takes these from its
:class:`~trailnav.sim.config.SceneConfig`; each is off by default.

- :func:`side_trails` (``side_trails``): branch trails leaving the trail at 25-80 deg, each a
  :class:`~trailnav.sim.trail.Trail` of its own (8-20 m, at most the trail's width) turned and
  moved to its branch point, so a fork or a crossing is in view. Geometry: they are labelled
  traversable like the trail.
- :func:`overgrowth` (``edge_overgrowth_m``): tufts of grass reaching over the trail's edges,
  from nothing to ``edge_overgrowth_m`` into the trail, varying at 0.25 m and 6 cm scales.
  Geometry: the covered ground is cut out of the trail mask (labelled untraversable), and the
  look paints grass over exactly that mask.
- :func:`centre_strip` (``two_track``): the strip of grass between two worn tracks, ragged and
  ``centre_strip_fraction`` of the corridor's smooth width. Look only: the whole corridor stays
  traversable (the convention in docs/simulator.md).

Each uses its own random stream of the scene seed, so turning one on changes nothing else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from trailnav.sim import textures as tx
from trailnav.sim.config import SceneConfig, TrailConfig
from trailnav.sim.raster import F64, U8, _rng
from trailnav.sim.trail import Trail, smooth_noise

__all__ = ["SideTrail", "branch_config", "centre_strip", "overgrowth", "side_trails"]


@dataclass(frozen=True, eq=False)
class SideTrail:
    """A branch trail in world coordinates.

    Attributes:
        xy: (N, 2) centreline, from the branch point outwards.
        polygon: (2N, 2) ragged outline.
        max_half_width_m: its largest ragged half width.
        s_branch_m: arc length on the main trail where it leaves it.
    """

    xy: F64
    polygon: F64
    max_half_width_m: float
    s_branch_m: float


def branch_config(
    main: TrailConfig,
    rng: np.random.Generator,
    kinks: tuple[tuple[float, ...], ...] = (),
    length_m: float | None = None,
) -> TrailConfig:
    """A branch trail of ``main``: 8-20 m or ``length_m``, its raggedness, at most its width.

    It has ``main``'s curvature; ``rng`` gives the same draws whatever ``length_m``.
    """
    w_max = max(main.max_width_m * rng.uniform(0.6, 1.0), main.min_width_m)
    drawn_m = rng.uniform(8.0, 20.0)
    return TrailConfig(
        length_m=drawn_m if length_m is None else length_m,
        min_width_m=min(main.min_width_m, w_max),
        max_width_m=w_max,
        raggedness_m=main.raggedness_m,
        curvature_std_1_m=main.curvature_std_1_m,
        max_curvature_1_m=main.max_curvature_1_m,
        straight_start_m=1.0,
        kinks=kinks,
    )


def side_trails(trail: Trail, cfg: SceneConfig, seed: int) -> tuple[SideTrail, ...]:
    """The branch trails of a scene (none without ``cfg.side_trails`` or with ``no_trail``)."""
    if cfg.no_trail or cfg.side_trails == 0 or cfg.domain != "garden":
        return ()
    rng = _rng(seed, 95)
    main = trail.cfg
    out = []
    for _ in range(cfg.side_trails):
        s_b = rng.uniform(min(3.0, 0.2 * trail.length_m), 0.85 * trail.length_m)
        turn = (1.0 if rng.random() < 0.5 else -1.0) * math.radians(rng.uniform(25.0, 80.0))
        st = Trail(branch_config(main, rng), seed=int(rng.integers(0, 2**31 - 1)))
        x, y, yaw = trail.pose_at(s_b)
        c, s = math.cos(yaw + turn), math.sin(yaw + turn)
        rot = np.array([[c, -s], [s, c]])
        shift = np.array([x, y])
        half = max(float(st.half_width_left_m.max()), float(st.half_width_right_m.max()))
        out.append(SideTrail(st.xy @ rot.T + shift, st.polygon() @ rot.T + shift, half, s_b))
    return tuple(out)


def overgrowth(trav: U8, cfg: SceneConfig, seed: int, res_m: float) -> U8 | None:
    """Anti-aliased mask (255: grass covers the trail) of the tufts over the trail's edges.

    Args:
        trav: (H, W) anti-aliased trail mask (255 trail).
        cfg: the scene configuration (``edge_overgrowth_m``).
        seed: the scene seed.
        res_m: raster cell size.

    Returns:
        The (H, W) uint8 cover mask, or None without overgrowth.
    """
    reach_m = cfg.edge_overgrowth_m
    if reach_m <= 0 or cfg.no_trail:
        return None
    rng = _rng(seed, 96)
    inside = (trav >= 128).astype(np.uint8)
    dist = cv2.distanceTransform(inside, cv2.DIST_L2, 5) * np.float32(res_m)  # m to the edge
    shape = (int(trav.shape[0]), int(trav.shape[1]))
    coarse = tx.value_noise(rng, shape, 0.25 / res_m, 2)
    fine = tx.value_noise(rng, shape, 0.06 / res_m, 1)
    t = np.clip((0.7 * coarse + 0.3 * fine - 0.3) / 0.55, 0.0, 1.0)
    reach = reach_m * t
    cover = np.clip((reach - dist) / res_m + 0.5, 0.0, 1.0) * (reach > 0)
    return (cover * 255.0 + 0.5).astype(np.uint8)


def centre_strip(trail: Trail, cfg: SceneConfig, seed: int) -> F64 | None:
    """World polygon (2N, 2) of the grass strip between the two tracks, or None."""
    if not cfg.two_track or cfg.no_trail:
        return None
    rng = _rng(seed, 97)
    n = len(trail.s_m)
    half = 0.5 * cfg.centre_strip_fraction * trail.width_m
    rag = [
        0.03 * np.tanh(smooth_noise(rng, n, trail.step_m, 0.4)),
        0.03 * np.tanh(smooth_noise(rng, n, trail.step_m, 0.4)),
    ]
    nrm = np.stack([-np.sin(trail.heading_rad), np.cos(trail.heading_rad)], 1)
    left = trail.xy + nrm * np.maximum(half + rag[0], 0.03)[:, None]
    right = trail.xy - nrm * np.maximum(half + rag[1], 0.03)[:, None]
    return np.concatenate([left, right[::-1]])
