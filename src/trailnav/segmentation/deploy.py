"""An inference copy of an ERFNet with the same function and a graph that quantises well.

A downsampler ends in a BatchNorm after the concatenation of its convolution and its max-pool.
No convolution precedes that BatchNorm as a whole, so ONNX Runtime cannot fold it: in a static
int8 model it stays in float between a DequantizeLinear and a QuantizeLinear, and it forces the
max-pool before it into ONNX Runtime's uint8 NCHW MaxPool, its slowest kernel here (1.4-2.2 ms
of a 19 ms int8 run of ``erfnet_pegasus_lite`` at 320x240, against 0.06 ms for the NHWC uint8
max-pool it uses between quantised convolutions). :func:`deployable` splits that BatchNorm over
the concatenation, exactly: it is folded into the convolution for the convolution's channels and
becomes a per-channel scale and shift (a depthwise 1x1 convolution) after the max-pool for the
pooled ones.

Measured on the development machine (2 cores, ONNX Runtime 1.32, 320x240): int8 at 64
frames/s with the split against 52 without, and 75 with the first downsampler kept in float
(see :func:`~trailnav.segmentation.export.quantize_int8`); fp32 the same either way (79-81). The
transposed convolutions stay: a sub-pixel form (convolution + DepthToSpace) is exact, but ONNX
Runtime's DepthToSpace costs as much as the ConvTranspose it would replace.

Used by :func:`~trailnav.segmentation.export.export_onnx`; training uses the original modules.
"""

from __future__ import annotations

import copy

import torch
import torch.nn.functional as F
from torch import nn

from trailnav.segmentation.models import DownsamplerBlock, ERFNet

__all__ = ["FoldedDownsampler", "deployable"]


class FoldedDownsampler(nn.Module):
    """A downsampler with its BatchNorm folded: conv' and scaled max-pool, concat, ReLU."""

    def __init__(self, conv: nn.Conv2d, pool_affine: nn.Conv2d) -> None:
        super().__init__()
        self.conv = conv
        self.pool = nn.MaxPool2d(2, stride=2)
        self.pool_affine = pool_affine

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, Cin, H, W) -> (B, Cout, H/2, W/2)."""
        return F.relu(torch.cat([self.conv(x), self.pool_affine(self.pool(x))], dim=1))


@torch.no_grad()
def _folded_downsampler(block: DownsamplerBlock) -> FoldedDownsampler:
    bn = block.bn
    assert bn.running_mean is not None and bn.running_var is not None
    scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
    shift = bn.bias - bn.running_mean * scale
    c = block.conv
    n_conv = c.out_channels
    b = c.bias if c.bias is not None else torch.zeros(n_conv)
    conv = nn.Conv2d(c.in_channels, n_conv, 3, stride=2, padding=1, bias=True)
    conv.weight = nn.Parameter(c.weight * scale[:n_conv].view(-1, 1, 1, 1))
    conv.bias = nn.Parameter(b * scale[:n_conv] + shift[:n_conv])
    cin = c.in_channels
    affine = nn.Conv2d(cin, cin, 1, groups=cin, bias=True)
    affine.weight = nn.Parameter(scale[n_conv:].view(cin, 1, 1, 1).clone())
    affine.bias = nn.Parameter(shift[n_conv:].clone())
    return FoldedDownsampler(conv, affine)


def deployable(model: nn.Module) -> nn.Module:
    """An eval-mode copy of ``model`` with its downsamplers' BatchNorms folded.

    Other models come back as an eval-mode copy, unchanged.

    >>> from trailnav.segmentation import create_model
    >>> m = create_model("erfnet_pegasus_lite").eval()
    >>> x = torch.rand(1, 3, 64, 80)
    >>> bool(torch.allclose(deployable(m)(x), m(x), atol=1e-5))
    True
    """
    out = copy.deepcopy(model).eval().cpu()
    if not isinstance(out, ERFNet):
        return out
    for name, child in list(out.named_children()):
        if isinstance(child, DownsamplerBlock):
            setattr(out, name, _folded_downsampler(child))
    return out
