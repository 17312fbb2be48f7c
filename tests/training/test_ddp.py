import json
import os
import subprocess
import sys
from pathlib import Path

import torch

from trailnav.config import to_dict
from trailnav.training import load_checkpoint


def test_ddp_two_processes_gloo(tiny_data, tmp_path, make_cfg):
    """torchrun --nproc-per-node 2 on CPU: DDP with gloo trains and rank 0 writes the run."""
    cfg = make_cfg(tiny_data, epochs=1)
    (tmp_path / "cfg.json").write_text(json.dumps(to_dict(cfg)))
    worker = Path(__file__).with_name("ddp_worker.py")
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "torch.distributed.run",
            "--standalone",
            "--nproc-per-node",
            "2",
            str(worker),
            str(tmp_path / "cfg.json"),
            str(tmp_path / "run"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    summaries = [
        json.loads(line.split(" ", 1)[1])
        for line in proc.stdout.splitlines()
        if line.startswith("SUMMARY")
    ]
    assert len(summaries) == 2 and all(s["world_size"] == 2 for s in summaries)
    state = load_checkpoint(tmp_path / "run/last.pt")
    assert state["epoch"] == 0 and len(state["history"]) == 1
    assert all(torch.isfinite(v).all() for v in state["model"].values() if v.is_floating_point())
