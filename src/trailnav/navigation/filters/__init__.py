"""The path filters, by name: learning only, the paper's compensation, the improved filter.

Importing the package imports each filter's module, which registers the filter
(:func:`register_filter`); :func:`make_filter` builds the one a configuration names.
"""

from trailnav.navigation.filters.compensation import PaperCompensation
from trailnav.navigation.filters.improved import MotionKalmanFilter
from trailnav.navigation.filters.learning import PerFramePath
from trailnav.navigation.filters.registry import (
    FilterFactory,
    PathFilter,
    list_filters,
    make_filter,
    register_filter,
)

__all__ = [
    "FilterFactory",
    "MotionKalmanFilter",
    "PaperCompensation",
    "PathFilter",
    "PerFramePath",
    "list_filters",
    "make_filter",
    "register_filter",
]
