"""The path filters by name: what each must offer, how it is registered and built.

Each filter module registers its class under the name the configuration uses
(``FilterConfig.kind``, one of :data:`~trailnav.config.FILTERS`)::

    @register_filter("improved")
    class MotionKalmanFilter: ...

:func:`make_filter` is the one constructor the planner and the benchmarks call; a name that no
filter registered raises an error listing those that did. :func:`list_filters` gives the names,
so a test parametrized over it covers a new filter without being told.
"""

from __future__ import annotations

import typing
from collections.abc import Callable
from typing import Protocol, TypeVar

from trailnav.config import FilterConfig, GeometryConfig, PixelGeometryConfig
from trailnav.errors import ConfigError
from trailnav.types import BodyMotion, PathEstimate, TrailObservation

__all__ = ["FilterFactory", "PathFilter", "list_filters", "make_filter", "register_filter"]


class PathFilter(Protocol):
    """What the planner needs from a path filter."""

    def update(
        self, obs: TrailObservation | None, stamp_s: float, motion: BodyMotion | None = None
    ) -> PathEstimate:
        """Fuse one frame's observation (None: none) taken at ``stamp_s``."""
        ...

    def reset(self) -> None:
        """Forget the past."""
        ...


class FilterFactory(Protocol):
    """A registered filter: called with the filter settings and the geometry's."""

    def __call__(self, cfg: FilterConfig, geometry: GeometryConfig | None = None) -> PathFilter:
        """The filter, built from ``cfg`` (and ``geometry``'s look-ahead chord)."""
        ...


_F = TypeVar("_F", bound=FilterFactory)
_REGISTRY: dict[str, FilterFactory] = {}


def register_filter(name: str) -> Callable[[_F], _F]:
    """Register a filter class (or factory) under ``name``; a decorator.

    Raises:
        ConfigError: ``name`` is registered already.
    """

    def add(factory: _F) -> _F:
        if name in _REGISTRY:
            raise ConfigError(
                f"register_filter: {name!r} is registered already (by {_REGISTRY[name]!r}); "
                "give the new filter a name of its own"
            )
        _REGISTRY[name] = factory
        return factory

    return add


def list_filters() -> list[str]:
    """The registered filter names, sorted.

    >>> list_filters()
    ['improved', 'none', 'paper']
    """
    return sorted(_REGISTRY)


def make_filter(
    cfg: FilterConfig,
    geometry: GeometryConfig | None = None,
    pixel: PixelGeometryConfig | None = None,
) -> PathFilter:
    """The path filter named by ``cfg.kind``: "none" (learning only), "paper" or "improved".

    ``geometry`` gives the filters the look-ahead chord they report (and the paper's the
    reference distances of its metric fit). ``pixel`` (an experiment's: the paper's pixel-space
    geometry) goes to the filters that can fit in pixel space (``PIXEL_SPACE``, the paper's
    two); the others work on the ground plane whatever it is.

    Raises:
        ConfigError: no filter is registered under ``cfg.kind``.
    """
    factory = _REGISTRY.get(cfg.kind)
    if factory is None:
        raise ConfigError(
            f"filter.kind: {cfg.kind!r} is not a registered filter; expected one of "
            f"{list_filters()}"
        )
    if pixel is not None and getattr(factory, "PIXEL_SPACE", False):
        in_pixels = typing.cast(Callable[..., PathFilter], factory)  # it takes pixel=
        return in_pixels(cfg, geometry, pixel=pixel)
    return factory(cfg, geometry)
