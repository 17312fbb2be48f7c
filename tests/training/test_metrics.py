import math

import numpy as np
import pytest

from trailnav.data import cityscapes_lut
from trailnav.data.taxonomy import apply_lut
from trailnav.training import ConfusionMatrix, confusion_matrix, metrics_from_confusion


def test_hand_computed():
    target = np.array([[0, 0, 1, 1], [2, 2, 255, 255]])
    pred = np.array([[0, 1, 1, 1], [2, 0, 2, 0]])
    cm = confusion_matrix(pred, target, 3)
    assert cm.tolist() == [[1, 1, 0], [0, 2, 0], [1, 0, 1]]
    m = metrics_from_confusion(cm)
    # traversable: tp 1, fp 1 (a sky pixel), fn 1 -> 1/3; untraversable 2/3; sky 1/2
    assert m.iou == pytest.approx((1 / 3, 2 / 3, 1 / 2))
    assert m.miou == pytest.approx((1 / 3 + 2 / 3 + 1 / 2) / 3)
    assert m.pixel_accuracy == pytest.approx(4 / 6)
    assert m.pixels == 6


def test_absent_class_is_nan_and_left_out():
    cm = ConfusionMatrix(3)
    cm.update(np.zeros((2, 2), int), np.zeros((2, 2), int))
    m = cm.compute()
    assert m.iou[0] == 1.0 and math.isnan(m.iou[1]) and m.miou == 1.0


def test_cross_check_cityscapes_evaluation(tmp_path):
    """Our IoU equals cityscapesscripts' evalPixelLevelSemanticLabeling on the same images."""
    import cityscapesscripts.evaluation.evalPixelLevelSemanticLabeling as ev
    from PIL import Image

    rng = np.random.default_rng(0)
    ids = np.array([7, 21, 23])  # road, vegetation, sky
    args = ev.args  # the module's configured defaults
    args.evalInstLevelScore = False
    args.evalPixelAccuracy = False
    args.quiet = True
    conf = ev.generateMatrix(args)
    ours = ConfusionMatrix(3)
    lut = cityscapes_lut()
    for k in range(3):
        gt = ids[rng.integers(0, 3, (12, 16))].astype(np.uint8)
        gt[rng.random((12, 16)) < 0.1] = 0  # unlabeled -> ignored by both
        pred = ids[rng.integers(0, 3, (12, 16))].astype(np.uint8)
        pred[(gt == ids[0]) & (rng.random((12, 16)) < 0.5)] = ids[0]  # some agreement
        gp, pp = tmp_path / f"gt{k}_labelIds.png", tmp_path / f"pred{k}.png"
        Image.fromarray(gt).save(gp)
        Image.fromarray(pred).save(pp)
        ev.evaluatePair(str(pp), str(gp), conf, None, {}, args)  # adds to conf in place
        ours.update(apply_lut(pred, lut, pp), apply_lut(gt, lut, gp))
    theirs = [ev.getIouScoreForLabel(int(i), conf, args) for i in ids]
    assert ours.compute().iou == pytest.approx(tuple(theirs), abs=1e-12)


def test_exception():
    with pytest.raises(ValueError, match="shape"):
        confusion_matrix(np.zeros(3), np.zeros(4), 3)
    with pytest.raises(ValueError, match="class ids"):
        confusion_matrix(np.array([5]), np.array([0]), 3)
