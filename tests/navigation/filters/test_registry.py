"""The filter registry: every registered filter is built by name and behaves as a path filter.

Parametrized over ``list_filters()``: a new filter is tested here without being listed.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from trailnav.camera import Camera
from trailnav.config import FILTERS, FilterConfig, GeometryConfig
from trailnav.errors import ConfigError
from trailnav.navigation.filters import (
    PathFilter,
    list_filters,
    make_filter,
    register_filter,
    registry,
)
from trailnav.navigation.geometry import TrailGeometry
from trailnav.types import BodyMotion, PathEstimate, TrailObservation

from ..conftest import draw_ground_trail


def observe(camera: Camera, offset_m: float, heading_rad: float = 0.0) -> TrailObservation:
    m = draw_ground_trail(camera, 320, 240, offset_m, heading_rad)
    return TrailGeometry(GeometryConfig(), camera).observe(m)


def with_kind(kind: str) -> FilterConfig:
    """A filter configuration naming ``kind`` even where the configuration knows no such name."""
    cfg = FilterConfig()
    object.__setattr__(cfg, "kind", kind)  # the configuration's own check bypassed
    return cfg


def test_the_configuration_names_exactly_the_registered_filters() -> None:
    assert sorted(FILTERS) == list_filters()


@pytest.mark.parametrize("name", list_filters())
def test_smoke(name: str, camera: Camera) -> None:
    f: PathFilter = make_filter(FilterConfig(kind=name), GeometryConfig())  # type: ignore[arg-type]
    assert not f.update(None, 0.0).valid  # nothing seen: no estimate
    obs = observe(camera, 0.2, 0.1)
    for i in range(4):
        est = f.update(obs, 0.25 * (i + 1), BodyMotion())
        assert isinstance(est, PathEstimate) and est.valid and est.accepted
    assert est.lateral_offset_m == pytest.approx(obs.lateral_offset_m, abs=0.02)
    assert est.heading_error_rad == pytest.approx(obs.heading_error_rad, abs=0.02)
    assert 0.0 < est.confidence <= 1.0
    f.reset()
    assert not f.update(None, 1.5).valid  # the past is forgotten


@pytest.mark.parametrize("name", list_filters())
def test_mirrored_frames_give_mirrored_estimates(name: str, camera: Camera) -> None:
    a = make_filter(FilterConfig(kind=name))  # type: ignore[arg-type]
    b = make_filter(FilterConfig(kind=name))  # type: ignore[arg-type]
    for i, (d, psi) in enumerate([(0.2, 0.1), (0.25, 0.05), (0.15, 0.12)]):
        m = draw_ground_trail(camera, 320, 240, d, psi)
        geo = TrailGeometry(GeometryConfig(), camera)
        ea = a.update(geo.observe(m), 0.25 * i, BodyMotion(0.4, 0.0, 0.0))
        eb = b.update(geo.observe(np.ascontiguousarray(m[:, ::-1])), 0.25 * i, BodyMotion(0.4))
        assert eb.lateral_offset_m == pytest.approx(-ea.lateral_offset_m, abs=1e-9)
        assert eb.heading_error_rad == pytest.approx(-ea.heading_error_rad, abs=1e-9)


@pytest.mark.parametrize("name", list_filters())
def test_non_finite_observations_give_no_nan(name: str, camera: Camera) -> None:
    f = make_filter(FilterConfig(kind=name))  # type: ignore[arg-type]
    f.update(observe(camera, 0.1), 0.0)
    bad = replace(observe(camera, 0.1), lateral_offset_m=math.nan, heading_error_rad=math.inf)
    est = f.update(bad, 0.25, BodyMotion(math.nan, 0.0, 0.0))
    assert not est.accepted
    assert all(math.isfinite(v) for v in (est.lateral_offset_m, est.heading_error_rad))


def test_exception_an_unregistered_name_lists_the_registered_ones() -> None:
    with pytest.raises(
        ConfigError, match=r"filter.kind: 'kalman'.*\['improved', 'none', 'paper'\]"
    ):
        make_filter(with_kind("kalman"))


def test_a_new_filter_registers_and_builds_by_name(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))

    @register_filter("frozen")
    class Frozen:
        def __init__(self, cfg: FilterConfig, geometry: GeometryConfig | None = None) -> None:
            self.cfg, self.geometry = cfg, geometry

        def update(self, obs, stamp_s, motion=None):  # type: ignore[no-untyped-def]
            return PathEstimate(False, 0.0, 0.0, 0.0, 0.0, stamp_s, accepted=False)

        def reset(self) -> None:
            pass

    assert "frozen" in list_filters()
    geometry = GeometryConfig()
    f = make_filter(with_kind("frozen"), geometry)
    assert isinstance(f, Frozen) and f.geometry is geometry
    with pytest.raises(ConfigError, match="'improved' is registered already"):
        register_filter("improved")(Frozen)
