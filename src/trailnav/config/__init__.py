"""Configuration: one frozen dataclass per component, units in the names.

The camera's, the segmenter's and the navigation pipeline's dataclasses are here, one module per
component (:class:`NavigationConfig` composes them); the simulator, training and ROS nodes keep
theirs beside their code. Each tunable field declares its unit, range and help once, with
:func:`~trailnav.config.params.param`; ``__post_init__`` checks every field against that
declaration (:func:`check_params`), with the shared checks of :mod:`.checks`
(:func:`check_number`, :func:`check_int`, :func:`check_pair`, :func:`check_choice`, ...) for
the rest, and raises :class:`~trailnav.errors.ConfigError` naming the field, e.g.
``latency_s: expected a finite number in [0, 2] s, got -1``. The CLI flags and the ROS
parameters that set a field are generated from its declaration. YAML files only
fill these dataclasses (:mod:`.loading`); unknown keys are errors, and :func:`from_dict` /
:func:`load_yaml` name the full dotted path and the file
(``nav.yaml: filter.improved.latency_s: ...``). :func:`to_dict` gives the resolved
configuration that is written next to every run so results can be reproduced.
"""

from __future__ import annotations

from trailnav.config.camera import CameraConfig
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
from trailnav.config.controller import ControllerConfig
from trailnav.config.filters import (
    FILTERS,
    CompensationConfig,
    FilterConfig,
    FilterKind,
    ImprovedFilterConfig,
    PixelGeometryConfig,
)
from trailnav.config.forks import BranchIntent, ForkConfig, parse_intent
from trailnav.config.geometry import GeometryConfig
from trailnav.config.loading import from_dict, load_yaml, to_dict
from trailnav.config.navigation import NavigationConfig
from trailnav.config.params import Param, check_params, param
from trailnav.config.scene import SceneConfig
from trailnav.config.segmenter import SegmenterConfig

__all__ = [
    "FILTERS",
    "BranchIntent",
    "CameraConfig",
    "CompensationConfig",
    "ControllerConfig",
    "FilterConfig",
    "FilterKind",
    "ForkConfig",
    "GeometryConfig",
    "ImprovedFilterConfig",
    "NavigationConfig",
    "Param",
    "PixelGeometryConfig",
    "SceneConfig",
    "SegmenterConfig",
    "check_bool",
    "check_choice",
    "check_fields",
    "check_instance",
    "check_int",
    "check_nonnegative",
    "check_number",
    "check_pair",
    "check_params",
    "check_positive",
    "check_probability",
    "check_str",
    "from_dict",
    "load_yaml",
    "param",
    "parse_intent",
    "to_dict",
]
