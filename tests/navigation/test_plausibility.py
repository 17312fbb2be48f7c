"""Frames that do not look like a trail give slow, gently turning commands, never TRACKING.

The plausibility stage on its own (its rules, the verdict it holds, the stop after a doubted
view), then through the pipeline: each non-trail scene (``nontrail.NON_TRAIL``: noise, a wall,
a hallway, a meadow with no path either way it is segmented, random blobs) runs through the
real ``NavigationPipeline`` for a sequence of frames with the confidence maps a segmenter
gives; trail maps of normal width (straight, curved, offset, as the other tests draw them)
still give TRACKING.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from trailnav.camera import Camera
from trailnav.config import FilterConfig, GeometryConfig, NavigationConfig
from trailnav.errors import ConfigError
from trailnav.navigation.geometry import TrailGeometry, empty_observation
from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.navigation.plausibility import PlausibilityStage, Verdict, trail_plausibility
from trailnav.types import (
    SKY,
    TRAVERSABLE,
    CommandStatus,
    Frame,
    PathEstimate,
    SegmentationResult,
    TrailObservation,
    VelocityCommand,
)

from .conftest import draw_ground_trail
from .nontrail import NON_TRAIL

N_FRAMES = 16
SEEDS = range(4)
NOTHING = empty_observation(8, 8)  # a frame without a trail


def seen(plausibility: float, why: str = "") -> TrailObservation:
    """A frame that shows a trail of this plausibility."""
    return replace(NOTHING, found=True, plausibility=plausibility, implausible=why)


def test_verdict_weighs_the_estimate_and_explains_a_degraded_command() -> None:
    est = PathEstimate(True, 0.1, 0.2, 0.0, 0.8, 1.0)
    assert Verdict(1.0, "", "").weigh(est) is est
    weighed = Verdict(0.25, "trail 4.20 m wide", "").weigh(est)
    assert weighed.confidence == pytest.approx(0.2) and weighed.plausibility == 0.25
    assert (weighed.lateral_offset_m, weighed.heading_error_rad) == (0.1, 0.2)
    slow = VelocityCommand(0.1, 0.0, 0.1, 1.0, CommandStatus.DEGRADED, "low confidence 0.20")
    told = Verdict(0.25, "trail 4.20 m wide", "").explain(slow)
    assert told.reason == "low confidence 0.20 (not like a trail: trail 4.20 m wide)"
    assert Verdict(1.0, "", "").explain(slow) is slow
    tracking = replace(slow, status=CommandStatus.TRACKING, reason="")
    assert Verdict(0.25, "trail 4.20 m wide", "").explain(tracking) is tracking


def test_stage_holds_the_last_trail_seen_and_stops_after_a_doubted_view() -> None:
    stage = PlausibilityStage(implausible_plausibility=0.5, stop_after_s=1.0)
    assert stage.judge(NOTHING, 0.0) == Verdict(1.0, "", "")  # lost only: no doubt, no stop
    assert stage.judge(NOTHING, 2.0).stop == ""
    assert stage.judge(seen(0.8, "seen 0.80 m ahead only"), 2.25).plausibility == 0.8
    # Mild doubt is plausible enough: it slows, it never stops.
    assert stage.judge(seen(0.8, "seen 0.80 m ahead only"), 5.0).stop == ""
    # Frames without a trail keep the last plausibility (the filter coasts).
    assert stage.judge(NOTHING, 5.25) == Verdict(0.8, "seen 0.80 m ahead only", "")
    # A doubted trail: the stop counts from the first frame after it without a plausible trail
    # (5.25 s), lost or doubted alike.
    assert stage.judge(seen(0.2, "trail 4.20 m wide"), 5.5).stop == ""
    assert stage.judge(NOTHING, 5.75).stop == ""
    verdict = stage.judge(NOTHING, 6.25)
    assert verdict.plausibility == 0.2
    assert verdict.stop == "not like a trail for 1.00 s: trail 4.20 m wide"
    assert stage.judge(seen(1.0), 6.5) == Verdict(1.0, "", "")  # a trail again: walk on


def test_stage_restarts_its_clock_when_it_jumps_back_and_on_reset() -> None:
    stage = PlausibilityStage(implausible_plausibility=0.5, stop_after_s=1.0)
    stage.judge(seen(0.1, "bends at 0.50 m radius"), 10.0)
    assert stage.judge(seen(0.1, "bends at 0.50 m radius"), 2.0).stop == ""  # clock jumped back
    assert stage.judge(seen(0.1, "bends at 0.50 m radius"), 3.0).stop != ""
    stage.reset()
    assert stage.judge(NOTHING, 4.0) == Verdict(1.0, "", "")
    assert stage.judge(NOTHING, 9.0).stop == ""  # lost only, since the reset


class SceneSegmenter:
    """A segmenter that sees one scene: each call draws the next frame of it."""

    def __init__(self, scene, camera: Camera, seed: int) -> None:  # type: ignore[no-untyped-def]
        self.scene, self.camera, self.rng = scene, camera, np.random.default_rng(seed)

    def segment(self, image: np.ndarray) -> SegmentationResult:
        class_map, confidence = self.scene(self.camera, self.rng)
        return SegmentationResult(class_map, confidence)


def run(pipe: NavigationPipeline, n: int = N_FRAMES) -> list:  # type: ignore[type-arg]
    img = np.zeros((480, 640, 3), np.uint8)
    return [pipe.step(Frame(img, 0.25 * i, i)) for i in range(n)]


@pytest.mark.parametrize("kind", ["improved", "paper", "none"])
@pytest.mark.parametrize("scene", sorted(NON_TRAIL))
def test_non_trail_frames_give_no_tracking_and_a_bounded_yaw_rate(
    camera: Camera, scene: str, kind: str
) -> None:
    cfg = NavigationConfig(filter=FilterConfig(kind=kind))  # type: ignore[arg-type]
    limit = cfg.controller.max_yaw_rate_rad_s
    for seed in SEEDS:
        outs = run(
            NavigationPipeline(
                SceneSegmenter(NON_TRAIL[scene], camera, seed), cfg, image_checks=False
            )
        )
        for i, out in enumerate(outs):
            cmd = out.command
            where = f"{scene} seed {seed} frame {i}: {cmd}"
            assert cmd.status is not CommandStatus.TRACKING, where
            assert abs(cmd.yaw_rate) < 0.5 * limit, where
            assert cmd.vx <= 0.5 * cfg.controller.speed_m_s, where  # reduced speed


TRAILS = {
    "straight": (0.0, 0.0, 0.0, 1.0),
    "offset_left": (0.4, 0.0, 0.0, 1.0),
    "offset_right_heading": (-0.3, -0.2, 0.0, 1.0),
    "curved_left": (0.1, 0.2, 0.4, 1.0),
    "curved_right": (-0.1, -0.1, -0.3, 1.0),
    "narrow": (-0.1, 0.3, -0.3, 0.6),
}


@pytest.mark.parametrize("name", sorted(TRAILS))
def test_trail_frames_still_track(camera: Camera, name: str) -> None:
    d, psi, kappa, width = TRAILS[name]
    m = draw_ground_trail(camera, 640, 480, d, psi, kappa, width)
    conf = np.full(m.shape, 0.95, np.float32)  # a confident segmenter on a clear trail

    def scene(cam: Camera, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        return m, conf

    outs = run(NavigationPipeline(SceneSegmenter(scene, camera, 0), image_checks=False))
    for out in outs:
        assert out.command.status is CommandStatus.TRACKING, (name, out.command)
        assert out.planner is not None and out.planner.observation is not None
        assert out.planner.observation.plausibility == 1.0, out.planner.observation.implausible
    if psi + kappa:  # it steers towards the trail
        assert np.sign(outs[2].command.yaw_rate) == np.sign(psi + kappa)


def test_degraded_reason_says_what_is_implausible(camera: Camera) -> None:
    outs = run(
        NavigationPipeline(SceneSegmenter(NON_TRAIL["corridor"], camera, 0), image_checks=False), 4
    )
    cmd = outs[-1].command
    assert cmd.status is CommandStatus.DEGRADED
    assert "not like a trail" in cmd.reason and "m wide" in cmd.reason, cmd.reason


def test_plausibility_terms_fall_from_their_thresholds() -> None:
    cfg = GeometryConfig()
    ok = dict(
        width_m=1.0,
        width_rows_fraction=0.5,
        prior_width_m=1.0,
        fill_fraction=0.4,
        seen_length_m=3.0,
        pixel_confidence=0.9,
        start_row=0,
        start_rows=16,
        curvature_1_m=0.3,
    )
    assert trail_plausibility(cfg, **ok) == (1.0, "")  # type: ignore[arg-type]
    cases = {
        "width_m": (4.5, 0.0, "m wide"),  # 1.5x max_trail_width_m
        "pixel_confidence": (0.5, 0.0, "pixel confidence"),
        "fill_fraction": (0.8, 1.0 / 3.0, "of the ground"),
        "seen_length_m": (0.5, 0.5, "ahead only"),
        "start_row": (8, 0.5, "above the bottom"),
        "prior_width_m": (3.0, 2.0 - 3.0 / cfg.max_width_change_ratio, "against"),
        "curvature_1_m": (-1.5, 0.5, "bends at 0.67 m radius"),  # 1.5x max_trail_curvature
    }
    for key, (value, expected, words) in cases.items():
        args = {**ok, key: value}
        if key == "width_m":
            args["prior_width_m"] = None
        p, why = trail_plausibility(cfg, **args)  # type: ignore[arg-type]
        assert p == pytest.approx(expected), key
        assert words in why, (key, why)
    # Narrower than the robot: 0 at half of min_trail_width_m.
    half = 0.5 * cfg.min_trail_width_m
    p, _ = trail_plausibility(cfg, **{**ok, "width_m": half, "prior_width_m": None})  # type: ignore[arg-type]
    assert p == pytest.approx(0.0)
    # Measured on few rows: too narrow and changed are not judged, too wide is.
    few = {**ok, "width_rows_fraction": 0.1}
    assert trail_plausibility(cfg, **{**few, "width_m": 0.1})[0] == 1.0  # type: ignore[arg-type]
    assert trail_plausibility(cfg, **{**few, "width_m": 4.5})[0] == 0.0  # type: ignore[arg-type]
    # The bend: a left and a right turn alike, 0 at twice the limit, not judged when it is 0.
    bend = trail_plausibility(cfg, **{**ok, "curvature_1_m": 1.5})  # type: ignore[arg-type]
    assert bend == trail_plausibility(cfg, **{**ok, "curvature_1_m": -1.5})  # type: ignore[arg-type]
    assert trail_plausibility(cfg, **{**ok, "curvature_1_m": 2.0})[0] == pytest.approx(0.0)  # type: ignore[arg-type]
    assert trail_plausibility(cfg, **{**ok, "curvature_1_m": 0.9})[0] == 1.0  # type: ignore[arg-type]
    off = GeometryConfig(max_trail_curvature_1_m=0.0)
    assert trail_plausibility(off, **{**ok, "curvature_1_m": 2.0}) == (1.0, "")  # type: ignore[arg-type]
    # No confidence map, unknown width: not judged.
    p, why = trail_plausibility(cfg, **{**ok, "width_m": 0.0, "pixel_confidence": None})  # type: ignore[arg-type]
    assert (p, why) == (1.0, "")


def test_a_meadow_called_traversable_is_implausible(camera: Camera) -> None:
    m = np.full((480, 640), TRAVERSABLE, np.uint8)
    m[: int(np.ceil(camera.horizon_v()))] = SKY
    obs = TrailGeometry(GeometryConfig(), camera).observe(m, 0.0, np.full(m.shape, 0.9))
    assert obs.found and obs.plausibility == 0.0 and "100 % of the ground" in obs.implausible
    rng = np.random.default_rng(0)
    for _ in range(10):  # with bushes: some of the ground is not traversable
        m, conf = NON_TRAIL["field_traversable"](camera, rng)
        obs = TrailGeometry(GeometryConfig(), camera).observe(m, 0.0, conf)
        assert obs.confidence * obs.plausibility < 0.15, obs.implausible
    trail = draw_ground_trail(camera, 640, 480, 0.0, 0.0, 0.0, 2.0)  # wide, but a trail
    assert TrailGeometry(GeometryConfig(), camera).observe(trail).plausibility == 1.0


def test_exception_bad_plausibility_config(camera: Camera) -> None:
    with pytest.raises(ConfigError, match="max_trail_width_m"):
        TrailGeometry(GeometryConfig(max_trail_width_m=0.2), camera)
    with pytest.raises(ConfigError, match="full_pixel_confidence"):
        TrailGeometry(GeometryConfig(min_pixel_confidence=0.8), camera)
    for bad in (-0.5, 2.0):  # the fit never bends beyond 2 1/m: such a limit would judge nothing
        with pytest.raises(ConfigError, match="max_trail_curvature_1_m.*fit's limit"):
            GeometryConfig(max_trail_curvature_1_m=bad)


@pytest.mark.parametrize("scene", ["field_traversable", "corridor", "blobs"])
def test_a_trail_then_a_non_trail_scene_degrades(camera: Camera, scene: str) -> None:
    """From a bend into a scene that is not a trail: slow and gentle within two frames.

    A frame that the filter rejects, or that shows no trail, leaves it coasting on the trail it
    remembers (TRACKING for up to ``max_coast_s`` at decaying confidence, as for a dropped
    frame); a frame that shows something implausible degrades the command at once.
    """
    trail = draw_ground_trail(camera, 640, 480, 0.1, 0.2, 0.4)  # a bend: a large yaw rate
    sure = np.full(trail.shape, 0.95, np.float32)
    state = {"i": 0}

    def seq(cam: Camera, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        state["i"] += 1
        return (trail, sure) if state["i"] <= 8 else NON_TRAIL[scene](cam, rng)

    outs = run(NavigationPipeline(SceneSegmenter(seq, camera, 0), image_checks=False))
    limit = NavigationConfig().controller.max_yaw_rate_rad_s
    assert all(o.command.status is CommandStatus.TRACKING for o in outs[:8])
    assert max(abs(o.command.yaw_rate) for o in outs[:8]) > 0.5 * limit
    for o in outs[8:]:
        assert abs(o.command.yaw_rate) < 0.5 * limit, o.command
    for o in outs[10:]:
        assert o.command.status is not CommandStatus.TRACKING, o.command
