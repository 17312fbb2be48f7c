r"""The picture of a fork in the simulator with both branches drawn (docs/images/sim_fork.png).

A route with one Y-fork (``trailnav.sim.preview.FORK_CASES``: the route goes left) seen from
1.5 m and from 0.6 m before the fork with the photographic look; beside each frame, its exact
labels with what the trail geometry sees there (:class:`~trailnav.navigation.geometry.
TrailGeometry` with the fork settings): each branch's midpoints on the ground (rebuilt from the
branch's own edge where the trunk widens into both), the left branch in cyan and the right in
magenta, the branch the intent ``left`` takes drawn thick, and each branch's direction. Run
from the repository root with the project's environment::

    PYTHONPATH=src .venv/bin/python tools/fork_picture.py --out docs/images/sim_fork.png
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from trailnav.camera import Camera
from trailnav.config import CameraConfig, ForkConfig, GeometryConfig, parse_intent
from trailnav.navigation.geometry import TrailGeometry
from trailnav.sim.config import RenderConfig
from trailnav.sim.forks import route_network
from trailnav.sim.preview import FORK_CASES, colorize_labels
from trailnav.sim.renderer import Renderer
from trailnav.sim.scene import build_scene

COLOURS = ((0, 230, 255), (255, 0, 230))  # RGB: left branch cyan, right branch magenta


def cell(before_m: float, width: int, height: int) -> np.ndarray:
    """The frame and its labels with the branches drawn, ``before_m`` before the fork."""
    case = FORK_CASES[0]
    scene_cfg = replace(case.scene, look="photo")
    network = route_network(case.seed, case.trail, scene_cfg, parse_intent(case.branch))
    scene = build_scene(network.route, scene_cfg, case.seed)
    cam = Camera.from_config(CameraConfig(height_m=case.height_m, pitch_deg=case.pitch_deg))
    r = Renderer(scene, cam, RenderConfig(width_px=width, height_px=height))
    x, y, yaw = network.route.pose_at(network.forks[0].s_m - before_m)
    f = r.render((x, y, yaw), t_s=1.0, speed_m_s=0.3)
    assert f.image is not None
    labels = colorize_labels(f.labels)
    geometry = TrailGeometry(GeometryConfig(), cam, ForkConfig())
    seen = geometry.observe(f.labels)
    n = len(seen.branches)
    for i in range(n):
        obs = geometry.observe(f.labels, choose=lambda b, i=i: i)
        colour = COLOURS[0] if i == 0 else COLOURS[1]
        thick = 3 if i == 0 else 1  # the intent "left" takes the leftmost branch
        mids = obs.mid_body_m[obs.ground_valid]  # on the ground (rebuilt where an edge is not
        uv, ok = cam.scaled_to(width, height).ground_to_pixel(mids[:, 0], mids[:, 1])  # seen)
        for u, v in uv[ok]:
            cv2.circle(labels, (round(u), round(v)), thick, colour, -1)
        b = seen.branches[i]
        text = f"{'left' if i == 0 else 'right'}: {math.degrees(b.direction_rad):+.0f} deg"
        cv2.putText(labels, text, (6, 16 + 16 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1)
    if not n:
        cv2.putText(labels, "no fork seen", (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255,) * 3)
    cv2.putText(
        f.image, f"{before_m:g} m before the fork", (6, height - 8),
        cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1,
    )  # fmt: skip
    return np.concatenate([f.image, labels], 1)


def main() -> None:
    """Render the two cells one above the other and write the PNG."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("docs/images/sim_fork.png"))
    args = p.parse_args()
    sheet = np.concatenate([cell(1.5, 320, 240), cell(0.6, 320, 240)], 0)
    cv2.imwrite(str(args.out), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
