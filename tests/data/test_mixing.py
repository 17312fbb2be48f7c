import numpy as np
import pytest

from trailnav.data import DatasetError, MixedDataset, Sample, SegmentationDataset, split_first
from trailnav.data.mixing import weighted_indices


class Toy(SegmentationDataset):
    def __init__(self, n, tag):
        super().__init__()
        self.n, self.tag = n, tag

    def __len__(self):
        return self.n

    def load(self, index):
        img = np.full((4, 4, 3), self.tag, np.uint8)
        return Sample(img, np.zeros((4, 4), np.uint8), f"{self.tag}/{index}")


def test_weights_2_to_1():
    garden, city = Toy(10, 1), Toy(90, 2)
    mixed = MixedDataset([garden, city], weights=[2, 1])
    assert len(mixed) == 100
    assert mixed[9].name == "1/9" and mixed[10].name == "2/0" and mixed[99].name == "2/89"
    p = mixed.sample_weights()
    assert p.shape == (100,)
    assert p[:10].sum() == pytest.approx(2 / 3) and p.sum() == pytest.approx(1.0)
    idx = weighted_indices(p, 30000, np.random.default_rng(0))
    frac_garden = (idx < 10).mean()
    assert frac_garden == pytest.approx(2 / 3, abs=0.02)
    again = weighted_indices(p, 30000, np.random.default_rng(0))
    np.testing.assert_array_equal(idx, again)


def test_split_first():
    val, train = split_first(Toy(7, 1), 3)
    assert [val[i].name for i in range(len(val))] == ["1/0", "1/1", "1/2"]
    assert len(train) == 4 and train[0].name == "1/3"
    with pytest.raises(DatasetError):
        split_first(Toy(3, 1), 3)


def test_exception():
    with pytest.raises(DatasetError, match="positive"):
        MixedDataset([Toy(2, 1)], weights=[0])
    with pytest.raises(DatasetError, match="positive"):
        MixedDataset([Toy(2, 1), Toy(2, 2)], weights=[1])
    with pytest.raises(IndexError):
        Toy(2, 1)[2]
