"""IHO S-44 Edition 6.0 (2020) survey orders: the allowed 95 % uncertainties at a depth (pure).

Table 1 of the standard gives, per order, the maximum allowable **total vertical uncertainty**
at the 95 % confidence level

    TVU(d) = √(a² + (b·d)²)                              (m, d the depth in m)

and the maximum allowable **total horizontal uncertainty** at 95 %

    THU(d) = c + p·d                                      (m)

=========  ======  ======  ===========  ===================
order      a (m)   b       THU          full coverage
=========  ======  ======  ===========  ===================
Exclusive  0.15    0.0075  1 m          required (200 %)
Special    0.25    0.0075  2 m          required
1a         0.5     0.013   5 m + 5 %    required
1b         0.5     0.013   5 m + 5 %    not required
2          1.0     0.023   20 m + 10 %  not required
=========  ======  ======  ===========  ===================

Order names are written ``exclusive``, ``special``, ``1a``, ``1b``, ``2`` (any case).
:func:`tvu_m` and :func:`thu_m` take a depth or an array of depths and return the same shape;
they are the one definition the live grid (:mod:`gcs.survey.grid`), its tiles and the reports
use. Feature detection and the sounding density of S-44's other rows are not judged here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import GridError


@dataclass(frozen=True)
class S44Order:
    """One S-44 order: TVU coefficients ``a_m``, ``b`` (1/m of depth), THU ``thu_m`` + ``thu_frac``
    of depth, and whether it needs full bathymetric coverage."""

    name: str
    a_m: float
    b: float
    thu_m: float
    thu_frac: float
    full_coverage: bool


ORDERS: dict[str, S44Order] = {
    o.name: o
    for o in (
        S44Order("exclusive", 0.15, 0.0075, 1.0, 0.0, True),
        S44Order("special", 0.25, 0.0075, 2.0, 0.0, True),
        S44Order("1a", 0.5, 0.013, 5.0, 0.05, True),
        S44Order("1b", 0.5, 0.013, 5.0, 0.05, False),
        S44Order("2", 1.0, 0.023, 20.0, 0.10, False),
    )
}


def s44_order(name: str | S44Order) -> S44Order:
    """The order named ``name`` (``exclusive``, ``special``, ``1a``, ``1b``, ``2``; any case);
    raises :class:`~gcs.errors.GridError` for any other."""
    if isinstance(name, S44Order):
        return name
    key = str(name).strip().lower()
    if key not in ORDERS:
        raise GridError(f"S-44 order {name!r}: expected one of {', '.join(ORDERS)}")
    return ORDERS[key]


def tvu_m(depth_m: ArrayLike, order: str | S44Order) -> NDArray[np.float64]:
    """Maximum allowable TVU (95 %) at ``depth_m`` (m, positive down): √(a² + (b·d)²), m."""
    o = s44_order(order)
    d = np.asarray(depth_m, dtype=float)
    out: NDArray[np.float64] = np.hypot(o.a_m, o.b * d)
    return out


def thu_m(depth_m: ArrayLike, order: str | S44Order) -> NDArray[np.float64]:
    """Maximum allowable THU (95 %) at ``depth_m`` (m): ``thu_m + thu_frac · d``, m."""
    o = s44_order(order)
    d = np.asarray(depth_m, dtype=float)
    out: NDArray[np.float64] = o.thu_m + o.thu_frac * np.abs(d)
    return out


__all__ = ["ORDERS", "S44Order", "s44_order", "thu_m", "tvu_m"]
