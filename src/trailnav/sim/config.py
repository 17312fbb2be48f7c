"""Simulator configuration: one frozen dataclass per component, units in the names.

Each checks its own fields when it is built and raises :class:`~trailnav.errors.ConfigError`
naming the offending field (``length_m: expected a finite number > 0, got -1``), so a bad
YAML value fails where it is read, not three calls later.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from trailnav.config import (
    check_bool,
    check_fields,
    check_int,
    check_nonnegative,
    check_number,
    check_params,
    check_positive,
    check_probability,
    param,
)
from trailnav.errors import ConfigError

__all__ = [
    "FORK_KINDS",
    "MAX_TURN_RAD",
    "ForkKind",
    "RenderConfig",
    "SceneConfig",
    "TrailConfig",
    "TrotConfig",
]

Domain = Literal["garden", "city"]
Look = Literal["procedural", "photo"]
Assets = Literal["all", "train", "heldout"]  # the split of trailnav.sim.photo's assets
#: The junctions of a trail network (:mod:`trailnav.sim.junctions`): a Y-fork, a T-junction,
#: a crossing, a dead-end spur.
ForkKind = Literal["y", "t", "cross", "spur"]
FORK_KINDS: tuple[ForkKind, ...] = ("y", "t", "cross", "spur")
MAX_TURN_RAD = 2.0 * math.pi / 3.0  # a kink or branch turns by at most 120 deg


def _check_turns(
    name: str, turns: object, length_m: object, extra: tuple[tuple[str, bool], ...]
) -> None:
    """``turns`` is a tuple of ``(s_m, turn_rad, *extra)``, s_m on the trail, |turn| <= 120 deg.

    Each entry may stop after ``turn_rad`` or after any of the ``extra`` lengths, each given
    as ``(name, zero allowed)``.
    """
    form = ", ".join(("s_m", "turn_rad", *(f"[{e}]" for e, _ in extra)))
    if not isinstance(turns, tuple):
        raise ConfigError(f"expected a tuple of ({form}) entries, got {turns!r}", path=name)
    for i, entry in enumerate(turns):
        if not (isinstance(entry, tuple) and 2 <= len(entry) <= 2 + len(extra)):
            raise ConfigError(f"expected an ({form}) entry, got {entry!r}", path=f"{name}[{i}]")
        hi = float(length_m) if isinstance(length_m, int | float) else None
        check_number(f"{name}[{i}][0]", entry[0], 0.0, hi, unit="m")
        check_number(f"{name}[{i}][1]", entry[1], -MAX_TURN_RAD, MAX_TURN_RAD, unit="rad")
        for k, (_, zero) in enumerate(extra[: len(entry) - 2], start=2):
            check_number(f"{name}[{i}][{k}]", entry[k], 0.0, 100.0, lo_open=not zero, unit="m")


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
        kinks: turns added to the random curvature, each ``(s_m, turn_rad)`` or
            ``(s_m, turn_rad, radius_m)``: from arc length ``s_m`` the trail turns by
            ``turn_rad`` (left positive, at most 120 deg) along a smooth curvature bump
            (:func:`~trailnav.sim.trail.kink_length_m` long) whose tightest radius is
            ``radius_m`` (more than the trail's half width; default 4 m, or the radius of
            ``max_curvature_1_m`` where that is larger), the random curvature faded out from
            1 m before the bump to 1 m after it. A route has one at each junction
            (:func:`~trailnav.sim.forks.route_network`).
        branches: dead-end branch trails leaving this trail, each ``(s_m, turn_rad)``,
            ``(s_m, turn_rad, radius_m)`` or ``(s_m, turn_rad, radius_m, length_m)``: a branch
            leaves the centreline at ``s_m`` along the heading there and turns by ``turn_rad``
            (left positive) with a kink of its own of that radius (default as a kink's), or,
            with ``radius_m`` 0, leaves already turned by ``turn_rad``; it is ``length_m``
            long (default 8-20 m, drawn). :func:`~trailnav.sim.junctions.branch_trails` draws
            them; the garden labels them traversable.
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
    kinks: tuple[tuple[float, ...], ...] = ()
    branches: tuple[tuple[float, ...], ...] = ()

    def __post_init__(self) -> None:
        _check_turns("kinks", self.kinks, self.length_m, (("radius_m", False),))
        _check_turns(
            "branches", self.branches, self.length_m, (("radius_m", True), ("length_m", False))
        )
        check_fields(
            self,
            check_positive,
            "length_m",
            "min_width_m",
            "max_width_m",
            "width_wavelength_m",
            "max_curvature_1_m",
            "curvature_wavelength_m",
            "ragged_wavelength_m",
            "sample_step_m",
        )
        check_fields(
            self,
            check_nonnegative,
            "curvature_std_1_m",
            "straight_start_m",
            "raggedness_m",
            "min_self_distance_m",
        )
        if self.min_width_m > self.max_width_m:
            raise ConfigError(
                f"{self.min_width_m!r} is above max_width_m {self.max_width_m!r}",
                path="min_width_m",
            )
        if self.max_width_m / 2 + self.raggedness_m >= 0.9 / self.max_curvature_1_m:
            raise ConfigError(
                f"the tightest turn radius {1 / self.max_curvature_1_m:.2f} m is smaller than "
                "the half-width; lower max_curvature_1_m or max_width_m",
                path="max_curvature_1_m",
            )
        half = self.max_width_m / 2 + self.raggedness_m
        for i, kink in enumerate(self.kinks):
            if len(kink) > 2 and kink[2] <= half:
                raise ConfigError(
                    f"a kink's radius {kink[2]!r} m is not more than the trail's half width "
                    f"{half:.2f} m (its inner edge would fold); widen it or narrow the trail",
                    path=f"kinks[{i}][2]",
                )
        if self.sample_step_m > self.length_m / 4:
            raise ConfigError(
                f"{self.sample_step_m!r} is too coarse for a trail of {self.length_m!r} m "
                "(at most a quarter of length_m)",
                path="sample_step_m",
            )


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
        assets: photo look: which split of the shipped panoramas and ground photographs the
            scene draws from, ``all``, ``train`` or ``heldout`` (fixed by name; see
            :mod:`trailnav.sim.photo`).
        site: photo look: one place. The panorama, the two ground photographs of the grass,
            the trail's surface photograph (one for every section) and its tint are
            drawn from this number instead of the scene's seed, so scenes of different seeds
            (trail shapes, objects, camera poses, light) are all the same site: what a robot
            sees on its own trail on another day. None: every scene draws its own.
        no_trail: garden: the ground has no trail at all (a negative: a meadow, lawn or forest
            floor, everything below the horizon untraversable). The trail's centreline still
            gives the raster's extent, keeps objects off the camera's walk and carries the
            camera poses.
        edge_overgrowth_m: garden: grass grows over each trail edge in tufts reaching up to
            this far into the trail; the covered ground is labelled untraversable, so the
            traversable strip is the visible worn ground (0: no overgrowth).
        two_track: garden: the trail is two worn tracks with a strip of grass between them.
            The whole corridor, from the outer edge of one track to that of the other, is
            labelled traversable (the strip is low, walked-over grass a robot crosses).
        centre_strip_fraction: two-track: width of the grass strip between the tracks as a
            fraction of the corridor's width.
        trail_grass_blend: garden: tint every trail section towards the mean colour of the
            grass beside it by this fraction (0 none, 1 the grass's colour with the trail's
            texture): trails whose colour is close to the dry grass around them.
        side_trails: garden: branch trails that leave the trail at random places (forks;
            several trails in view), labelled traversable like the trail.
        natural_surfaces: garden: only unpaved trail surfaces (procedural: dirt; photo: the
            dirt, sand, gravel and rock photographs), as on meadow and forest trails.
        forks: garden, closed loop: junctions along the route (0-4, at least 10 m apart, 8 m
            from the start and the finish; fewer where they do not fit). The route takes the
            branch the run's intent asks for (``navigation.fork.branch``), the other branches
            are dead ends labelled traversable (:mod:`~trailnav.sim.forks`).
        fork_kinds: the kinds the junctions are drawn from, each junction's uniformly:
            ``y`` (a Y-fork), ``t`` (a T-junction), ``cross`` (a crossing), ``spur`` (a
            dead-end spur beside the route) (:mod:`~trailnav.sim.junctions`).
    """

    domain: Domain = "garden"
    look: Look = param(
        "procedural",
        help="garden look: procedural textures, or real ground photographs and panorama skies",
    )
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
    assets: Assets = param(
        "all",
        help="photo look: the split of the shipped panoramas and ground photographs, fixed by "
        "name (see docs/simulator.md)",
    )
    site: int | None = param(
        None,
        "",
        (0, None),
        help="photo look: every trail at one place, site N (the same panorama and ground "
        "photographs; the same N as trailnav generate --site; unset: each trail its own)",
    )
    no_trail: bool = False
    edge_overgrowth_m: float = 0.0
    two_track: bool = False
    centre_strip_fraction: float = 0.45
    trail_grass_blend: float = 0.0
    side_trails: int = 0
    natural_surfaces: bool = False
    forks: int = param(
        0,
        "",
        (0, 4),
        help="junctions along the route, at least 10 m apart (fewer on a short route); the "
        "route takes the branch --branch asks for, the others are dead ends",
    )
    fork_kinds: tuple[ForkKind, ...] = param(
        ("y",),
        nonempty=True,
        help="the junctions' kinds, each junction's drawn from these: y (a Y-fork), t (a "
        "T-junction), cross (a crossing), spur (a dead-end spur beside the route)",
    )

    def __post_init__(self) -> None:
        check_params(self)
        if self.forks and (self.domain != "garden" or self.no_trail):
            raise ConfigError(
                "forks are branches of a garden trail; use domain garden without no_trail",
                path="forks",
            )
        if len(set(self.fork_kinds)) < len(self.fork_kinds):
            raise ConfigError(
                f"{list(self.fork_kinds)} names a kind twice; give each of "
                f"{list(FORK_KINDS)} at most once",
                path="fork_kinds",
            )
        check_number("edge_overgrowth_m", self.edge_overgrowth_m, 0.0, 0.5)
        check_number("centre_strip_fraction", self.centre_strip_fraction, 0.05, 0.8)
        check_probability("trail_grass_blend", self.trail_grass_blend)
        check_int("side_trails", self.side_trails, lo=0, hi=4)
        check_fields(self, check_bool, "no_trail", "two_track", "natural_surfaces")
        check_fields(self, check_positive, "resolution_m_px", "haze_distance_m", "road_width_m")
        check_int("max_raster_px", self.max_raster_px, lo=1)
        check_fields(
            self,
            check_nonnegative,
            "margin_m",
            "occluder_density_per_m",
            "occluder_clearance_m",
            "background_trees_per_100m2",
            "shadow_rate_per_m",
            "grass_patch_rate_per_m",
            "sidewalk_width_m",
            "car_density_per_m",
        )
        check_fields(self, check_probability, "shadow_strength", "lighting_variation")
        check_fields(self, check_bool, "occluders", "backdrop", "shadows", "trail_coloured_grass")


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

    def __post_init__(self) -> None:
        check_fields(self, check_positive, "frequency_hz", "max_speed_m_s")
        check_fields(
            self,
            check_nonnegative,
            "bob_m_per_m_s",
            "pitch_deg_per_m_s",
            "roll_deg_per_m_s",
            "blur_px_per_m_s",
        )
        check_bool("motion_blur", self.motion_blur)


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

    def __post_init__(self) -> None:
        check_int("width_px", self.width_px, lo=8)
        check_int("height_px", self.height_px, lo=8)
        check_fields(self, check_bool, "rgb", "depth", "detail")
        check_nonnegative("noise_std", self.noise_std)
        check_fields(self, check_positive, "detail_range_m", "max_occluder_distance_m")
        check_probability("exposure_jitter", self.exposure_jitter)
