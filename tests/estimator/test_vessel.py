"""Per-vessel policies: time, rotation, masking reasons, gating, re-ordering."""

import numpy as np

from estimator import EstimatorConfig, Measurement, ReorderBuffer, VesselFilter
from estimator.measurement import REASONS


def _m(t, x=0.0, heading=0.0, ax_body=0.0, ay_body=0.0, valid=0xFF):
    return Measurement(t, [x, 0.0, ax_body, 0.0, 0.0, ay_body, heading, 0.0], valid)


def test_late_and_duplicate_samples_are_dropped_and_counted():
    f = VesselFilter()
    assert f.step(_m(1.0)).accepted
    assert f.step(_m(1.2)).accepted
    x = f.x.copy()
    assert not f.step(_m(1.1)).accepted
    assert not f.step(_m(1.2)).accepted
    np.testing.assert_array_equal(f.x, x)
    assert f.counts["late"] == 2 and f.counts["updates"] == 2


def test_reorder_buffer_releases_in_time_order():
    buf = ReorderBuffer(0.5)
    out = []
    for t in (1.0, 1.4, 1.2, 1.6, 2.0, 1.1, 2.6):
        out += buf.push(_m(t))
    out += buf.flush()
    times = [m.t_s for m in out]
    assert times == sorted(times) and 1.2 in times
    assert buf.late == 1  # 1.1 arrived after 1.2 was released


def test_body_accelerations_are_rotated_into_enu():
    f = VesselFilter(EstimatorConfig(gate_probability=None))
    f.step(_m(0.0, heading=np.pi / 2))
    t = 0.0
    for _ in range(50):  # heading 90°: surge (body x) points north
        t += 0.2
        f.step(_m(t, heading=np.pi / 2, ax_body=0.3, valid=(1 << 2) | (1 << 5) | (1 << 6)))
    assert abs(f.x[5] - 0.3) < 0.02 and abs(f.x[2]) < 0.02


def test_masking_reasons_are_counted_and_nothing_invalid_enters():
    f = VesselFilter()
    f.step(_m(0.2))
    f.step(Measurement.lost_frame(0.4))
    f.step(_m(0.6, valid=0xFF & ~1))  # x invalid
    f.step(Measurement(0.8, [np.nan, 0, 0, 0, 0, 0, 0, 0], 0xFF))
    f.step(_m(1.0, x=1e5))  # gate
    f.step(_m(1.2, heading=0.0, valid=0xFF & ~(1 << 6)))  # heading invalid, predicted one is fine
    c = f.counts
    assert c["lost"] == 8 and c["invalid"] == 2 and c["nonfinite"] == 1 and c["gate"] == 1
    assert c["no_heading"] == 0
    assert np.all(np.isfinite(f.x)) and abs(f.x[0]) < 5
    np.testing.assert_allclose(f.P, f.P.T, atol=0)
    assert np.linalg.eigvalsh(f.P).min() > 0
    assert set(REASONS) <= set(c)


def test_accelerations_masked_without_trustworthy_heading():
    f = VesselFilter(EstimatorConfig(max_heading_sigma_rad=0.05))
    f.step(_m(0.2, valid=0xFF & ~(1 << 6)))  # no heading at start: heading σ = π
    info = f.step(_m(0.4, valid=0xFF & ~(1 << 6)))
    assert not info.mask[2] and not info.mask[5]
    assert f.counts["no_heading"] == 2
