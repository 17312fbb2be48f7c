"""The pretrained EfficientNet-Lite0 encoder and its segmentation network."""

import numpy as np
import pytest
import torch

from trailnav.errors import ConfigError
from trailnav.segmentation import ModelError, create_model
from trailnav.segmentation.efficientnet import (
    EfficientNetLite,
    imagenet_normalise,
    load_lite0_imagenet,
)

CAT_CLASSES = set(range(281, 286))  # ImageNet: tabby, tiger cat, Persian, Siamese, Egyptian cat


def test_imagenet_weights_recognise_a_cat():
    """The shipped weights are really ImageNet-trained: the classifier sees a cat in chelsea()."""
    skimage_data = pytest.importorskip("skimage.data")
    import cv2

    img = cv2.resize(skimage_data.chelsea(), (224, 224), interpolation=cv2.INTER_AREA)
    x = torch.from_numpy(img.astype(np.float32) / 255.0).permute(2, 0, 1)[None]  # (1, 3, H, W)
    model = load_lite0_imagenet(EfficientNetLite()).eval()
    with torch.no_grad():
        top5 = set(model(imagenet_normalise(x)).topk(5).indices[0].tolist())
    assert top5 & CAT_CLASSES


def test_pretrained_segmenter_starts_from_imagenet_features():
    torch.manual_seed(0)
    a = create_model("efficientnet_lite0_fpn", pretrained=True)
    b = create_model("efficientnet_lite0_fpn")
    ref = load_lite0_imagenet(EfficientNetLite()).state_dict()
    got = a.encoder.state_dict()
    assert torch.equal(got["_conv_stem.weight"], ref["_conv_stem.weight"])
    assert torch.equal(
        got["_blocks.15._project_conv.weight"], ref["_blocks.15._project_conv.weight"]
    )
    assert not torch.equal(b.encoder.state_dict()["_conv_stem.weight"], ref["_conv_stem.weight"])
    assert "_fc.weight" not in got  # the classifier is not part of the segmenter


def test_segmenter_output_size_at_robot_resolutions():
    m = create_model("efficientnet_lite0_fpn", input_size=(240, 320)).eval()
    with torch.no_grad():
        for h, w in ((240, 320), (192, 256), (480, 640)):
            assert m(torch.rand(1, 3, h, w)).shape == (1, 3, h, w)
    assert m.config.to_dict()["name"] == "efficientnet_lite0_fpn"


def test_exception():
    with pytest.raises(ModelError, match="no pretrained weights"):
        create_model("erfnet_pegasus_lite", pretrained=True)
    with pytest.raises(ConfigError, match="input_size: .*multiples of 8"):
        create_model("efficientnet_lite0_fpn", input_size=(100, 64))
