"""Everything between a class map and a velocity command, one section per component."""

from __future__ import annotations

from dataclasses import dataclass, field

from trailnav.config.camera import CameraConfig
from trailnav.config.controller import ControllerConfig
from trailnav.config.filters import FilterConfig
from trailnav.config.forks import ForkConfig
from trailnav.config.geometry import GeometryConfig
from trailnav.config.params import check_params
from trailnav.config.scene import SceneConfig

__all__ = ["NavigationConfig"]


@dataclass(frozen=True)
class NavigationConfig:
    """Everything between a class map and a velocity command."""

    camera: CameraConfig = field(default_factory=CameraConfig)
    geometry: GeometryConfig = field(default_factory=GeometryConfig)
    filter: FilterConfig = field(default_factory=FilterConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    fork: ForkConfig = field(default_factory=ForkConfig)

    def __post_init__(self) -> None:
        check_params(self)
