"""Navigation: trail geometry, path filters, controller, planner and the whole pipeline."""

from trailnav.navigation.compensation import PaperCompensation, PerFramePath
from trailnav.navigation.control import Controller
from trailnav.navigation.filter import MotionKalmanFilter, PathFilter, make_filter
from trailnav.navigation.geometry import TrailGeometry
from trailnav.navigation.observation import observe_trail, validate_class_map
from trailnav.navigation.pipeline import NavigationPipeline, PipelineOutput
from trailnav.navigation.planner import Planner, PlannerOutput

__all__ = [
    "Controller",
    "MotionKalmanFilter",
    "NavigationPipeline",
    "PaperCompensation",
    "PathFilter",
    "PerFramePath",
    "PipelineOutput",
    "Planner",
    "PlannerOutput",
    "TrailGeometry",
    "make_filter",
    "observe_trail",
    "validate_class_map",
]
