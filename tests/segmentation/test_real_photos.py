"""The bundled model on real photos: the committed development set (tests/data/real_photos).

These are the numbers a user sees on the first day outside: the model that ships must segment
real trails, and the planner must turn the way the trail goes.
"""

from pathlib import Path

import numpy as np
import pytest

from trailnav.config import NavigationConfig, SceneConfig
from trailnav.data.polygons import PolygonDataset
from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.segmentation.backends import OnnxSegmenter, bundled_model_path
from trailnav.training.evaluate import evaluate
from trailnav.types import IGNORE, TRAVERSABLE, CommandStatus, Frame

REAL = Path(__file__).parents[1] / "data" / "real_photos"
# A still photo repeated stands for a live camera here: the frozen-camera rule (a camera driver
# re-sending its last image) is held off; tests/navigation/test_scene.py tests it.
STILL = NavigationConfig(scene=SceneConfig(frozen_after_s=10.0))


@pytest.fixture(scope="module")
def photos():
    return PolygonDataset(REAL / "images", REAL / "labels")


@pytest.mark.parametrize("precision", ["fp32", "int8"])
def test_bundled_model_segments_real_trails(photos, precision):
    res = evaluate(OnnxSegmenter(bundled_model_path(precision)), photos)
    trav = res.mean_image_iou("traversable")
    assert trav is not None and trav >= 0.75, res.per_image


def labelled_direction(label):
    """Where the labelled trail sits in the lower image: mean midpoint offset, -0.5 .. 0.5."""
    h, w = label.shape
    offs = []
    for v in range(int(0.55 * h), int(0.9 * h)):
        cols = np.flatnonzero(label[v] == TRAVERSABLE)
        if cols.size and not (label[v] == IGNORE).all():
            offs.append((cols.min() + cols.max()) / 2.0 / (w - 1) - 0.5)
    return float(np.mean(offs)) if offs else 0.0


def lateral_step_m(cmd, horizon_s=2.0):
    """Where the command takes the robot sideways in ``horizon_s`` (left positive, REP 103).

    The command steers with both lateral velocity and yaw rate; the sum of the two over the
    time it takes to walk to the trail seen ahead (2 s: 0.6-1.2 m, where the default camera
    sees these photos' trails) is the turn a user sees.
    """
    return cmd.vy * horizon_s + 0.5 * cmd.vx * cmd.yaw_rate * horizon_s**2


def test_commanded_turn_follows_the_labelled_trail(photos):
    """On every photo whose trail clearly sits left or right, the robot steers that way."""
    seg = OnnxSegmenter(bundled_model_path("int8"))
    checked = 0
    for i in range(len(photos)):
        s = photos[i]
        offset = labelled_direction(s.label)
        if abs(offset) < 0.08:  # straight ahead (or no trail): no clear direction to check
            continue
        pipe = NavigationPipeline(seg, STILL)
        out = [pipe.step(Frame(s.image, 0.25 * k, k)).command for k in range(6)]
        step = lateral_step_m(out[-1])
        assert np.sign(step) == -np.sign(offset), (s.name, offset, out[-1])
        checked += 1
    assert checked >= 3


def test_ground_that_is_not_a_trail_slows_the_robot_and_real_trails_do_not(photos):
    """Photos without a path (the two forest floors), and any where the model takes the
    ground beside the path for it (traversable IoU < 0.6), give slow, gently steered commands
    that say why (a trail doubted, or none found), then a stop;
    on the trails the model segments well (IoU >= 0.75) the robot walks at its speed, unless
    it sees too little of them (the city sidewalk, seen 0.4 m ahead with the default camera).
    The stone path at dusk (0.71) is in between and not judged here."""
    seg = OnnxSegmenter(bundled_model_path("int8"))
    res = evaluate(seg, photos)
    ctl = NavigationConfig().controller
    careful = ctl.implausible_speed_fraction * ctl.speed_m_s  # what does not look like a trail
    # the yaw bound falls with the plausibility, below implausible_plausibility for these
    gentle = ctl.implausible_plausibility * ctl.max_yaw_rate_rad_s
    slowed = walked = 0
    for i in range(len(photos)):
        s, iou = photos[i], res.per_image[i]["iou"]["traversable"]
        pipe = NavigationPipeline(seg, STILL)
        cmds = [pipe.step(Frame(s.image, 0.25 * k, k)).command for k in range(8)]
        if iou is None or iou < 0.6:
            for k, c in enumerate(cmds):
                # the trail is doubted, or not found at all (lost): slow, then a stop
                assert "not like a trail" in c.reason or "trail lost" in c.reason, (s.name, c)
                assert c.vx <= careful + 1e-9 and abs(c.yaw_rate) <= gentle + 1e-9, (s.name, c)
                if 0.25 * k >= STILL.scene.stop_after_s:  # lasting: the robot stops
                    assert c.status is CommandStatus.STOPPED and c.vx == 0.0, (s.name, c)
                else:
                    slow = (CommandStatus.DEGRADED, CommandStatus.SEARCHING)
                    assert c.status in slow, (s.name, c)
            slowed += 1
        elif iou >= 0.75 and "seen" not in cmds[-1].reason:
            assert cmds[-1].status is CommandStatus.TRACKING, (s.name, cmds[-1])
            assert cmds[-1].vx == pytest.approx(ctl.speed_m_s), s.name
            walked += 1
    # nothing else left out: the sidewalk is seen too short to walk at speed, the stone path
    # at dusk is in between
    assert (slowed, walked) == (2, 6)
