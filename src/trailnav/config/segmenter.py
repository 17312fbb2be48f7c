"""Which segmenter runs and where: the model file, ONNX Runtime's providers and threads."""

from __future__ import annotations

from dataclasses import dataclass

from trailnav.config.params import check_params, param

__all__ = ["PROVIDERS_HELP", "SegmenterConfig"]

PROVIDERS_HELP = (
    "ONNX Runtime execution providers: cpu, auto (TensorRT, CUDA, CPU: those installed, e.g. "
    "onnxruntime-gpu on a Jetson), or a comma-separated list such as "
    "TensorrtExecutionProvider,CPUExecutionProvider"
)


@dataclass(frozen=True)
class SegmenterConfig:
    """The segmenter of ``trailnav run`` and the ROS nodes (whose configs extend this one)."""

    model: str = param("", help="ONNX model file (empty: the bundled int8 model)")
    providers: str = param("cpu", help=PROVIDERS_HELP)
    threads: int = param(
        0,
        "",
        (0, 256),
        help="ONNX Runtime CPU threads (0: its default, one per physical core); fewer leave "
        "cores to the camera driver and the locomotion controller",
    )

    def __post_init__(self) -> None:
        check_params(self)

    @property
    def inference_threads(self) -> int | None:
        """``threads`` for ONNX Runtime; None (``threads`` 0) for its default."""
        return self.threads or None
