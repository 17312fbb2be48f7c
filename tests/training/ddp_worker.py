"""Run by test_ddp under torchrun: one tiny training per process (gloo on CPU)."""

import json
import sys
from pathlib import Path

import torch

from trailnav.config import from_dict
from trailnav.training import TrainConfig, train

torch.set_num_threads(1)
cfg = from_dict(TrainConfig, json.loads(Path(sys.argv[1]).read_text()))
summary = train(cfg, sys.argv[2])
print("SUMMARY", json.dumps({"world_size": summary["world_size"], "epochs": summary["epochs_run"]}))
