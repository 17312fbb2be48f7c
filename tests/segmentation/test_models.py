import pytest
import torch

from trailnav.errors import ConfigError
from trailnav.segmentation import ModelError, create_model, list_models
from trailnav.segmentation.models import count_parameters

torch.set_num_threads(1)


def test_registry():
    assert {"erfnet", "erfnet_pegasus", "erfnet_pegasus_fast"} <= set(list_models())
    with pytest.raises(ModelError, match=r"unknown model 'unet'.*'erfnet'"):
        create_model("unet")
    with pytest.raises(ModelError, match="invalid arguments"):
        create_model("erfnet", colour=True)


def test_reference_parameter_count():
    """Romera et al. 2018 publish 2.06 M parameters at 20 classes."""
    n = count_parameters(create_model("erfnet", num_classes=20))
    assert n == pytest.approx(2.06e6, rel=0.01)


def test_pegasus_is_smaller():
    ref = count_parameters(create_model("erfnet"))
    peg = count_parameters(create_model("erfnet_pegasus"))
    fast = count_parameters(create_model("erfnet_pegasus_fast"))
    lite = count_parameters(create_model("erfnet_pegasus_lite"))
    assert lite < fast < peg < ref
    assert lite < 0.3 * fast  # half the width past the first stage: about a quarter
    m = create_model("erfnet_pegasus")
    assert len(m.stage64) == 3 and len(m.dec64) == 2 and len(m.dec16) == 2
    assert m.config.skip_connections


@pytest.mark.parametrize("name", list_models())
def test_smoke(name):
    m = create_model(name, num_classes=3, input_size=(48, 64)).eval()
    with torch.no_grad():
        y = m(torch.rand(2, 3, 48, 64))
    assert y.shape == (2, 3, 48, 64)
    assert torch.isfinite(y).all()


@pytest.mark.parametrize("name", list_models())
def test_gradients_flow(name):
    m = create_model(name, num_classes=4)
    y = m(torch.rand(1, 3, 32, 48))  # the EfficientNet has a 1/32 level: 1x2 there
    y.mean().backward()
    assert all(p.grad is not None for p in m.parameters())


def test_skip_connections_change_output():
    torch.manual_seed(0)
    a = create_model("erfnet_pegasus", skip_connections=False).eval()
    b = create_model("erfnet_pegasus", skip_connections=True).eval()
    b.load_state_dict(a.state_dict())
    x = torch.rand(1, 3, 32, 32)
    with torch.no_grad():
        assert not torch.allclose(a(x), b(x))


def test_configurable_blocks():
    m = create_model("erfnet", encoder_blocks=2, dilated_rounds=1, decoder_blocks=[1, 0])
    assert len(m.stage64) == 2 and len(m.stage128) == 4 and len(m.dec16) == 0


def test_exception():
    with pytest.raises(ConfigError, match="input_size: expected .* multiples of 8"):
        create_model("erfnet", input_size=(50, 64))
    m = create_model("erfnet").eval()
    with pytest.raises(ModelError, match="multiples of 8"):
        m(torch.rand(1, 3, 30, 64))


def test_channels_set_the_stage_widths_and_bad_widths_are_rejected():
    m = create_model("erfnet_pegasus_lite")
    assert m.config.channels == (16, 32, 64)
    assert m.stage64[0].conv3x1_1.in_channels == 32 and m.stage128[0].conv3x1_1.in_channels == 64
    with pytest.raises(ConfigError, match="channels: expected 3 increasing widths"):
        create_model("erfnet", channels=(16, 64))
    with pytest.raises(ConfigError, match="channels: expected 3 increasing widths"):
        create_model("erfnet", channels=(64, 32, 128))
    with pytest.raises(ConfigError, match="decoder_blocks: expected 2 block counts"):
        create_model("erfnet", decoder_blocks=(2, -1))
    with pytest.raises(ConfigError, match="encoder_blocks: expected an integer >= 0"):
        create_model("erfnet", encoder_blocks=-1)


@pytest.mark.parametrize("name", list_models())
def test_every_model_rejects_no_classes_and_sizes_not_divisible_by_8(name):
    with pytest.raises(ConfigError, match="num_classes: expected an integer >= 1, got 0"):
        create_model(name, num_classes=0)
    for size in ((240, 322), (0, 320), (-8, 320)):
        with pytest.raises(
            ConfigError, match=r"input_size: .*multiples of 8, got \(" + str(size[0])
        ):
            create_model(name, input_size=size)
