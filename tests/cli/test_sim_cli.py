import csv
import json
import os
import platform
import sys

import cv2
import pytest

from helpers.benchrows import check_planner_rows
from trailnav.cli.main import main
from trailnav.experiments.grid import wilson_interval


def test_sim_grid_writes_every_output(tmp_path):
    out = tmp_path / "sim"
    rc = main(
        [
            "sim", "--trails", "2", "--speeds", "0.8", "--filters", "none", "improved",
            "--perception", "oracle", "--length", "6", "--out", str(out),
            "--json", str(tmp_path / "s.json"), "--quiet", "--workers", "1",
        ]
    )  # fmt: skip
    assert rc == 0
    for name in ("runs.csv", "summary.md", "summary.json", "success_vs_speed.png", "config.yaml"):
        assert (out / name).exists(), name
    groups = json.loads((tmp_path / "s.json").read_text())["groups"]
    assert json.loads((out / "summary.json").read_text())["groups"] == groups
    assert {g["filter"] for g in groups} == {"none", "improved"}
    with (out / "runs.csv").open() as fh:
        runs = list(csv.DictReader(fh))
    assert len(runs) == 4
    table = [
        [c.strip() for c in line.strip("|").split("|")]
        for line in (out / "summary.md").read_text().splitlines()[2:]
    ]
    assert len(table) == len(groups)
    for g, cells in zip(groups, table, strict=True):
        assert g["perception"] == "oracle" and g["speed_m_s"] == 0.8
        mine = [r for r in runs if r["filter"] == g["filter"]]
        # Oracle perception on 6 m trails: every run reaches the end.
        assert g["trails"] == len(mine) == 2 and g["successes"] == 2 and g["success_rate"] == 1.0
        assert all(r["success"] == "True" and r["outcome"] == "success" for r in mine)
        assert g["ci95"] == pytest.approx(wilson_interval(2, 2), abs=1e-4)
        assert g["mean_distance_m"] == pytest.approx(6.0, abs=0.05)
        assert g["max_abs_lateral_m"] < 0.3  # well inside the trail's half width
        # The markdown table says what summary.json says.
        assert cells[:6] == [
            "oracle",
            g["filter"],
            "0.8",
            "2",
            "100.0 %",
            f"{100 * g['ci95'][0]:.1f}-100.0 %",
        ]
        assert cells[6] == f"{g['mean_distance_m']:.1f}" and cells[-1] == "-"


def test_the_video_flag_records_one_run(tmp_path):
    path = tmp_path / "run.mp4"
    rc = main(["sim", "--video", str(path), "--length", "3", "--speeds", "0.8", "--seed", "4"])
    assert rc == 0
    cap = cv2.VideoCapture(str(path))
    ok, frame = cap.read()
    assert ok and frame.shape == (480, 640, 3)
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) >= 10  # about 4 frames per second of run


def test_sim_look_and_assets_go_into_the_grid_and_its_config(tmp_path, monkeypatch):
    import yaml

    from trailnav.experiments import grid

    scenes = []
    real = grid.run_closed_loop

    def spy(*args, **kwargs):
        scenes.append(kwargs["scene_cfg"])
        return real(*args, **kwargs)

    monkeypatch.setattr(grid, "run_closed_loop", spy)
    base = ["sim", "--trails", "2", "--speeds", "0.8", "--filters", "none", "--length", "2"]
    base += ["--quiet", "--workers", "1"]
    assert main([*base, "--out", str(tmp_path / "plain")]) == 0
    saved = yaml.safe_load((tmp_path / "plain" / "config.yaml").read_text())["scene"]
    assert (saved["look"], saved["assets"]) == ("procedural", "all")  # the defaults
    assert saved["site"] is None
    args = [*base, "--look", "photo", "--assets", "heldout", "--site", "2"]
    assert main([*args, "--out", str(tmp_path / "photo")]) == 0
    saved = yaml.safe_load((tmp_path / "photo" / "config.yaml").read_text())["scene"]
    assert (saved["look"], saved["assets"], saved["site"]) == ("photo", "heldout", 2)
    assert [(c.look, c.assets, c.site) for c in scenes] == [("procedural", "all", None)] * 2 + [
        ("photo", "heldout", 2)
    ] * 2


def test_sim_bad_arguments_exit_with_a_message(tmp_path, capsys):
    assert main(["sim", "--trails", "0", "--out", str(tmp_path)]) == 1
    assert "--trails" in capsys.readouterr().err
    assert main(["sim", "--fault-rate", "2", "--out", str(tmp_path)]) == 1
    assert main(["sim", "--fault-duration", "2", "1", "--out", str(tmp_path)]) == 1
    assert "--fault-duration" in capsys.readouterr().err
    assert main(["demo", "--fault-duration", "-1", "1", "--out", str(tmp_path / "d")]) == 1
    assert "--fault-duration" in capsys.readouterr().err


