"""ERFNet (Romera et al., T-ITS 2018) and the paper's reduced variant with skip connections.

The network design follows the reference implementation (Eromera/erfnet_pytorch):

- encoder: downsampler 3->16 (1/2), downsampler 16->64 (1/4), ``encoder_blocks`` x
  non-bottleneck-1D(64), downsampler 64->128 (1/8), ``dilated_rounds`` x non-bottleneck-1D(128)
  with dilations 2, 4, 8, 16;
- decoder: upsampler 128->64 (1/4), ``decoder_blocks[0]`` x non-bottleneck-1D(64), upsampler
  64->16 (1/2), ``decoder_blocks[1]`` x non-bottleneck-1D(16), a final 2x2 ConvTranspose 16->C.

A downsampler concatenates a stride-2 3x3 convolution with a 2x2 max-pool; an upsampler is a
stride-2 3x3 ConvTranspose; a non-bottleneck-1D block factorises each 3x3 convolution into 3x1 and
1x3 (the second pair dilated) with a residual connection. All blocks end with BatchNorm + ReLU.

Models are built through the registry (:func:`trailnav.segmentation.create_model`); see
``docs/models.md`` for the reading of the paper's "from 5 to 3 and from 3 to 2".
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from trailnav.config import check_int
from trailnav.errors import ConfigError
from trailnav.segmentation.errors import ModelError
from trailnav.segmentation.registry import register_model

__all__ = [
    "ERFNet",
    "ERFNetConfig",
    "check_input",
    "check_model_shape",
    "count_parameters",
    "erfnet",
    "erfnet_pegasus",
    "erfnet_pegasus_fast",
    "erfnet_pegasus_lite",
]


@dataclass(frozen=True)
class ERFNetConfig:
    """Architecture of one ERFNet variant (everything needed to rebuild it).

    Attributes:
        num_classes: output channels (3 for trailnav, 20 for Cityscapes' 19 + void).
        input_size: (height, width) in pixels the model is trained and exported for; both must
            be multiples of 8 (three stride-2 stages).
        encoder_blocks: non-bottleneck-1D blocks in the 64-channel encoder stage (reference 5).
        dilated_rounds: rounds of the 4 dilated 128-channel blocks (reference 2).
        dilations: the dilations of one round (reference 2, 4, 8, 16).
        decoder_blocks: non-bottleneck-1D blocks after each upsampler, (64-ch, 16-ch); ref (2, 2).
        skip_connections: add the encoder's 1/4 (64-ch) and 1/2 (16-ch) features to the decoder's
            upsampler outputs of the same resolution (the paper's two skip connections).
        dropout_64: Dropout2d probability in the 64-channel encoder blocks (reference 0.03).
        dropout_128: Dropout2d probability in the 128-channel encoder blocks (reference 0.3).
        channels: feature channels at 1/2, 1/4 and 1/8 resolution (reference 16, 64, 128); the
            docstrings below name the stages by the reference widths.
    """

    num_classes: int = 3
    input_size: tuple[int, int] = (480, 640)
    encoder_blocks: int = 5
    dilated_rounds: int = 2
    dilations: tuple[int, ...] = (2, 4, 8, 16)
    decoder_blocks: tuple[int, int] = (2, 2)
    skip_connections: bool = False
    dropout_64: float = 0.03
    dropout_128: float = 0.3
    channels: tuple[int, int, int] = (16, 64, 128)
    name: str = field(default="erfnet")

    def __post_init__(self) -> None:
        check_model_shape(self.num_classes, self.input_size)
        check_int("encoder_blocks", self.encoder_blocks, lo=0)
        check_int("dilated_rounds", self.dilated_rounds, lo=0)
        blocks = tuple(self.decoder_blocks)
        if len(blocks) != 2 or not all(isinstance(b, int) and b >= 0 for b in blocks):
            raise ConfigError(
                f"expected 2 block counts >= 0 (64-ch, 16-ch), got {self.decoder_blocks}",
                path="decoder_blocks",
            )
        c2, c4, c8 = self.channels if len(self.channels) == 3 else (0, 0, 0)
        if not 3 < c2 < c4 < c8:
            raise ConfigError(
                f"expected 3 increasing widths > 3 (1/2, 1/4, 1/8), got {self.channels}",
                path="channels",
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain data (lists for tuples) for checkpoints and ONNX metadata."""
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


class DownsamplerBlock(nn.Module):
    """Concatenation of a stride-2 3x3 conv (out - in channels) and a 2x2 max-pool (in)."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(
            in_channels, out_channels - in_channels, 3, stride=2, padding=1, bias=True
        )
        self.pool = nn.MaxPool2d(2, stride=2)
        self.bn = nn.BatchNorm2d(out_channels, eps=1e-3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, Cin, H, W) -> (B, Cout, H/2, W/2)."""
        x = torch.cat([self.conv(x), self.pool(x)], dim=1)  # (B, Cout, H/2, W/2)
        return F.relu(self.bn(x))


class NonBottleneck1D(nn.Module):
    """Residual block of two factorised (3x1, 1x3) convolutions, the second pair dilated."""

    def __init__(self, channels: int, dropout: float, dilation: int) -> None:
        super().__init__()
        c, d = channels, dilation
        self.conv3x1_1 = nn.Conv2d(c, c, (3, 1), padding=(1, 0), bias=True)
        self.conv1x3_1 = nn.Conv2d(c, c, (1, 3), padding=(0, 1), bias=True)
        self.bn1 = nn.BatchNorm2d(c, eps=1e-3)
        self.conv3x1_2 = nn.Conv2d(c, c, (3, 1), padding=(d, 0), dilation=(d, 1), bias=True)
        self.conv1x3_2 = nn.Conv2d(c, c, (1, 3), padding=(0, d), dilation=(1, d), bias=True)
        self.bn2 = nn.BatchNorm2d(c, eps=1e-3)
        self.dropout = nn.Dropout2d(dropout) if dropout > 0 else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, C, H, W)."""
        y = F.relu(self.conv3x1_1(x))
        y = F.relu(self.bn1(self.conv1x3_1(y)))
        y = F.relu(self.conv3x1_2(y))
        y = self.dropout(self.bn2(self.conv1x3_2(y)))
        return F.relu(y + x)


class UpsamplerBlock(nn.Module):
    """Stride-2 3x3 ConvTranspose + BatchNorm + ReLU: (B, Cin, H, W) -> (B, Cout, 2H, 2W)."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.conv = nn.ConvTranspose2d(
            in_channels, out_channels, 3, stride=2, padding=1, output_padding=1, bias=True
        )
        self.bn = nn.BatchNorm2d(out_channels, eps=1e-3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Upsample by 2."""
        return F.relu(self.bn(self.conv(x)))


class ERFNet(nn.Module):
    """ERFNet encoder-decoder; input (B, 3, H, W) RGB in [0, 1], output logits (B, C, H, W).

    Args:
        config: the architecture (see :class:`ERFNetConfig`).
    """

    def __init__(self, config: ERFNetConfig) -> None:
        super().__init__()
        self.config = config
        cfg = config
        c2, c4, c8 = cfg.channels
        self.initial_block = DownsamplerBlock(3, c2)
        self.down64 = DownsamplerBlock(c2, c4)
        self.stage64 = nn.Sequential(
            *[NonBottleneck1D(c4, cfg.dropout_64, 1) for _ in range(cfg.encoder_blocks)]
        )
        self.down128 = DownsamplerBlock(c4, c8)
        self.stage128 = nn.Sequential(
            *[
                NonBottleneck1D(c8, cfg.dropout_128, d)
                for _ in range(cfg.dilated_rounds)
                for d in cfg.dilations
            ]
        )
        self.up64 = UpsamplerBlock(c8, c4)
        self.dec64 = nn.Sequential(
            *[NonBottleneck1D(c4, 0.0, 1) for _ in range(cfg.decoder_blocks[0])]
        )
        self.up16 = UpsamplerBlock(c4, c2)
        self.dec16 = nn.Sequential(
            *[NonBottleneck1D(c2, 0.0, 1) for _ in range(cfg.decoder_blocks[1])]
        )
        self.output_conv = nn.ConvTranspose2d(c2, cfg.num_classes, 2, stride=2, bias=True)

    @property
    def num_classes(self) -> int:
        """Number of output classes."""
        return self.config.num_classes

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (B, C, H, W) for images (B, 3, H, W); H and W must be multiples of 8."""
        check_input(x)
        e2 = self.initial_block(x)  # (B, 16, H/2, W/2)
        e4 = self.stage64(self.down64(e2))  # (B, 64, H/4, W/4)
        y = self.stage128(self.down128(e4))  # (B, 128, H/8, W/8)
        y = self.up64(y)  # (B, 64, H/4, W/4)
        if self.config.skip_connections:
            y = y + e4
        y = self.dec64(y)
        y = self.up16(y)  # (B, 16, H/2, W/2)
        if self.config.skip_connections:
            y = y + e2
        y = self.dec16(y)
        return self.output_conv(y)  # (B, C, H, W)


def check_model_shape(num_classes: int, input_size: tuple[int, int]) -> None:
    """Raise ConfigError unless there is a class and (height, width) are positive multiples of 8.

    Every architecture here downsamples three times by 2, so its input size must divide by 8.
    """
    check_int("num_classes", num_classes, lo=1)
    h, w = input_size
    if h <= 0 or w <= 0 or h % 8 or w % 8:
        raise ConfigError(
            f"expected (height, width), positive multiples of 8, got {(h, w)}", path="input_size"
        )


def check_input(x: torch.Tensor) -> None:
    """Raise ModelError unless ``x`` is (B, 3, H, W) with H, W multiples of 8 (not when tracing)."""
    tracing = torch.onnx.is_in_onnx_export() or torch.jit.is_tracing()
    if not tracing and (x.dim() != 4 or x.shape[1] != 3 or x.shape[2] % 8 or x.shape[3] % 8):
        raise ModelError(
            f"expected input (B, 3, H, W) with H, W multiples of 8, got {tuple(x.shape)}"
        )


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters of ``model``."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


def _build(name: str, num_classes: int, **kwargs: Any) -> ERFNet:
    if kwargs.pop("pretrained", False):
        raise ModelError(f"{name}: no pretrained weights exist for the ERFNets; train from scratch")
    for key in ("input_size", "dilations", "decoder_blocks", "channels"):
        if key in kwargs:
            kwargs[key] = tuple(kwargs[key])
    return ERFNet(ERFNetConfig(num_classes=num_classes, name=name, **kwargs))


@register_model
def erfnet(num_classes: int = 3, **kwargs: Any) -> ERFNet:
    """The reference ERFNet: 5 + 2x4 encoder blocks, 2 + 2 decoder blocks, no skips.

    2.06 M parameters at 20 classes, as published (Romera et al. 2018).
    """
    return _build("erfnet", num_classes, **kwargs)


@register_model
def erfnet_pegasus(num_classes: int = 3, **kwargs: Any) -> ERFNet:
    """The paper's ERFNet: 3 encoder blocks at 64 channels, 2 decoder blocks per stage, 2 skips.

    "Shrinking the repeated bottleneck from 5 to 3 and from 3 to 2 in the encoder and decoder":
    the 64-channel encoder stage goes from 5 to 3 blocks. The reference decoder already has 2
    blocks per stage, so the decoder keeps the stated target of 2 per stage; the dilated
    128-channel stage is not mentioned and keeps its 2 rounds. Skip connections add the encoder's
    1/4-resolution (64-ch) and 1/2-resolution (16-ch) features to the decoder's upsampler outputs.
    All counts can be overridden by keyword.
    """
    kwargs.setdefault("encoder_blocks", 3)
    kwargs.setdefault("decoder_blocks", (2, 2))
    kwargs.setdefault("skip_connections", True)
    return _build("erfnet_pegasus", num_classes, **kwargs)


@register_model
def erfnet_pegasus_fast(num_classes: int = 3, **kwargs: Any) -> ERFNet:
    """A faster reading of the paper: 3 encoder blocks, 1 dilated round, 1 decoder block per stage.

    The alternative reading of "from 3 to 2" as "one block fewer per decoder stage", plus a single
    round of dilations; with the same two skip connections. Meant for the robot loop on a CPU.
    """
    kwargs.setdefault("encoder_blocks", 3)
    kwargs.setdefault("dilated_rounds", 1)
    kwargs.setdefault("decoder_blocks", (1, 1))
    kwargs.setdefault("skip_connections", True)
    return _build("erfnet_pegasus_fast", num_classes, **kwargs)


@register_model
def erfnet_pegasus_lite(num_classes: int = 3, **kwargs: Any) -> ERFNet:
    """``erfnet_pegasus_fast`` at half the width past the first stage: channels (16, 32, 64).

    About a quarter of the multiply-adds of ``erfnet_pegasus_fast`` (0.29 M parameters); the
    model of ``trailnav experiment paper`` and of the simulator-only recipe (``sim.yaml``),
    sized so that a 2-core CPU segments 320x240 frames at tens of frames/s.
    """
    kwargs.setdefault("channels", (16, 32, 64))
    kwargs.setdefault("encoder_blocks", 3)
    kwargs.setdefault("dilated_rounds", 1)
    kwargs.setdefault("decoder_blocks", (1, 1))
    kwargs.setdefault("skip_connections", True)
    return _build("erfnet_pegasus_lite", num_classes, **kwargs)
