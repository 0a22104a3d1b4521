"""IHO S-44 Ed. 6 orders against the standard's Table 1."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.errors import GridError
from gcs.survey.s44 import ORDERS, s44_order, thu_m, tvu_m

# (order, a m, b, THU constant m, THU fraction of depth, full coverage)
TABLE = [
    ("exclusive", 0.15, 0.0075, 1.0, 0.0, True),
    ("special", 0.25, 0.0075, 2.0, 0.0, True),
    ("1a", 0.5, 0.013, 5.0, 0.05, True),
    ("1b", 0.5, 0.013, 5.0, 0.05, False),
    ("2", 1.0, 0.023, 20.0, 0.10, False),
]


@pytest.mark.parametrize(("name", "a", "b", "c", "p", "full"), TABLE)
def test_tvu_and_thu_follow_the_table_over_depths(name, a, b, c, p, full):
    d = np.array([0.0, 5.0, 10.0, 40.0, 100.0])
    np.testing.assert_allclose(tvu_m(d, name), np.sqrt(a**2 + (b * d) ** 2), rtol=1e-12)
    np.testing.assert_allclose(thu_m(d, name), c + p * d, rtol=1e-12)
    assert s44_order(name.upper()).full_coverage is full
    assert tvu_m(d, name).shape == d.shape


def test_known_values_at_10_m():
    assert float(tvu_m(10.0, "1a")) == pytest.approx(math.hypot(0.5, 0.13), abs=1e-12)  # 0.5166
    assert float(tvu_m(10.0, "1a")) == pytest.approx(0.5166, abs=1e-4)
    assert float(tvu_m(10.0, "special")) == pytest.approx(0.2610, abs=1e-4)
    assert float(tvu_m(10.0, "exclusive")) == pytest.approx(0.1677, abs=1e-4)
    assert float(tvu_m(10.0, "2")) == pytest.approx(1.0261, abs=1e-4)
    assert float(thu_m(10.0, "1a")) == pytest.approx(5.5)
    assert float(thu_m(10.0, "2")) == pytest.approx(21.0)
    assert set(ORDERS) == {"exclusive", "special", "1a", "1b", "2"}


def test_an_unknown_order_is_a_typed_error_naming_it():
    with pytest.raises(GridError, match=r"'3'.*exclusive"):
        s44_order("3")
