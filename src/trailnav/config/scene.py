"""The scene check's configuration: whether a frame shows a trail scene at all."""

from __future__ import annotations

from dataclasses import dataclass

from trailnav.config.checks import (
    check_bool,
    check_fields,
    check_nonnegative,
    check_number,
    check_probability,
)
from trailnav.config.limits import check_limits

__all__ = ["SceneConfig"]


@dataclass(frozen=True)
class SceneConfig:
    """Whether a frame shows a trail scene at all (:mod:`trailnav.navigation.scene`).

    Attributes:
        enabled: check each frame (False: every frame passes).
        ground_rows_fraction: the bottom fraction of the image where the ground must be
            textured.
        flat_laplacian: a 4x4 block of the 80 px wide grey thumbnail is featureless when its
            mean absolute Laplacian is below this (grey levels): real and rendered ground has
            texture at that scale; a gradient or a covered lens has none.
        flat_directional: a block is also featureless when its mean absolute second derivative
            along one image axis (x or y) is below this (grey levels): stripes, one-way
            gradients and bars vary in one direction only; real and rendered ground stays
            above 0.5 along both axes in nearly every block (tests/navigation/test_scene.py).
        max_flat_fraction: more featureless blocks than this in the lower image: no texture.
        max_low_sky_fraction: more sky than this in the bottom third of the image: the camera
            looks up, or is rolled or upside down.
        min_sky_brightness_ratio: the sky's mean brightness against the ground's below this:
            inverted colours or a night view (in daylight the sky is the brightest part of an
            outdoor view).
        min_sky_fraction: the brightness rule needs at least this much of the image to be sky.
        frozen_max_diff: the thumbnail changing by at most this (mean absolute grey levels)
            from one frame to the next is the same image (a camera's sensor noise alone changes
            it by more; a walk by far more).
        frozen_after_s: the same image this long while the robot walks: a frozen camera.
        moving_speed_m_s: the robot walks when its forward speed (odometry, else the last
            command) exceeds this.
        stop_after_s: no trail scene for this long, or frames that do not look like a trail
            (plausibility below ``controller.implausible_plausibility``) for this long: stop
            (zero velocity, STOPPED) until a frame that does returns.
    """

    enabled: bool = True
    ground_rows_fraction: float = 0.4
    flat_laplacian: float = 2.0
    flat_directional: float = 0.5
    max_flat_fraction: float = 0.25
    max_low_sky_fraction: float = 0.03
    min_sky_brightness_ratio: float = 0.8
    min_sky_fraction: float = 0.02
    frozen_max_diff: float = 0.05
    frozen_after_s: float = 1.0
    moving_speed_m_s: float = 0.05
    stop_after_s: float = 1.5

    def __post_init__(self) -> None:
        check_bool("enabled", self.enabled)
        check_limits(self, "scene")
        check_number("ground_rows_fraction", self.ground_rows_fraction, 0.0, 1.0, lo_open=True)
        check_fields(
            self,
            check_probability,
            "max_flat_fraction",
            "max_low_sky_fraction",
            "min_sky_fraction",
        )
        check_fields(
            self,
            check_nonnegative,
            "flat_laplacian",
            "flat_directional",
            "min_sky_brightness_ratio",
            "frozen_max_diff",
        )
