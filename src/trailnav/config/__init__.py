"""Configuration: one frozen dataclass per component, units in the names.

The camera's and the navigation pipeline's dataclasses are in :mod:`.navigation`; the
simulator, training and ROS nodes keep theirs beside their code. Every config dataclass checks
its own fields in ``__post_init__`` with the shared checks of :mod:`.checks`
(:func:`check_number`, :func:`check_positive`, :func:`check_probability`, :func:`check_int`,
:func:`check_pair`, :func:`check_choice`, ...) and raises :class:`~trailnav.errors.ConfigError`
naming the field, e.g. ``latency_s: expected a finite number >= 0, got -1``. YAML files only
fill these dataclasses (:mod:`.loading`); unknown keys are errors, and :func:`from_dict` /
:func:`load_yaml` name the full dotted path and the file
(``nav.yaml: filter.improved.latency_s: ...``). :func:`to_dict` gives the resolved
configuration that is written next to every run so results can be reproduced.
"""

from __future__ import annotations

from trailnav.config.checks import (
    check_bool,
    check_choice,
    check_fields,
    check_instance,
    check_int,
    check_nonnegative,
    check_number,
    check_pair,
    check_positive,
    check_probability,
    check_str,
)
from trailnav.config.loading import from_dict, load_yaml, to_dict
from trailnav.config.navigation import (
    FILTERS,
    CameraConfig,
    CompensationConfig,
    ControllerConfig,
    FilterConfig,
    FilterKind,
    GeometryConfig,
    GeometrySpace,
    ImprovedFilterConfig,
    NavigationConfig,
    SceneConfig,
)

__all__ = [
    "FILTERS",
    "CameraConfig",
    "CompensationConfig",
    "ControllerConfig",
    "FilterConfig",
    "FilterKind",
    "GeometryConfig",
    "GeometrySpace",
    "ImprovedFilterConfig",
    "NavigationConfig",
    "SceneConfig",
    "check_bool",
    "check_choice",
    "check_fields",
    "check_instance",
    "check_int",
    "check_nonnegative",
    "check_number",
    "check_pair",
    "check_positive",
    "check_probability",
    "check_str",
    "from_dict",
    "load_yaml",
    "to_dict",
]