def test_bench_planner_json(tmp_path):
    path = tmp_path / "b.json"
    assert main(["bench", "planner", "--frames", "20", "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    check_planner_rows(data["results"])
    assert data["machine"]["cpus"] == os.cpu_count()
    assert data["machine"]["python"] == platform.python_version()


def test_sim_model_perception_follows_a_trail_with_the_bundled_model(tmp_path):
    """The shipped model, segmenting rendered RGB frames, keeps the robot on a short trail."""
    out = tmp_path / "model"
    rc = main(
        [
            "sim", "--perception", "model", "--trails", "1", "--speeds", "0.8", "--filters",
            "improved", "--length", "8", "--seed", "3", "--workers", "1", "--quiet",
            "--out", str(out),
        ]
    )  # fmt: skip
    assert rc == 0
    (group,) = json.loads((out / "summary.json").read_text())["groups"]
    assert group["perception"] == "model" and group["success_rate"] == 1.0


def test_sim_model_perception_with_a_missing_model_fails_before_running(tmp_path, capsys):
    missing = tmp_path / "nope.onnx"
    rc = main(["sim", "--perception", "model", "--model", str(missing), "--out", str(tmp_path)])
    assert rc == 1
    err = capsys.readouterr().err
    assert str(missing) in err and "not found" in err
    assert not (tmp_path / "runs.csv").exists()


def test_demo_writes_its_video_and_summary_with_the_bundled_model(tmp_path):
    out = tmp_path / "demo"
    rc = main(["demo", "--out", str(out), "--length", "5", "--trails", "1", "--seed", "2"])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["recorded_run"]["perception"] == "model"
    assert summary["recorded_run"]["outcome"] == "success"
    assert {r["filter"] for r in summary["comparison"]} == {"none", "paper", "improved"}
    cap = cv2.VideoCapture(str(out / "demo.mp4"))
    assert cap.read()[0] and int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) >= 20
    assert "Filter comparison" in (out / "summary.md").read_text()


def test_bench_pipeline_reports_both_rates_and_their_ratio(tmp_path, tiny_onnx_model):
    path = tmp_path / "p.json"
    rc = main(
        [
            "bench", "pipeline", "--model", str(tiny_onnx_model), "--sizes", "320x240",
            "--frames", "3", "--json", str(path),
        ]
    )  # fmt: skip
    assert rc == 0
    doc = json.loads(path.read_text())
    res = {r["name"]: r["value"] for r in doc["results"]}
    assert res["segment_only_320x240"] > 0 and res["pipeline_320x240"] > 0
    ratio = res["pipeline_320x240"] / res["segment_only_320x240"]
    assert abs(res["pipeline_ratio_320x240"] - ratio) < 1e-9
    assert res["plan_ms_320x240"] > 0 and doc["model"] == str(tiny_onnx_model)


@pytest.mark.parametrize(
    ("target", "modules", "words"),
    [
        ("ros", ("rospy",), "bench ros needs rospy"),
        ("ros2", ("rclpy", "trailnav.ros.node2"), "bench ros2 needs rclpy"),
    ],
)
def test_bench_ros_without_ros_says_what_to_install(target, modules, words, monkeypatch, capsys):
    for module in modules:  # the client library (and a node module already loaded) is missing
        monkeypatch.setitem(sys.modules, module, None)  # importing it raises ImportError
    assert main(["bench", target, "--seconds", "1"]) == 1
    err = capsys.readouterr().err
    assert words in err and ("apt-get install" in err if target == "ros" else "pip install" in err)


@pytest.mark.parametrize(
    "yaml_text, words",
    [
        ("perceptions: [lidar]\n", "perceptions[0]: 'lidar' is not one of"),
        ("filters: [kalman]\n", "filters[0]: 'kalman' is not one of"),
        ("trails: 0\n", "trails: expected an integer >= 1, got 0"),
        ("trails: -3\n", "trails: expected an integer >= 1, got -3"),
        ("workers: -2\n", "workers: expected an integer >= 0"),
        ("loop:\n  perception_hz: -4.0\n", "loop.perception_hz: expected a finite number > 0"),
    ],
)
def test_yaml_that_would_do_nothing_or_the_wrong_thing_is_refused(
    tmp_path, capsys, yaml_text, words
):
    cfg = tmp_path / "exp.yaml"
    cfg.write_text(yaml_text)
    out = tmp_path / "out"
    assert main(["sim", "--config", str(cfg), "--out", str(out), "--quiet"]) == 1
    assert words in capsys.readouterr().err
    assert not (out / "runs.csv").exists()


@pytest.mark.parametrize("hz", ["inf", "nan", "0"])
def test_hz_must_be_positive_and_finite(tmp_path, capsys, hz):
    """The flag is refused by its field's declared range, naming the flag, before any run."""
    assert main(["sim", "--hz", hz, "--trails", "1", "--out", str(tmp_path / "o")]) == 1
    assert "--hz: expected a finite number > 0 Hz, got" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_flag_value_of_the_wrong_type_is_a_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as err:
        main(["sim", "--hz", "fast", "--out", str(tmp_path / "o")])
    assert err.value.code == 2
    assert "argument --hz: expected a number, got 'fast'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as err:
        main(["sim", "--filters", "kalman", "--out", str(tmp_path / "o")])
    assert err.value.code == 2
    assert "argument --filters: invalid choice: 'kalman'" in capsys.readouterr().err


def test_negative_workers_flag_is_refused(tmp_path, capsys):
    assert main(["sim", "--workers", "-1", "--trails", "1", "--out", str(tmp_path / "o")]) == 1
    assert "workers: expected an integer >= 0" in capsys.readouterr().err


def test_sim_forks_and_branch_reach_every_run_and_the_summary_counts_wrong_branches(tmp_path):
    import yaml

    out = tmp_path / "forks"
    rc = main(
        [
            "sim", "--forks", "2", "--branch", "route:left,right", "--length", "20",
            "--trails", "3", "--speeds", "0.6", "--filters", "improved", "--out", str(out),
            "--quiet", "--workers", "1",
        ]
    )  # fmt: skip
    assert rc == 0
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["scene"]["forks"] == 2
    assert saved["navigation"]["fork"]["branch"] == "route:left,right"
    (group,) = json.loads((out / "summary.json").read_text())["groups"]
    with (out / "runs.csv").open() as fh:
        runs = list(csv.DictReader(fh))
    wrong = sum(r["outcome"] == "wrong_branch" for r in runs)
    assert group["wrong_branch_rate"] == wrong / len(runs) == wrong / group["trails"]
    head, _, row = (out / "summary.md").read_text().splitlines()[:3]
    assert "| wrong branch |" in head
    assert f"| {100 * group['wrong_branch_rate']:.1f} % |" in row


def test_sim_refuses_a_heading_intent_and_too_many_forks(tmp_path, capsys):
    args = ["sim", "--trails", "1", "--out", str(tmp_path / "o")]
    assert main([*args, "--branch", "heading:30"]) == 1
    err = capsys.readouterr().err
    assert (
        "--branch (navigation.fork.branch) 'heading:30'" in err
        and "left, right, straight or route" in err
    )
    assert main([*args, "--forks", "5"]) == 1
    assert "--forks: expected an integer in [0, 4]" in capsys.readouterr().err
    assert main([*args, "--branch", "up"]) == 1
    assert "branch: 'up' in 'up' is not a branch" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_sim_fork_kinds_reach_the_scene_and_the_default_keeps_the_y_forks():
    from trailnav.cli.main import build_parser
    from trailnav.cli.sim import experiment_from_args
    from trailnav.sim.world import run_network

    def grid(*flags: str):
        return experiment_from_args(build_parser().parse_args(["sim", "--forks", "2", *flags]))

    default, y = grid(), grid("--fork-kinds", "y")
    mixed = grid("--fork-kinds", "t", "cross", "--branch", "left")
    assert default.scene == y.scene and default.scene.fork_kinds == ("y",)
    assert mixed.scene.fork_kinds == ("t", "cross")
    kinds = set()
    for seed in (0, 1):
        a, b = (run_network(seed, c.loop, c.navigation, c.trail, c.scene) for c in (default, y))
        assert (a.route.xy == b.route.xy).all() and a.route.cfg == b.route.cfg
        assert [f.kind for f in a.forks] == ["y", "y"]
        net = run_network(seed, mixed.loop, mixed.navigation, mixed.trail, mixed.scene)
        kinds |= {f.kind for f in net.forks}
    assert kinds == {"t", "cross"}


def test_sim_refuses_an_unknown_or_repeated_fork_kind(tmp_path, capsys):
    args = ["sim", "--trails", "1", "--out", str(tmp_path / "o"), "--forks", "1"]
    with pytest.raises(SystemExit) as exc:
        main([*args, "--fork-kinds", "x"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "argument --fork-kinds: invalid choice: 'x' (choose from y, t, cross, spur)" in err
    assert main([*args, "--fork-kinds", "t", "t"]) == 1
    assert "--fork-kinds: ['t', 't'] names a kind twice" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
