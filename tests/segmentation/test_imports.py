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
