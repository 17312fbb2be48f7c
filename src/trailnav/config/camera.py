"""The camera's configuration: a pinhole model and its mounting on the body."""

from __future__ import annotations

from dataclasses import dataclass

from trailnav.config.params import check_params, param

__all__ = ["CameraConfig"]


@dataclass(frozen=True)
class CameraConfig:
    """Pinhole camera and its mounting on the body.

    Defaults: Intel RealSense D435 colour stream at 640x480 (horizontal field of view about
    69 degrees), 0.30 m above the ground at the front of a 0.40 m body, pitched 20 degrees down so
    that the trail ahead fills the lower image and the horizon sits in the top sixth.
    ``fx_px``... override the field of view when given (calibrated intrinsics).
    """

    width_px: int = param(640, "px", (2, None), help="image width")
    height_px: int = param(480, "px", (2, None), help="image height")
    hfov_deg: float = param(
        69.0, "deg", (1.0, 179.0), hi_open=True, help="horizontal field of view"
    )
    fx_px: float | None = param(
        None, "px", (0.0, None), lo_open=True, help="focal length along u (None: from hfov_deg)"
    )
    fy_px: float | None = param(
        None, "px", (0.0, None), lo_open=True, help="focal length along v (None: fx_px)"
    )
    cx_px: float | None = param(None, "px", help="principal point u (None: the image centre)")
    cy_px: float | None = param(None, "px", help="principal point v (None: the image centre)")
    height_m: float = param(
        0.30, "m", (0.0, 5.0), lo_open=True, help="the camera's height above the ground"
    )
    pitch_deg: float = param(
        20.0, "deg", (-90.0, 90.0), lo_open=True, hi_open=True, help="pitch, positive looking down"
    )
    roll_deg: float = param(
        0.0,
        "deg",
        (-90.0, 90.0),
        lo_open=True,
        hi_open=True,
        help="roll, positive right side down (REP 103 roll about x)",
    )
    forward_offset_m: float = param(0.20, "m", help="the camera ahead of the body centre")

    def __post_init__(self) -> None:
        check_params(self)
