"""What ``trailnav generate`` renders: its configuration, scene plans and frame poses.

:class:`GenerateConfig` says what to write; :func:`_scene_plan` turns (config, scene index)
into the randomised trail, scene, render and trot configurations and cameras of one scene
(plain data, recorded in the manifest), and :func:`_pose_sample` draws each frame's pose,
speed and time. Every draw comes from a generator seeded by ``(seed, scene index, stream)``,
and the meadow trails, views from beside the trail and negative scenes draw from streams of
their own, so with those options at 0 the files are those of a configuration without them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from trailnav.config import (
    check_bool,
    check_choice,
    check_fields,
    check_int,
    check_nonnegative,
    check_number,
    check_probability,
)
from trailnav.errors import ConfigError
from trailnav.sim.city import CITY_TRAIL
from trailnav.sim.config import RenderConfig, SceneConfig, TrailConfig, TrotConfig

__all__ = ["GenerateConfig"]


@dataclass(frozen=True)
class GenerateConfig:
    """What ``trailnav generate`` writes.

    Attributes:
        domain: ``garden`` (images + box labels + full labels) or ``city`` (Cityscapes tree).
        look: the garden's look, ``procedural`` or ``photo`` (real ground photographs and
            panorama skies; cameras from 0.25 to 1.5 m high, pitched 0-25 deg, as robots and
            hand-held photos see trails). See :class:`~trailnav.sim.config.SceneConfig`.
        n: number of frames.
        seed: the seed everything follows from.
        width_px, height_px: image size.
        speeds_m_s: forward speeds; each frame draws uniformly between the smallest and the
            largest (one value: that speed). Trot disturbance and motion blur grow with it.
        box_format: garden only: ``voc``, ``coco`` or ``yolo``.
        split, city: city only: the Cityscapes split and city folder names.
        frames_per_scene: frames rendered from one scene (building a scene costs about as much
            as rendering 50 frames, so this amortises it; fewer gives more variety).
        cameras_per_scene: camera jitters per scene (frames are split among them).
        min_box_fraction, max_box_fraction: garden boxes cover this fraction of each image
            (frames with too little visible trail are re-drawn).
        max_boxes: most path boxes per image.
        negative_boxes: garden only: also label some untraversable (``grass``) and ``sky``
            pixels with boxes (beyond the paper's path-only labels; see :func:`negative_boxes`).
        randomize: domain randomisation of scenes and cameras (off: default configs).
        assets: garden photo look: the split of the shipped panoramas and ground photographs
            (``all``, ``train`` or ``heldout``; see :mod:`trailnav.sim.photo`).
        site: garden photo look: every scene is this one place (``SceneConfig.site``: the
            same panorama and ground photographs), else (None) each scene draws its own.
        negative_fraction: garden: this fraction of the frames (rounded to whole frames) shows
            ground with no trail at all (meadows, lawns, forest floors; every ground pixel
            untraversable). They have no path boxes (``negative_boxes`` still adds grass and
            sky boxes) and are rendered from scenes of their own.
        meadow_fraction: garden: this fraction of the trail scenes (drawn per scene) are
            meadow and forest trails: worn dirt trails 0.25-0.6 m wide with grass over their
            edges, or (one in three) two-track trails 1.2-2.0 m wide with grass between the
            tracks; unpaved surfaces, some tinted close to the grass, some with branch trails.
        off_trail_fraction: garden: this fraction of the trail frames (drawn per frame) is
            seen from beside the trail, 0.15-2.5 m beyond its edge, yawed 20-70 deg towards it
            (looking along it or back along it).
        camera: every frame through this camera, ``(height_m, pitch_deg, hfov_deg)`` (height
            above the ground, pitch down, horizontal field of view; roll 0, the trot still
            tilts it), e.g. a robot's own; the scene plans are those without it, poses are
            drawn as ever (None: each scene draws its cameras).
        workers: worker processes (scenes are rendered in parallel; same files either way;
            0 counts as 1).
    """

    domain: Literal["garden", "city"] = "garden"
    look: Literal["procedural", "photo"] = "procedural"
    n: int = 100
    seed: int = 0
    width_px: int = 320
    height_px: int = 240
    speeds_m_s: tuple[float, ...] = (0.2, 1.0)
    box_format: Literal["voc", "coco", "yolo"] = "voc"
    split: str = "train"
    city: str = "sim"
    frames_per_scene: int = 40
    cameras_per_scene: int = 4
    min_box_fraction: float = 0.05
    max_box_fraction: float = 0.5
    max_boxes: int = 4
    negative_boxes: bool = False
    randomize: bool = True
    workers: int = 1
    assets: Literal["all", "train", "heldout"] = "all"
    site: int | None = None
    negative_fraction: float = 0.0
    meadow_fraction: float = 0.0
    off_trail_fraction: float = 0.0
    camera: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        check_choice("domain", self.domain, ("garden", "city"))
        check_choice("look", self.look, ("procedural", "photo"))
        check_choice("box_format", self.box_format, ("voc", "coco", "yolo"))
        check_fields(
            self,
            lambda n, v: check_int(n, v, lo=1),
            "n",
            "frames_per_scene",
            "cameras_per_scene",
            "max_boxes",
        )
        check_int("workers", self.workers, lo=0)
        check_int("width_px", self.width_px, lo=32)
        check_int("height_px", self.height_px, lo=24)
        check_int("seed", self.seed, lo=0)
        if not (isinstance(self.speeds_m_s, tuple) and self.speeds_m_s):
            raise ConfigError(
                f"expected at least one speed, got {self.speeds_m_s!r}", path="speeds_m_s"
            )
        for i, v in enumerate(self.speeds_m_s):
            check_nonnegative(f"speeds_m_s[{i}]", v)
        check_number("min_box_fraction", self.min_box_fraction, 0.0, 1.0, lo_open=True)
        check_number(
            "max_box_fraction",
            self.max_box_fraction,
            self.min_box_fraction,
            1.0,
            hint=f"at least min_box_fraction {self.min_box_fraction!r}",
        )
        check_fields(self, check_bool, "negative_boxes", "randomize")
        check_choice("assets", self.assets, ("all", "train", "heldout"))
        if self.site is not None:
            check_int("site", self.site, lo=0)
        check_fields(
            self, check_probability, "negative_fraction", "meadow_fraction", "off_trail_fraction"
        )
        if self.camera is not None:
            if not (isinstance(self.camera, tuple) and len(self.camera) == 3):
                raise ConfigError(
                    f"expected (height_m, pitch_deg, hfov_deg), got {self.camera!r}", path="camera"
                )
            height, pitch, hfov = self.camera
            check_number("camera[0]", height, 0.05, 3.0, unit="m", hint="the height")
            check_number("camera[1]", pitch, -10.0, 60.0, unit="deg", hint="the pitch down")
            check_number("camera[2]", hfov, 20.0, 170.0, unit="deg", hint="the field of view")
        if self.domain == "city" and self.negative_fraction > 0:
            raise ConfigError(
                "negative frames exist in the garden only; use --domain garden",
                path="negative_fraction",
            )


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _scene_plan(cfg: GenerateConfig, k: int, negative: bool = False) -> dict[str, Any]:
    """Randomised configs of scene ``k`` (plain data, recorded in the manifest).

    ``negative`` makes it a scene without a trail (``SceneConfig.no_trail``).
    """
    rng = np.random.default_rng([cfg.seed, k, 0xDA7A])
    r = cfg.randomize
    meadow = False
    if cfg.domain == "garden":
        trail = TrailConfig(length_m=30.0)
        scene = SceneConfig(domain="garden", look=cfg.look, assets=cfg.assets, site=cfg.site)
        if r:
            wmin = _u(rng, 0.5, 1.1)
            trail = dataclasses.replace(
                trail,
                min_width_m=wmin,
                max_width_m=min(wmin + _u(rng, 0.2, 1.2), 2.2),
                raggedness_m=_u(rng, 0.01, 0.1),
                curvature_std_1_m=_u(rng, 0.06, 0.25),
            )
            scene = dataclasses.replace(
                scene,
                occluder_density_per_m=_u(rng, 0.05, 0.8),
                occluder_clearance_m=_u(rng, 0.05, 0.5),
                background_trees_per_100m2=_u(rng, 0.0, 3.0),
                shadows=bool(rng.random() < 0.75),
                shadow_rate_per_m=_u(rng, 0.04, 0.3),
                shadow_strength=_u(rng, 0.3, 0.8),
                trail_coloured_grass=bool(rng.random() < 0.7),
                grass_patch_rate_per_m=_u(rng, 0.02, 0.2),
                lighting_variation=_u(rng, 0.2, 1.0),
                haze_distance_m=_u(rng, 25.0, 150.0),
            )
        if negative:
            scene = dataclasses.replace(scene, no_trail=True)
        elif cfg.meadow_fraction > 0:
            # a stream of its own, so the other scenes are the same with any meadow_fraction
            mrng = np.random.default_rng([cfg.seed, k, 0x3EAD0])
            meadow = bool(mrng.random() < cfg.meadow_fraction)
            if meadow:
                trail, scene = _meadow_plan(trail, scene, mrng)
    else:
        trail = dataclasses.replace(CITY_TRAIL, length_m=60.0)
        scene = SceneConfig(domain="city")
        if r:
            scene = dataclasses.replace(
                scene,
                road_width_m=_u(rng, 5.0, 10.0),
                sidewalk_width_m=_u(rng, 1.5, 4.0),
                car_density_per_m=_u(rng, 0.0, 0.16),
                shadows=bool(rng.random() < 0.6),
                lighting_variation=_u(rng, 0.2, 1.0),
                haze_distance_m=_u(rng, 40.0, 200.0),
            )
    render = RenderConfig(width_px=cfg.width_px, height_px=cfg.height_px)
    trot = TrotConfig()
    if r:
        render = dataclasses.replace(
            render,
            noise_std=_u(rng, 0.5, 5.0),
            exposure_jitter=_u(rng, 0.0, 0.08),
            detail=bool(rng.random() < 0.9),
        )
        trot = dataclasses.replace(
            trot,
            blur_px_per_m_s=_u(rng, 2.0, 10.0),
            bob_m_per_m_s=_u(rng, 0.005, 0.02),
            pitch_deg_per_m_s=_u(rng, 1.0, 3.5),
            roll_deg_per_m_s=_u(rng, 1.0, 4.0),
        )
    cameras = []
    for _ in range(cfg.cameras_per_scene):
        if not r:
            cameras.append({"hfov_deg": 69.0, "height_m": 0.30, "pitch_deg": 20.0, "roll_deg": 0.0})
        elif cfg.domain == "garden" and cfg.look == "photo":
            cameras.append(
                {
                    "hfov_deg": _u(rng, 58.0, 90.0),
                    "height_m": _u(rng, 0.25, 1.5),
                    "pitch_deg": _u(rng, 0.0, 25.0),
                    "roll_deg": _u(rng, -4.0, 4.0),
                }
            )
        elif cfg.domain == "garden":
            cameras.append(
                {
                    "hfov_deg": _u(rng, 58.0, 90.0),
                    "height_m": _u(rng, 0.2, 0.45),
                    "pitch_deg": _u(rng, 10.0, 30.0),
                    "roll_deg": _u(rng, -3.0, 3.0),
                }
            )
        else:  # robot-like and car-like (Cityscapes) viewpoints
            hgt = _u(rng, 0.25, 1.4)
            cameras.append(
                {
                    "hfov_deg": _u(rng, 58.0, 90.0),
                    "height_m": hgt,
                    "pitch_deg": _u(rng, 4.0, 14.0) if hgt > 0.8 else _u(rng, 8.0, 25.0),
                    "roll_deg": _u(rng, -3.0, 3.0),
                }
            )
    if cfg.camera is not None:  # drawn above all the same, so the scenes are those without it
        height, pitch, hfov = cfg.camera
        fixed = {"hfov_deg": hfov, "height_m": height, "pitch_deg": pitch, "roll_deg": 0.0}
        cameras = [dict(fixed) for _ in cameras]
    extra: dict[str, Any] = {"negative": True} if negative else {}
    if meadow:
        extra["meadow"] = True
    return {
        **extra,
        "scene_index": k,
        "scene_seed": int(rng.integers(0, 2**31 - 1)),
        "trail": dataclasses.asdict(trail),
        "scene": dataclasses.asdict(scene),
        "render": dataclasses.asdict(render),
        "trot": dataclasses.asdict(trot),
        "cameras": cameras,
    }


def _meadow_plan(
    trail: TrailConfig, scene: SceneConfig, rng: np.random.Generator
) -> tuple[TrailConfig, SceneConfig]:
    """A meadow or forest trail: a worn narrow dirt trail, or (one in three) a two-track."""
    two_track = bool(rng.random() < 1.0 / 3.0)
    if two_track:
        wmin = _u(rng, 1.2, 1.6)
        wmax = min(wmin + _u(rng, 0.1, 0.4), 2.0)
        rag, grow = _u(rng, 0.01, 0.04), _u(rng, 0.02, 0.06)
    else:
        wmin = _u(rng, 0.25, 0.45)
        wmax = min(wmin + _u(rng, 0.05, 0.3), 0.6)
        rag, grow = _u(rng, 0.01, 0.04), _u(rng, 0.03, 0.12)
    trail = dataclasses.replace(trail, min_width_m=wmin, max_width_m=wmax, raggedness_m=rag)
    scene = dataclasses.replace(
        scene,
        edge_overgrowth_m=grow,
        two_track=two_track,
        centre_strip_fraction=_u(rng, 0.3, 0.55),
        trail_grass_blend=_u(rng, 0.5, 0.9) if rng.random() < 0.4 else 0.0,
        side_trails=int(rng.integers(1, 3)) if rng.random() < 0.35 else 0,
        natural_surfaces=True,
        occluder_density_per_m=scene.occluder_density_per_m * 0.6,
    )
    return trail, scene


def _pose_sample(
    cfg: GenerateConfig,
    trail: Any,
    scene_cfg: Any,
    rng: np.random.Generator,
    view_rng: np.random.Generator | None = None,
) -> dict[str, float]:
    """A frame's pose, speed and time.

    ``view_rng`` (a stream of its own, so the other frames do not change) draws the views
    from beside the trail (``off_trail_fraction``) and the headings of negative frames.
    """
    length = float(trail.length_m)
    s = _u(rng, 0.0, max(length - 4.0, 1.0))
    if cfg.domain == "garden":
        half = 0.5 * float(np.interp(s, trail.s_m, trail.width_m))
        wide = rng.random() < 0.1  # sometimes beside the trail, looking at it from off it
        lateral = _u(rng, -1.0, 1.0) * half * (1.6 if wide else 0.6)
        yaw = float(np.clip(rng.normal(0.0, 0.2), -0.6, 0.6))
        if view_rng is not None and scene_cfg.no_trail:
            yaw = _u(view_rng, -1.0, 1.0)  # no trail to look along
        elif view_rng is not None and view_rng.random() < cfg.off_trail_fraction:
            side = 1.0 if view_rng.random() < 0.5 else -1.0
            edge = trail.half_width_at(s, side)
            lateral = side * (edge + _u(view_rng, 0.15, 2.5))
            turn = math.radians(_u(view_rng, 20.0, 70.0))
            back = view_rng.random() < 0.5  # looking back along the trail
            yaw = math.pi + side * turn if back else -side * turn
    else:
        reach = 0.5 * scene_cfg.road_width_m + scene_cfg.sidewalk_width_m - 0.3
        lateral = _u(rng, -reach, reach)
        yaw = float(np.clip(rng.normal(0.0, 0.15), -0.5, 0.5))
    lo, hi = min(cfg.speeds_m_s), max(cfg.speeds_m_s)
    return {
        "s_m": s,
        "lateral_m": lateral,
        "yaw_offset_rad": yaw,
        "speed_m_s": _u(rng, lo, hi) if hi > lo else lo,
        "t_s": _u(rng, 0.0, 10.0),
    }
