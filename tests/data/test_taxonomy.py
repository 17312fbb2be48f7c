import numpy as np
import pytest
from cityscapesscripts.helpers.labels import id2label, labels, name2label

from trailnav.data import DatasetError, cityscapes_lut
from trailnav.data.taxonomy import INVALID, apply_lut, cityscapes_mapping
from trailnav.types import IGNORE, SKY, TRAVERSABLE, UNTRAVERSABLE


def test_relabelling_matches_official_table():
    """Cross-check against cityscapesscripts: every labelIds value, by its official fields."""
    lut = cityscapes_lut()
    ids = [lab.id for lab in labels if lab.id >= 0]
    assert sorted(ids) == list(range(34))
    for i in ids:
        lab = id2label[i]
        if lab.category == "void":
            assert lut[i] == IGNORE, lab.name
        elif lab.trainId in (0, 1):  # road, sidewalk
            assert lut[i] == TRAVERSABLE, lab.name
        elif lab.trainId == 10:  # sky
            assert lut[i] == SKY, lab.name
        elif lab.name in ("parking",):
            assert lut[i] == TRAVERSABLE
        else:
            assert lut[i] == UNTRAVERSABLE, lab.name
    # ids outside the table are not silently mapped
    assert (lut[34:] == INVALID).all()


@pytest.mark.parametrize(
    ("name", "cls"),
    [
        ("road", TRAVERSABLE),
        ("sidewalk", TRAVERSABLE),
        ("parking", TRAVERSABLE),
        ("rail track", UNTRAVERSABLE),
        ("terrain", UNTRAVERSABLE),
        ("vegetation", UNTRAVERSABLE),
        ("person", UNTRAVERSABLE),
        ("car", UNTRAVERSABLE),
        ("building", UNTRAVERSABLE),
        ("sky", SKY),
        ("ground", IGNORE),
        ("unlabeled", IGNORE),
        ("ego vehicle", IGNORE),
    ],
)
def test_documented_choices(name, cls):
    assert cityscapes_mapping()[name2label[name].id] == cls


def test_overrides():
    m = cityscapes_mapping({"parking": "ignore", "terrain": TRAVERSABLE})
    assert m[name2label["parking"].id] == IGNORE
    assert m[name2label["terrain"].id] == TRAVERSABLE


def test_exception():
    with pytest.raises(DatasetError, match="not a Cityscapes label"):
        cityscapes_mapping({"lawn": "traversable"})
    with pytest.raises(DatasetError, match="unknown class"):
        cityscapes_mapping({"road": "walkable"})
    lab = np.array([[7, 8], [200, 7]], dtype=np.uint8)
    with pytest.raises(DatasetError, match=r"x\.png: label value\(s\) 200"):
        apply_lut(lab, cityscapes_lut(), "x.png")
