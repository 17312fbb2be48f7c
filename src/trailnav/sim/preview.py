"""Contact sheets of rendered frames beside their labels, for people to look at.

:func:`render_preview` draws frames from random poses along several seeds' trails;
:func:`render_meadow_preview` writes ``docs/images/sim_meadow.png``: a worn narrow trail with
grass over its edges, a trail the colour of the dry grass beside it, a two-track trail, a
trail seen from beside it at an angle, a fork, and ground with no trail, each beside its
labels in the paper's colours (:func:`colorize_labels`). It draws :data:`FORK_CASES` too:
routes with Y-forks (:mod:`~trailnav.sim.forks`), seen from before the fork.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from trailnav.camera import Camera
from trailnav.config import CameraConfig
from trailnav.config.forks import parse_intent
from trailnav.sim.city import CITY_TRAIL
from trailnav.sim.config import RenderConfig, SceneConfig, TrailConfig
from trailnav.sim.forks import route_network
from trailnav.sim.meadow import side_trails
from trailnav.sim.raster import U8
from trailnav.sim.renderer import Renderer
from trailnav.sim.scene import build_scene
from trailnav.sim.trail import Trail
from trailnav.types import CLASS_COLORS_RGB

__all__ = [
    "FORK_CASES",
    "MEADOW_CASES",
    "PreviewCase",
    "colorize_labels",
    "render_meadow_preview",
    "render_preview",
]

_NARROW = TrailConfig(length_m=30.0, min_width_m=0.3, max_width_m=0.55, raggedness_m=0.03)
_MEADOW = SceneConfig(look="photo", natural_surfaces=True, edge_overgrowth_m=0.08)


@dataclass(frozen=True)
class PreviewCase:
    """One cell of the sheet: a scene, and where its camera stands.

    Attributes:
        name: what the cell shows.
        trail: the trail's configuration.
        scene: the scene's configuration.
        seed: trail and scene seed.
        s_m: arc length of the camera; negative: this far before the first fork (``forks``)
            or branch trail (``side_trails``).
        lateral_m: offset from the centreline, left positive.
        yaw_deg: the camera's turn away from the trail's direction.
        height_m, pitch_deg: the camera's mount.
        branch: the intent that picks the route at the forks of ``scene.forks``.
    """

    name: str
    trail: TrailConfig
    scene: SceneConfig
    seed: int
    s_m: float = 6.0
    lateral_m: float = 0.0
    yaw_deg: float = 0.0
    height_m: float = 0.5
    pitch_deg: float = 15.0
    branch: str = ""


MEADOW_CASES = (
    PreviewCase("worn trail, grass over its edges", _NARROW, _MEADOW, seed=11, height_m=0.4),
    PreviewCase(
        "the colour of the dry grass",
        _NARROW,
        replace(_MEADOW, trail_grass_blend=0.8),
        seed=4,
        height_m=0.7,
    ),
    PreviewCase(
        "two-track",
        replace(_NARROW, min_width_m=1.3, max_width_m=1.7),
        replace(_MEADOW, two_track=True, edge_overgrowth_m=0.04),
        seed=8,
        height_m=0.6,
    ),
    PreviewCase(
        "seen from beside it, yawed 45 deg",
        replace(_NARROW, max_width_m=0.6),
        _MEADOW,
        seed=3,
        lateral_m=1.2,
        yaw_deg=-45.0,
        height_m=0.8,
    ),
    PreviewCase("a fork", _NARROW, replace(_MEADOW, side_trails=1), seed=6, s_m=-3.0),
    PreviewCase("no trail", _NARROW, replace(_MEADOW, no_trail=True), seed=9, height_m=0.9),
)
_FORKED = replace(_NARROW, length_m=40.0)
FORK_CASES = tuple(
    PreviewCase(
        f"a Y-fork: the route goes {branch}",
        _FORKED,
        replace(_MEADOW, forks=1),
        seed=6,
        s_m=-2.5,
        height_m=0.6,
        pitch_deg=20.0,
        branch=branch,
    )
    for branch in ("left", "right")
)


def render_meadow_preview(
    out_png: str,
    cases: tuple[PreviewCase, ...] = MEADOW_CASES,
    width_px: int = 256,
    height_px: int = 192,
) -> U8:
    """Write the sheet (two cells a row, each frame beside its labels) and return it as RGB."""
    cells = []
    for c in cases:
        network = route_network(c.seed, c.trail, c.scene, parse_intent(c.branch))
        trail = network.route
        scene = build_scene(trail, c.scene, c.seed)
        s = c.s_m
        if s < 0:  # before the first fork or branch
            if network.forks:
                s += network.forks[0].s_m
            else:
                s += side_trails(trail, c.scene, c.seed)[0].s_branch_m
        cam = Camera.from_config(CameraConfig(height_m=c.height_m, pitch_deg=c.pitch_deg))
        r = Renderer(scene, cam, RenderConfig(width_px=width_px, height_px=height_px))
        x, y, yaw = trail.pose_at(s, c.lateral_m)
        f = r.render((x, y, yaw + math.radians(c.yaw_deg)), t_s=1.0, speed_m_s=0.3)
        assert f.image is not None
        cells.append(np.concatenate([f.image, colorize_labels(f.labels)], 1))
    if len(cells) % 2:
        cells.append(np.zeros_like(cells[0]))
    sheet = np.concatenate(
        [np.concatenate(cells[i : i + 2], 1) for i in range(0, len(cells), 2)], 0
    )
    cv2.imwrite(out_png, cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    return sheet


def colorize_labels(labels: U8) -> U8:
    """Class map (H, W) -> RGB image in the paper's colours (ignore / unknown: black)."""
    lut = np.zeros((256, 3), np.uint8)
    for k, c in enumerate(CLASS_COLORS_RGB):
        lut[k] = c
    return lut[labels]


