"""Navigation: geometry, path filters, plausibility, controller, planner, pipeline, driver."""

from trailnav.navigation.control import Controller
from trailnav.navigation.driver import Driver
from trailnav.navigation.filters import (
    MotionKalmanFilter,
    PaperCompensation,
    PathFilter,
    PerFramePath,
    list_filters,
    make_filter,
)
from trailnav.navigation.geometry import TrailGeometry
from trailnav.navigation.observation import observe_trail, validate_class_map
from trailnav.navigation.pipeline import NavigationPipeline, PipelineOutput
from trailnav.navigation.planner import Planner, PlannerOutput
from trailnav.navigation.plausibility import PlausibilityStage, trail_plausibility

__all__ = [
    "Controller",
    "Driver",
    "MotionKalmanFilter",
    "NavigationPipeline",
    "PaperCompensation",
    "PathFilter",
    "PerFramePath",
    "PipelineOutput",
    "Planner",
    "PlannerOutput",
    "PlausibilityStage",
    "TrailGeometry",
    "list_filters",
    "make_filter",
    "observe_trail",
    "trail_plausibility",
    "validate_class_map",
]
