"""Procedural garden and city simulator: trail, scene, renderer with exact labels."""

from trailnav.sim.city import CITY_TRAIL
from trailnav.sim.config import RenderConfig, SceneConfig, TrailConfig, TrotConfig
from trailnav.sim.raster import CITYSCAPES_IDS
from trailnav.sim.render_post import trot_disturbance
from trailnav.sim.renderer import Rendered, Renderer
from trailnav.sim.scene import Scene, build_scene
from trailnav.sim.sprites import Occluder
from trailnav.sim.trail import Trail, TrailProjection

__all__ = [
    "CITYSCAPES_IDS",
    "CITY_TRAIL",
    "Occluder",
    "RenderConfig",
    "Rendered",
    "Renderer",
    "Scene",
    "SceneConfig",
    "Trail",
    "TrailConfig",
    "TrailProjection",
    "TrotConfig",
    "build_scene",
    "trot_disturbance",
]
