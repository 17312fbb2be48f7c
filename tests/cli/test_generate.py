import json

from trailnav.cli.main import main
from trailnav.data import BoxDataset


def test_generate_cli(tmp_path, capsys):
    out = tmp_path / "g"
    args = [
        "generate",
        "--domain",
        "garden",
        "--n",
        "2",
        "--out",
        str(out),
        "--width",
        "64",
        "--height",
        "48",
        "--frames-per-scene",
        "2",
        "--speeds",
        "0.5",
        "--quiet",
        "--format",
        "yolo",
    ]
    assert main(args) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["frames"]) == 2
    assert all(f["speed_m_s"] == 0.5 for f in manifest["frames"])
    assert manifest["config"]["box_format"] == "yolo"
    assert len(BoxDataset(out / "images", out / "labels_yolo", "yolo")) == 2
    assert "wrote 2 garden frames" in capsys.readouterr().out


def test_exception(tmp_path, capsys):
    assert main(["generate", "--domain", "garden", "--n", "0", "--out", str(tmp_path)]) == 1
    assert "n: expected an integer >= 1, got 0" in capsys.readouterr().err
