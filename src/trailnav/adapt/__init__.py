"""Self-supervised site learning from one walk: labels from where the robot went, a fine-tune."""

from trailnav.adapt.footprint import GroundGrid, ground_grid, path_ahead, path_distances
from trailnav.adapt.labels import FrameLabels, LabelConfig, appearance_distance, label_frame

__all__ = [
    "FrameLabels",
    "GroundGrid",
    "LabelConfig",
    "appearance_distance",
    "ground_grid",
    "label_frame",
    "path_ahead",
    "path_distances",
]