def render_preview(
    out_png: str,
    domain: str = "garden",
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4, 5),
    width_px: int = 320,
    height_px: int = 240,
    trail_length_m: float = 40.0,
) -> U8:
    """Write a contact sheet of rendered frames with their labels (for people to look at).

    Each cell shows a frame from a random pose along a different seed's trail (random speed,
    camera height and pitch) and, beside it, its labels in the paper's colours.

    Args:
        out_png: where to write the PNG.
        domain: "garden" or "city".
        seeds: one cell per seed.
        width_px, height_px: size of each frame.
        trail_length_m: garden trail length (shorter builds faster).

    Returns:
        The sheet as an RGB array.
    """
    cells = []
    for seed in seeds:
        rng = np.random.default_rng([seed, 0x9E11])
        tcfg = CITY_TRAIL if domain == "city" else TrailConfig(length_m=trail_length_m)
        trail = Trail(tcfg, seed)
        scene = build_scene(trail, SceneConfig(domain=domain), seed)  # type: ignore[arg-type]
        cam_cfg = CameraConfig(
            height_m=float(
                rng.uniform(0.25, 0.45) if domain == "garden" else rng.uniform(0.3, 1.4)
            ),
            pitch_deg=float(rng.uniform(10, 25) if domain == "garden" else rng.uniform(2, 15)),
        )
        r = Renderer(
            scene, Camera.from_config(cam_cfg), RenderConfig(width_px=width_px, height_px=height_px)
        )
        s = float(rng.uniform(0.1, 0.85) * trail.length_m)
        lat = float(rng.uniform(-0.2, 0.2)) * (8.0 if domain == "city" else 1.0)
        x, y, yaw = trail.pose_at(s, lat)
        yaw += float(rng.uniform(-0.25, 0.25))
        f = r.render(
            (x, y, yaw), t_s=float(rng.uniform(0, 10)), speed_m_s=float(rng.uniform(0.0, 1.0))
        )
        assert f.image is not None
        cells.append(np.concatenate([f.image, colorize_labels(f.labels)], 1))
    cols = 2
    while len(cells) % cols:
        cells.append(np.zeros_like(cells[0]))
    rows = [np.concatenate(cells[i : i + cols], 1) for i in range(0, len(cells), cols)]
    sheet = np.concatenate(rows, 0)
    cv2.imwrite(out_png, cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    return sheet
