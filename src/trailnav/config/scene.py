"""The scene check's configuration: whether a frame shows a trail scene at all."""

from __future__ import annotations

from dataclasses import dataclass

from trailnav.config.params import check_params, param

__all__ = ["SceneConfig"]

_F = (0.0, 1.0)  # a fraction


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

    enabled: bool = param(True, help="check each frame (false: every frame passes)")
    ground_rows_fraction: float = param(
        0.4, "", _F, lo_open=True, help="the bottom fraction of the image that must be textured"
    )
    flat_laplacian: float = param(
        2.0, "grey levels", (0.0, None), help="a block with a weaker mean Laplacian is flat"
    )
    flat_directional: float = param(
        0.5, "grey levels", (0.0, None), help="a block varying less along one axis is flat"
    )
    max_flat_fraction: float = param(
        0.25, "", _F, help="more flat blocks in the lower image: no texture"
    )
    max_low_sky_fraction: float = param(
        0.03, "", _F, help="more sky in the bottom third: the camera looks up or is rolled"
    )
    min_sky_brightness_ratio: float = param(
        0.8, "", (0.0, None), help="a sky darker against the ground: inverted or night"
    )
    min_sky_fraction: float = param(
        0.02, "", _F, help="the brightness rule needs at least this much sky"
    )
    frozen_max_diff: float = param(
        0.05, "grey levels", (0.0, None), help="a thumbnail changing less is the same image"
    )
    frozen_after_s: float = param(
        1.0, "s", (0.0, 10.0), lo_open=True, help="a camera image unchanged this long while moving"
    )
    moving_speed_m_s: float = param(
        0.05, "m/s", (0.0, 0.5), help="the robot walks (for the frozen-camera rule) above this"
    )
    stop_after_s: float = param(
        1.5, "s", (0.0, 10.0), help="a view that is not a trail scene this long: stop"
    )

    def __post_init__(self) -> None:
        check_params(self)
