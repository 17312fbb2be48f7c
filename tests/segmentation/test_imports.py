import subprocess
import sys


def test_no_torch_at_import_time():
    """The runtime (data, backends, metrics, configs) installs and imports without torch."""
    code = (
        "import sys; import trailnav, trailnav.segmentation, trailnav.data, trailnav.training; "
        "import trailnav.segmentation.backends, trailnav.training.evaluate; "
        "assert 'torch' not in sys.modules, 'torch imported'; "
        "assert 'onnxruntime' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_runtime_segments_and_plans_with_torch_unimportable():
    """ONNX Runtime segmenter + planner on a rendered frame, with ``import torch`` made to fail."""
    code = "\n".join(
        [
            "import sys",
            "sys.modules['torch'] = None  # any 'import torch' now raises ImportError",
            "from trailnav.navigation.pipeline import NavigationPipeline",
            "from trailnav.segmentation.backends import OnnxSegmenter, bundled_model_path",
            "from trailnav.config import NavigationConfig",
            "from trailnav.sim import Trail, TrailConfig, build_scene",
            "from trailnav.sim.renderer import Renderer",
            "from trailnav.sim.config import RenderConfig",
            "from trailnav.camera import Camera",
            "trail = Trail(TrailConfig(length_m=20.0), seed=2)",
            "cam = Camera.from_config(NavigationConfig().camera)",
            "size = RenderConfig(width_px=320, height_px=240)",
            "r = Renderer(build_scene(trail, seed=2), cam, size)",
            "frame = r.render(trail.start_pose(), 0.0, 0.5, rgb=True).image",
            "seg = OnnxSegmenter(bundled_model_path('int8'))",
            "pipe = NavigationPipeline(seg, NavigationConfig())",
            "from trailnav.types import Frame",
            "cmd = pipe.step(Frame(frame, 0.0, 0)).command",
            "assert cmd.vx > 0, cmd",
            "assert not [m for m in sys.modules if m.startswith('torch.')], 'torch loaded'",
            "print('ok', cmd.status)",
        ]
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    assert out.stdout.startswith("ok")


def test_trailnav_run_on_a_video_needs_neither_plots_nor_the_simulator_nor_torch(tmp_path):
    """``pip install 'trailnav[runtime]'`` is enough for ``trailnav run`` on a video: the run
    goes through the bundled model with matplotlib, scikit-image, scipy (the simulator's) and
    torch unimportable."""
    import json

    import cv2
    import numpy as np

    video = tmp_path / "walk.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 4.0, (320, 240))
    for i in range(6):
        frame = np.full((240, 320, 3), (40, 140, 60), np.uint8)  # grass
        cv2.fillPoly(
            frame,
            [np.array([[100 + i, 239], [220 + i, 239], [165, 90], [155, 90]])],
            (90, 120, 150),
        )
        frame[:80] = (235, 200, 150)  # sky
        writer.write(frame)
    writer.release()
    code = "\n".join(
        [
            "import sys",
            "for name in ('torch', 'matplotlib', 'skimage', 'scipy'):",
            "    sys.modules[name] = None  # any import of them now raises ImportError",
            "from trailnav.cli.main import main",
            f"rc = main(['run', '--source', {str(video)!r}, '--out', {str(tmp_path / 'out')!r},"
            " '--quiet'])",
            "assert not [m for m in sys.modules if m.startswith(('torch.', 'matplotlib.'))]",
            "sys.exit(rc)",
        ]
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["frames"] == 6 and summary["error"] is None
    assert (tmp_path / "out" / "overlay.mp4").stat().st_size > 0
