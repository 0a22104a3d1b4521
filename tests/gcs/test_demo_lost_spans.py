"""The demo's "samples lost" shading: gaps by each boat's own sample interval."""

import numpy as np

from gcs.demo.analysis import lost_spans


def test_a_stock_boat_reporting_every_half_second_lost_nothing():
    t = np.arange(0.0, 60.0, 0.5) + np.random.default_rng(0).uniform(-0.02, 0.02, 120)
    assert lost_spans(t) == []


def test_a_missing_report_of_a_stock_boat_is_one_span():
    t = np.delete(np.arange(0.0, 30.0, 0.5), 20)  # the report at 10.0 s lost
    assert lost_spans(t) == [(9.5, 10.5)]


def test_a_lost_batch_of_an_oceano_boat_is_one_span():
    t = np.arange(0.0, 20.0, 0.2)
    t = np.concatenate([t[:50], t[55:]])  # five samples (one batch) lost
    spans = lost_spans(t)
    assert len(spans) == 1
    assert spans[0][0] == t[49] and spans[0][1] == t[50]


def test_a_stock_boat_is_judged_by_the_rate_the_gcs_set():
    from pathlib import Path

    from gcs.demo.analysis import expected_interval_s
    from gcs.demo.config import DemoConfig

    cfg = DemoConfig(boats=1, standard_boats=1, out=Path("out"))
    assert expected_interval_s(cfg, 1) is None  # oceano boat: its own median spacing
    interval = expected_interval_s(cfg, 2)
    assert interval == 0.5  # GLOBAL_POSITION_INT at 2 Hz
    t = np.arange(0.0, 10.0, 1.0)  # every other report missing
    assert len(lost_spans(t, interval)) == 9
    assert lost_spans(t) == []  # by its median spacing alone nothing would show
