"""Shared strategies and checks for the planner tests."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st


@st.composite
def missions(draw, min_leg=5.0, max_leg=300.0, max_defl_deg=178.0, max_n=8):
    """Random open missions: (N, 2) waypoints from a heading random walk."""
    n = draw(st.integers(2, max_n))
    h0 = draw(st.floats(-np.pi, np.pi))
    defl = np.radians(
        np.array(
            draw(st.lists(st.floats(-max_defl_deg, max_defl_deg), min_size=n - 2, max_size=n - 2))
        )
    )
    legs = np.array(draw(st.lists(st.floats(min_leg, max_leg), min_size=n - 1, max_size=n - 1)))
    heads = h0 + np.concatenate([[0.0], np.cumsum(defl)])
    start = np.array(draw(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))))
    steps = np.column_stack([legs * np.cos(heads), legs * np.sin(heads)])
    return np.vstack([start, start + np.cumsum(steps, axis=0)])


def unwrap_steps(heading):
    return np.angle(np.exp(1j * np.diff(heading)))
