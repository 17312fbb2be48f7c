"""The experiment harness: closed-loop grids, fault maps, the paper, reports, videos, walks."""

from trailnav.experiments.paper import FULL, QUICK, PaperGrid, run_paper_experiment

__all__ = ["FULL", "QUICK", "PaperGrid", "run_paper_experiment"]
