"""Experiments that reproduce the paper's results as numbers (``trailnav experiment``)."""

from trailnav.experiments.paper import FULL, QUICK, PaperGrid, run_paper_experiment

__all__ = ["FULL", "QUICK", "PaperGrid", "run_paper_experiment"]
