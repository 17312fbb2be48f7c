import pytest

from trailnav.sim.experiment import wilson_interval


@pytest.mark.parametrize(
    "k, n, lo, hi",
    [(200, 200, 0.9812, 1.0), (0, 200, 0.0, 0.0188), (50, 100, 0.4038, 0.5962)],
)
def test_wilson_interval_matches_reference_values(k, n, lo, hi):
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=1e-3) and b == pytest.approx(hi, abs=1e-3)
