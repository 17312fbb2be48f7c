"""A renamed setting's old YAML key is refused with an error that names the new key."""

from __future__ import annotations

import pytest

from trailnav.config import load_yaml
from trailnav.errors import ConfigError
from trailnav.experiments.grid import ExperimentConfig
from trailnav.ros.config import Node2Config, NodeConfig


@pytest.mark.parametrize("cls", [NodeConfig, Node2Config])
def test_the_nodes_old_watchdog_key_names_the_no_frame_timeout(tmp_path, cls) -> None:
    p = tmp_path / "node.yaml"
    p.write_text("watchdog_s: 0.3\n")
    with pytest.raises(ConfigError) as info:
        load_yaml(cls, p)
    assert str(info.value) == (
        f"{p}: watchdog_s: renamed to no_frame_timeout_s; write no_frame_timeout_s instead"
    )
    p.write_text("no_frame_timeout_s: 0.3\nsegment_time_limit_s: 0.2\n")
    cfg = load_yaml(cls, p)
    assert (cfg.no_frame_timeout_s, cfg.segment_time_limit_s) == (0.3, 0.2)


def test_the_closed_loops_old_watchdog_key_names_the_no_frame_timeout(tmp_path) -> None:
    p = tmp_path / "grid.yaml"
    p.write_text("trails: 2\nloop:\n  watchdog_s: 0.0\n")
    with pytest.raises(ConfigError) as info:
        load_yaml(ExperimentConfig, p)
    assert (info.value.file, info.value.path) == (str(p), "loop.watchdog_s")
    assert "renamed to loop.no_frame_timeout_s" in str(info.value)
    p.write_text("trails: 2\nloop:\n  no_frame_timeout_s: 0.0\n")
    assert load_yaml(ExperimentConfig, p).loop.no_frame_timeout_s == 0.0


def test_the_two_timeouts_are_separate_settings_of_the_node() -> None:
    cfg = NodeConfig(no_frame_timeout_s=1.0, segment_time_limit_s=0.2)
    assert (cfg.no_frame_timeout_s, cfg.segment_time_limit_s) == (1.0, 0.2)
    with pytest.raises(ConfigError, match=r"^segment_time_limit_s: expected a finite number in"):
        NodeConfig(segment_time_limit_s=0.0)
