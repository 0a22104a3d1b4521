"""Process models: the drag model against scipy's expm, the paper model's oscillation."""

import numpy as np
import pytest

from estimator import DragModel, PaperModel, predict
from estimator.errors import EstimatorConfigError
from estimator.models import van_loan_block


@pytest.mark.parametrize("dt", [0.05, 0.19, 0.2, 0.21, 0.8, 1.9, 2.1, 4.0, 10.0])
def test_drag_blocks_match_van_loan_expm(dt):
    m = DragModel((0.5, 0.3, 1.0), (0.06, 0.02, 0.005))
    F, Q = m.blocks(np.array([dt, 0.2]))
    for a in range(3):
        Fe, Qe = van_loan_block(m.k[a], m.q[a], dt)
        np.testing.assert_allclose(F[:, :, a, 0], Fe, rtol=1e-10, atol=1e-15)
        np.testing.assert_allclose(Q[:, :, a, 0], Qe, rtol=1e-8, atol=0)
        assert np.linalg.eigvalsh(Q[:, :, a, 0]).min() > 0


def test_zero_drag_is_the_white_jerk_model():
    T, q = 0.2, 0.3
    m = DragModel((0.0, 0.0, 0.0), (q, q, q))
    F, Q = m.transition(T)
    np.testing.assert_allclose(F[:3, :3], [[1, T, T * T / 2], [0, 1, T], [0, 0, 1]], rtol=1e-15)
    expect = q * np.array(
        [[T**5 / 20, T**4 / 8, T**3 / 6], [T**4 / 8, T**3 / 3, T**2 / 2], [T**3 / 6, T**2 / 2, T]]
    )
    np.testing.assert_allclose(Q[:3, :3], expect, rtol=1e-14)


def _sign_changes(k, dt, model_cls, steps=60):
    m = model_cls((k, k, k), (1e-3, 1e-3, 1e-3))
    F, Q = m.transition(dt)
    x = np.zeros(9)
    x[1] = 1.0  # unit velocity, no input: drag should only bleed it off
    v = []
    for _ in range(steps):
        x, _ = predict(x, np.eye(9), F, Q)
        v.append(x[1])
    v = np.array(v)
    return int(np.sum(np.diff(np.sign(v)) != 0)), v


@pytest.mark.parametrize("k", [0.5, 1.0, 1.5, 3.0])
def test_paper_model_oscillates_iff_kT_above_quarter(k):
    dt = 0.2
    paper = PaperModel((k, k, k), (1e-3, 1e-3, 1e-3))
    complex_modes = np.abs(paper.eigenvalues(dt).imag).max() > 0
    assert complex_modes == (k * dt > 0.25)
    n_paper, _v_paper = _sign_changes(k, dt, PaperModel)
    n_drag, v_drag = _sign_changes(k, dt, DragModel)
    assert n_drag == 0 and np.all(np.diff(v_drag) <= 1e-15)  # drag model: monotone decay
    if k * dt > 0.25:
        assert n_paper >= 2  # velocity overshoots through zero, repeatedly
    else:
        assert n_paper == 0


def test_bad_parameters_are_rejected():
    with pytest.raises(EstimatorConfigError, match="drag_per_s"):
        DragModel((-1.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    with pytest.raises(EstimatorConfigError):
        DragModel((0.5, 0.5, 1.0), (1.0, 1.0, 1.0)).blocks(np.array([-0.1]))
