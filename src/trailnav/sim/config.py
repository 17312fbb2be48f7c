"""Simulator configuration: one frozen dataclass per component, units in the names.

:func:`check_config` validates any of them and raises :class:`~trailnav.errors.SimError` naming
the offending field, so a bad YAML value fails when the scene is built, not three calls later.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

from trailnav.errors import SimError

__all__ = [
    "RenderConfig",
    "SceneConfig",
    "TrailConfig",
    "TrotConfig",
    "check_config",
]


@dataclass(frozen=True)
class TrailConfig:
    """Shape of the procedural trail.

    The centreline integrates a smooth random curvature profile (bounded by
    ``max_curvature_1_m`` through a soft clip); the width varies smoothly between the two
    bounds; each edge gets its own short-wavelength noise (raggedness). The ragged edge-to-edge
    width always stays within ``[min_width_m, max_width_m]``.

    Attributes:
        length_m: trail length along the centreline.
        min_width_m, max_width_m: bounds of the edge-to-edge width.
        width_wavelength_m: typical distance over which the width changes.
        curvature_std_1_m: spread of the curvature before the soft clip.
        max_curvature_1_m: hard bound of |curvature| (0.35 1/m: radius >= 2.9 m).
        curvature_wavelength_m: typical distance between turns.
        straight_start_m: the curvature ramps in over this distance from the start.
        raggedness_m: amplitude of the edge noise on each side.
        ragged_wavelength_m: wavelength of the edge noise.
        sample_step_m: spacing of the centreline samples.
        min_self_distance_m: parts of the trail farther apart along it than a few widths are kept
            at least this far apart plus both half-widths (no self-crossing); the generator
            retries with derived seeds until this holds.
    """

    length_m: float = 50.0
    min_width_m: float = 0.6
    max_width_m: float = 2.0
    width_wavelength_m: float = 10.0
    curvature_std_1_m: float = 0.18
    max_curvature_1_m: float = 0.35
    curvature_wavelength_m: float = 7.0
    straight_start_m: float = 2.0
    raggedness_m: float = 0.05
    ragged_wavelength_m: float = 0.35
    sample_step_m: float = 0.05
    min_self_distance_m: float = 2.0


@dataclass(frozen=True)
class SceneConfig:
    """What stands around the trail, and which stress features are on.

    Attributes:
        domain: "garden" (trail in grass) or "city" (street: a stand-in for Cityscapes).
        look: "procedural" (colours from noise, scikit-image detail) or "photo" (garden: real
            ground photographs on the grass and the trail, a real panorama as the sky and the
            distant scenery, and a camera exposure that can blow out the sky).
        resolution_m_px: ground raster cell size.
        margin_m: the ground raster extends this far beyond the trail.
        max_raster_px: upper bound of raster cells; coarser cells are used beyond it.
        occluders: place bushes, trees, rocks, benches beside the trail.
        occluder_density_per_m: objects per metre of trail (both sides together).
        occluder_clearance_m: minimum gap between an object's footprint and the trail edge.
        background_trees_per_100m2: trees scattered beyond the near area (the garden's edge).
        backdrop: a distant tree line / hedge on the horizon (garden; in 80 % of the scenes).
        shadows: cast shadows across the trail (RGB only, labels unchanged).
        shadow_rate_per_m: shadow bands per metre of trail.
        shadow_strength: darkening in the shadow core (0 none, 1 black).
        trail_coloured_grass: grass patches that look like trail but are labelled
            untraversable (the paper's failure case).
        grass_patch_rate_per_m: patches per metre of trail.
        lighting_variation: 0 (constant light) to 1 (strong gain and colour-temperature changes
            between scenes and along the trail).
        haze_distance_m: ground fades to the haze colour over this distance.
        road_width_m: city only: width of the carriageway.
        sidewalk_width_m: city only: width of each sidewalk.
        car_density_per_m: city only: parked cars per metre of street.
    """

    domain: Literal["garden", "city"] = "garden"
    look: Literal["procedural", "photo"] = "procedural"
    resolution_m_px: float = 0.025
    margin_m: float = 10.0
    max_raster_px: int = 16_000_000
    occluders: bool = True
    occluder_density_per_m: float = 0.35
    occluder_clearance_m: float = 0.15
    background_trees_per_100m2: float = 1.0
    backdrop: bool = True
    shadows: bool = True
    shadow_rate_per_m: float = 0.12
    shadow_strength: float = 0.55
    trail_coloured_grass: bool = True
    grass_patch_rate_per_m: float = 0.06
    lighting_variation: float = 0.5
    haze_distance_m: float = 60.0
    road_width_m: float = 7.0
    sidewalk_width_m: float = 2.5
    car_density_per_m: float = 0.08


@dataclass(frozen=True)
class TrotConfig:
    """Camera disturbance of a trotting quadruped, and motion blur.

    Amplitudes are ``per_m_s`` of forward speed (zero when standing still), capped at
    ``max_speed_m_s``: ``dz = bob_m_per_m_s * v * sin(2 pi f t)``, pitch and roll likewise with
    their own phases.

    Attributes:
        frequency_hz: gait frequency (the paper's 4 Hz trot).
        bob_m_per_m_s: vertical bob amplitude per m/s.
        pitch_deg_per_m_s, roll_deg_per_m_s: angular amplitudes per m/s.
        max_speed_m_s: speeds above this count as this (amplitudes saturate).
        motion_blur: blur the RGB image with speed.
        blur_px_per_m_s: blur length at 640 px image width per m/s (scaled with the width).
    """

    frequency_hz: float = 4.0
    bob_m_per_m_s: float = 0.012
    pitch_deg_per_m_s: float = 2.0
    roll_deg_per_m_s: float = 2.5
    max_speed_m_s: float = 1.5
    motion_blur: bool = True
    blur_px_per_m_s: float = 6.0


@dataclass(frozen=True)
class RenderConfig:
    """Image formation.

    Attributes:
        width_px, height_px: output size (the camera is scaled to it).
        rgb: render the colour image by default.
        depth: render the depth map by default.
        noise_std: sensor noise standard deviation in 8-bit grey levels.
        detail: modulate the ground with a fine texture near the camera (RGB only).
        detail_range_m: the fine ground texture is drawn up to this distance, with less contrast
            and coarser texels farther away (at most 6 m, the texture pyramid's reach).
        exposure_jitter: per-frame random gain spread (auto exposure hunting).
        max_occluder_distance_m: objects beyond this are not drawn.
    """

    width_px: int = 640
    height_px: int = 480
    rgb: bool = True
    depth: bool = False
    noise_std: float = 2.5
    detail: bool = True
    detail_range_m: float = 6.0
    exposure_jitter: float = 0.04
    max_occluder_distance_m: float = 40.0


_POSITIVE = {
    "length_m",
    "min_width_m",
    "max_width_m",
    "width_wavelength_m",
    "max_curvature_1_m",
    "curvature_wavelength_m",
    "ragged_wavelength_m",
    "sample_step_m",
    "resolution_m_px",
    "max_raster_px",
    "haze_distance_m",
    "road_width_m",
    "frequency_hz",
    "max_speed_m_s",
    "width_px",
    "height_px",
    "detail_range_m",
    "max_occluder_distance_m",
}
_FRACTIONS = {"shadow_strength", "lighting_variation", "exposure_jitter"}


def check_config(cfg: Any) -> None:
    """Validate one of the simulator configs.

    Raises:
        SimError: naming the field, e.g. ``TrailConfig.length_m: must be > 0, got -1``.
    """
    name = type(cfg).__name__
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        if isinstance(v, (bool, str)):
            continue
        if not isinstance(v, int | float) or not math.isfinite(float(v)):
            raise SimError(f"{name}.{f.name}: expected a finite number, got {v!r}")
        if f.name in _POSITIVE and v <= 0:
            raise SimError(f"{name}.{f.name}: must be > 0, got {v!r}")
        if v < 0:
            raise SimError(f"{name}.{f.name}: must be >= 0, got {v!r}")
        if f.name in _FRACTIONS and v > 1:
            raise SimError(f"{name}.{f.name}: must be within [0, 1], got {v!r}")
    if isinstance(cfg, TrailConfig):
        if cfg.min_width_m > cfg.max_width_m:
            raise SimError(
                f"TrailConfig.min_width_m: {cfg.min_width_m} is above max_width_m {cfg.max_width_m}"
            )
        if cfg.max_width_m / 2 + cfg.raggedness_m >= 0.9 / cfg.max_curvature_1_m:
            raise SimError(
                "TrailConfig.max_curvature_1_m: the tightest turn radius "
                f"{1 / cfg.max_curvature_1_m:.2f} m is smaller than the half-width; "
                "lower max_curvature_1_m or max_width_m"
            )
        if cfg.sample_step_m > cfg.length_m / 4:
            raise SimError(f"TrailConfig.sample_step_m: {cfg.sample_step_m} is too coarse")
    if isinstance(cfg, SceneConfig) and cfg.domain not in ("garden", "city"):
        raise SimError(f"SceneConfig.domain: {cfg.domain!r} is not one of ['garden', 'city']")
    if isinstance(cfg, RenderConfig) and (cfg.width_px < 8 or cfg.height_px < 8):
        raise SimError(
            f"RenderConfig.width_px/height_px: {cfg.width_px}x{cfg.height_px} is too small"
        )
