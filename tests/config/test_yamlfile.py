"""The one YAML reader: aliases, merge keys and duplicate keys refused, YAML 1.2 floats."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from trailnav.cli.main import main
from trailnav.config import NavigationConfig, load_yaml
from trailnav.config.yamlfile import read_yaml
from trailnav.data import BoxDataset, DatasetError, load_mapping, write_rgb
from trailnav.errors import ConfigError
from trailnav.experiments.grid import ExperimentConfig
from trailnav.ros.config import NodeConfig
from trailnav.training.config import TrainConfig

SRC = Path(__file__).resolve().parents[2] / "src" / "trailnav"


def alias_bomb(path: Path, levels: int = 4) -> Path:
    """A "billion laughs" file: each level lists the one above nine times (9**levels strings)."""
    lines = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels + 1):
        lines.append(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]")
    lines.append(f"controller: *l{levels}")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_exception_alias_bomb_in_run_and_ros_config(tmp_path, capsys):
    bomb = alias_bomb(tmp_path / "bomb.yaml")
    assert bomb.stat().st_size < 1024
    for argv in (
        ["run", "--config", str(bomb), "--source", str(tmp_path / "in.mp4")],
        ["ros", "--config", str(bomb)],
    ):
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert f"{bomb}: line 2: alias *l0: YAML aliases are not accepted" in err, err
        assert len(err) < 400, err  # the value is never printed


def test_exception_merge_key(tmp_path):
    p = tmp_path / "nav.yaml"
    p.write_text("controller:\n  <<: {speed_m_s: 0.4}\n  max_yaw_rate_rad_s: 0.8\n")
    with pytest.raises(ConfigError, match=re.escape(f"{p}: line 2: merge key '<<'")):
        load_yaml(NavigationConfig, p)


def test_exception_duplicate_keys_name_the_key_file_and_line(tmp_path):
    p = tmp_path / "nav.yaml"
    p.write_text(
        "controller:\n  speed_m_s: 0.2\n  max_yaw_rate_rad_s: 0.8\nfilter:\n  kind: paper\n"
        "controller:\n  speed_m_s: 1.0\n"
    )
    with pytest.raises(ConfigError) as info:
        load_yaml(NavigationConfig, p)
    assert str(info.value) == f"{p}: line 6: duplicate key 'controller' (first given on line 1)"
    p.write_text("controller:\n  speed_m_s: 0.2\n  speed_m_s: 1.0\n")
    with pytest.raises(ConfigError, match=re.escape(f"{p}: line 3: duplicate key 'speed_m_s'")):
        load_yaml(NavigationConfig, p)


def test_yaml_1_2_floats_are_numbers(tmp_path):
    p = tmp_path / "nav.yaml"
    p.write_text("controller:\n  speed_m_s: 6e-1\n  max_yaw_rate_rad_s: 1E0\n")
    cfg = load_yaml(NavigationConfig, p)
    assert cfg.controller.speed_m_s == 0.6 and cfg.controller.max_yaw_rate_rad_s == 1.0
    p.write_text(
        "a: 1e6\nb: 1.5e-3\nc: -2E+3\nd: .5e1\ne: 1.0e+300\nf: 12\ng: '1e6'\nh: 1e\ni: e6\n"
        "j: 0.25\nk: .inf\n"
    )
    assert read_yaml(p) == {
        "a": 1e6,
        "b": 1.5e-3,
        "c": -2e3,
        "d": 5.0,
        "e": 1e300,
        "f": 12,
        "g": "1e6",
        "h": "1e",
        "i": "e6",
        "j": 0.25,
        "k": float("inf"),
    }
    assert isinstance(read_yaml(p)["f"], int)


def test_exception_huge_values_are_cut_short(tmp_path):
    p = tmp_path / "nav.yaml"
    p.write_text("camera: " + "x" * 1_000_000 + "\ncontroller:\n  speed_m_s: [" + "1, " * 10**5)
    p.write_text(p.read_text() + "1]\n")
    with pytest.raises(ConfigError) as info:
        load_yaml(NavigationConfig, p)
    assert str(info.value).startswith(f"{p}: camera: expected a mapping for CameraConfig, got 'x")
    assert len(str(info.value)) < 300
    p.write_text("controller:\n  speed_m_s: [" + "1, " * 10**5 + "1]\n")
    with pytest.raises(ConfigError, match=r"expected a number, got \[1, 1, 1, 1, 1, 1, \.\.\.\]$"):
        load_yaml(NavigationConfig, p)


def test_exception_deep_nesting(tmp_path):
    p = tmp_path / "nav.yaml"
    p.write_text("controller: " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ConfigError, match=re.escape(f"{p}: line 1: nested more than 64 levels")):
        load_yaml(NavigationConfig, p)


@pytest.mark.parametrize("cls", [NavigationConfig, ExperimentConfig, TrainConfig, NodeConfig])
def test_every_config_file_refuses_aliases(tmp_path, cls):
    bomb = alias_bomb(tmp_path / "cfg.yaml")
    with pytest.raises(ConfigError, match="line 2: alias"):
        load_yaml(cls, bomb)


def test_mapping_and_yolo_data_yaml_go_through_the_reader(tmp_path):
    mapping = tmp_path / "map.yaml"
    mapping.write_text("ids:\n  1: traversable\n  1: sky\n")
    with pytest.raises(DatasetError, match=re.escape(f"{mapping}: line 3: duplicate key 1")):
        load_mapping(mapping)
    alias_bomb(mapping)
    with pytest.raises(DatasetError, match=re.escape(f"{mapping}: line 2: alias")):
        load_mapping(mapping)
    write_rgb(tmp_path / "images" / "f000.png", np.zeros((8, 8, 3), np.uint8))
    (tmp_path / "labels").mkdir()
    (tmp_path / "labels" / "f000.txt").write_text("0 0.5 0.5 0.5 0.5\n")
    data = tmp_path / "labels" / "data.yaml"
    data.write_text("base: &names [path]\nnames: *names\n")
    with pytest.raises(DatasetError, match=re.escape(f"{data}: line 2: alias *names")):
        BoxDataset(tmp_path / "images", tmp_path / "labels", "yolo")


def test_no_module_reads_yaml_around_the_reader():
    """Only config/yamlfile.py calls PyYAML's readers; everything else goes through it."""
    reader = re.compile(r"yaml\.(safe_load|load|full_load|unsafe_load|compose|parse)\b")
    offenders = [
        str(f.relative_to(SRC))
        for f in SRC.rglob("*.py")
        if f.name != "yamlfile.py" and reader.search(f.read_text())
    ]
    assert offenders == []
