"""dialect.units: each convention against its definition (and scipy's gravity, the XML's window)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.constants
from hypothesis import given
from hypothesis import strategies as st

from dialect import codec
from dialect.units import (
    BAUD,
    BITS_PER_BYTE_8N1,
    BYTES_PER_S,
    G_MPS2,
    bytes_per_s,
    compass_cdeg,
    compass_deg,
    compass_rad,
    deg_to_e7,
    e7_to_deg,
    enu_from_compass,
    enu_from_compass_deg,
)


def test_degrees_round_to_the_nearest_count_not_towards_zero() -> None:
    assert deg_to_e7(57.05250009) == 570525001  # truncation would give 570525000
    assert deg_to_e7(-9.92700009) == -99270001
    assert isinstance(deg_to_e7(np.float64(1.5)), int)
    assert e7_to_deg(570525001) == pytest.approx(57.0525001, abs=1e-12)


@given(st.floats(-180, 180))
def test_degrees_survive_the_wire_within_half_a_count(deg: float) -> None:
    assert abs(e7_to_deg(deg_to_e7(deg)) - deg) <= 0.5e-7 + 1e-12


def test_compass_and_enu_meet_at_the_cardinal_points() -> None:
    # east is ENU 0 and compass 90 degrees; north ENU pi/2, compass 0; west ENU pi, compass 270
    assert (
        compass_deg(0.0) == 90.0
        and compass_deg(math.pi / 2) == 0.0
        and compass_deg(math.pi) == 270.0
    )
    assert compass_rad(-math.pi / 2) == pytest.approx(math.pi)  # south
    assert compass_cdeg(0.0) == 9000 and compass_cdeg(math.pi / 2 + 1e-9) == 0  # never 36000
    assert enu_from_compass_deg(90.0) == 0.0 and enu_from_compass_deg(270.0) == pytest.approx(
        math.pi
    )
    np.testing.assert_allclose(
        compass_deg(np.array([0.0, math.pi / 2, math.pi])), [90.0, 0.0, 270.0]
    )


@given(st.floats(-10, 10))
def test_enu_from_compass_undoes_compass_rad(heading_rad: float) -> None:
    back = enu_from_compass(compass_rad(heading_rad))
    assert -math.pi < back <= math.pi
    assert math.isclose(math.remainder(back - heading_rad, 2 * math.pi), 0.0, abs_tol=1e-9)


def test_gravity_is_scipys_and_the_radio_is_9600_8n1() -> None:
    assert G_MPS2 == scipy.constants.g == 9.80665
    assert (BAUD, BITS_PER_BYTE_8N1, BYTES_PER_S) == (9600, 10, 960.0)
    assert bytes_per_s(57600) == 5760.0 and bytes_per_s(9600, 11) == pytest.approx(872.7272727)


def test_the_window_limit_is_the_xmls_points_array() -> None:
    import dialect

    msg = dialect.pymavlink_module().MAVLink_oceano_path_window_message
    assert codec.WINDOW_MAX_POINTS == 40
    assert (
        msg.array_lengths[msg.ordered_fieldnames.index("points")]
        == codec.WINDOW_MAX_POINTS * codec.WINDOW_POINT_BYTES
    )
