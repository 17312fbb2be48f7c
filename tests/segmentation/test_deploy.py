from __future__ import annotations

import pytest
import torch

from trailnav.segmentation import create_model
from trailnav.segmentation.deploy import deployable


@pytest.mark.parametrize("name", ["erfnet_pegasus_lite", "erfnet_pegasus"])
def test_deployable_copy_computes_the_same_logits(name: str) -> None:
    # Trained-looking batch norms (including negative scales, which a max-pool does not commute
    # with): the rewritten network must give the same logits, and the original must be intact.
    torch.manual_seed(0)
    m = create_model(name, input_size=(48, 64))
    for mod in m.modules():
        if isinstance(mod, torch.nn.BatchNorm2d):
            mod.running_mean.uniform_(-0.5, 0.5)
            mod.running_var.uniform_(0.5, 2.0)
            mod.weight.data.uniform_(-1.5, 1.5)
            mod.bias.data.uniform_(-0.5, 0.5)
    m.eval()
    x = torch.rand(2, 3, 48, 64)
    with torch.no_grad():
        want = m(x)
        d = deployable(m)
        got = d(x)
    assert got.shape == want.shape
    assert torch.allclose(got, want, atol=1e-5)
    # No BatchNorm left in the downsamplers; the original keeps its modules.
    assert not any(
        isinstance(mod, torch.nn.BatchNorm2d)
        for n, mod in d.named_modules()
        if n.startswith(("initial_block", "down"))
    )
    assert isinstance(m.initial_block.bn, torch.nn.BatchNorm2d)
