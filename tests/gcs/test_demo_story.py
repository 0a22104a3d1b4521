"""The demo's story without running it: its end words from a summary, its plots' legends from
synthetic data, the survey book's progress and completeness words, the survey and plan plots'
legends, the console's loss cell (issue 28)."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import box

from gcs.demo.plots import plot_errors, plot_tracks
from gcs.demo.story import drop_line, loss_figures, story_lines
from gcs.operator.console import FleetView
from gcs.survey import SurveyBook
from planner.survey_area import plan_lines


def _summary() -> dict:
    """A survey demo's summary, as far as the story reads it: 4 100 frames from the boats, 205 lost
    at random, 117 collided, 2 refused by the GCS."""
    return {
        "config": {"speed": 5.0, "loss": 0.05},
        "boats": {"1": {"gcs_loss": 0.061}, "2": {"gcs_loss": 0.152}, "3": {"gcs_loss": 0.08}},
        "link": {"per_side": {"boats": {"sent": 4100, "delivered": 3778, "collided": 117}}},
        "gcs_summary": {"core": {"bad_frames": 1, "decode_errors": 1}},
        "survey_drop": {"sysid": 4, "t_s": 712.4, "progress": 0.634, "reallocated": True},
        "survey": {
            "completion": "complete: 13 of 15 lines done, holidays 0.42 % of the surveyable "
            "cells, below the 1 % bound"
        },
    }


def test_the_end_says_the_boat_was_dropped_on_purpose_and_takes_the_loss_apart():
    lines = story_lines(_summary())
    assert (
        lines[0] == "boat 4: dropped at t=712 s on purpose (route 63 % done, its lines reallocated)"
    )
    assert lines[1].startswith("survey complete: 13 of 15 lines done, holidays 0.42 %")
    f = loss_figures(_summary())
    assert f is not None
    assert (f["sent"], f["collided"], f["lost_random"], f["refused"]) == (4100, 117, 205, 2)
    assert f["lost_random_pct"] == pytest.approx(5.0) and f["collided_pct"] == pytest.approx(2.85)
    assert lines[2] == (
        "radio, boats to GCS: 4100 frames sent; 5.0 % lost at random on the air (--loss 5 %), "
        "2.9 % collided (117), 2 refused by the GCS; the GCS missed 6.1-15.2 % of each boat's "
        "frames from the first it heard (the console's loss_%: random and collided together)"
    )
    # the sped-up jitter, with its figure: 4 ms of wall time is 20 ms simulated at x5
    assert "x5" in lines[3] and "4 ms" in lines[3] and "20 ms of simulated airtime" in lines[3]


def test_a_drop_before_the_reallocation_and_a_run_without_a_relay_say_so():
    drop = {"sysid": 3, "t_s": 99.6, "progress": None, "reallocated": False}
    assert drop_line(drop) == (
        "boat 3: dropped at t=100 s on purpose (route progress unknown, its lines not yet "
        "reallocated when the run ended)"
    )
    assert story_lines({"config": {}, "boats": {}}) == []
    no_collision = _summary() | {
        "link": {"per_side": {"boats": {"sent": 100, "delivered": 95, "collided": 0}}},
        "survey_drop": None,
        "survey": None,
    }
    (line,) = story_lines(no_collision)  # no collision: no word of jitter
    assert "0.0 % collided (0)" in line and "5.0 % lost at random" in line


def _track(t_s, x0: float, y0: float) -> dict[str, np.ndarray]:
    t = np.asarray(t_s, float)
    return {"t_s": t, "x_m": x0 + 2.0 * t, "y_m": np.full_like(t, y0)}


def _state(t_s, x0, y0, noise: float, seed: int) -> dict[str, np.ndarray]:
    s = _track(t_s, x0, y0)
    rng = np.random.default_rng(seed)
    s["x_m"] = s["x_m"] + rng.normal(0, noise, s["x_m"].shape)
    s["sigma_pos_m"] = np.full_like(s["t_s"], noise)
    return s


def test_the_tracks_draw_a_dropped_boat_up_to_its_drop(tmp_path):
    t = np.arange(0.0, 200.0, 0.2)
    truth = {1: _track(t, 0, 0), 2: _track(t[t <= 100.0], 0, 8)}
    states = {1: _state(t, 0, 0, 0.1, 1), 2: _state(t, 0, 8, 0.1, 2)}  # 2 predicted after its drop
    paths = {1: {1: {"x_m": np.array([0.0, 400.0]), "y_m": np.array([0.0, 0.0])}}}
    labels = plot_tracks(tmp_path / "tracks.png", [1, 2], paths, states, truth, {2: 100.0})
    assert labels == [
        "planned path",
        "boat 1: fused estimate (markers)",
        "boat 1: true track (line)",
        "boat 2: fused estimate (markers)",
        "boat 2: true track (line)",
        "boat 2, dropped at t=100 s (on purpose)",
    ]
    assert (tmp_path / "tracks.png").stat().st_size > 10_000


def test_the_error_panels_skip_a_boat_without_data_and_legend_the_missing_samples(tmp_path):
    t = np.arange(0.0, 200.0, 0.2)
    gap = (t > 50.0) & (t < 60.0)  # 10 s of samples missing on boat 1
    truth = {1: _track(t, 0, 0), 2: _track(t[t <= 100.0], 0, 8)}
    states = {
        1: {k: v[~gap] for k, v in _state(t, 0, 0, 0.1, 1).items()},
        2: _state(t, 0, 8, 0.1, 2),
    }
    gnss = {1: _state(t, 0, 0, 0.7, 3)}
    legends = plot_errors(
        tmp_path / "err.png", [1, 2, 3], states, truth, gnss, {}, {2: 100.0}, title="e"
    )
    assert sorted(legends) == [1, 2]  # boat 3 has no data: no empty panel
    assert legends[1] == ["raw GNSS", "fused (GCS)", "fused 1-sigma", "samples missing (1 gaps)"]
    assert legends[2] == ["fused (GCS)", "fused 1-sigma", "dropped on purpose at t=100 s"]


def _book() -> SurveyBook:
    area = box(0.0, 0.0, 300.0, 144.0)
    water = area.buffer(60.0)
    return SurveyBook("s1", area, water, plan_lines(area, 40.0, 0.1, water=water))


def _sail(book: SurveyBook, vid: int, a, b) -> None:
    a, b = np.asarray(a, float), np.asarray(b, float)
    for f in np.linspace(0.0, 1.0, int(np.hypot(*(b - a)) / 0.5) + 1):
        p = a + f * (b - a)
        book.observe(vid, float(p[0]), float(p[1]))


def test_progress_is_over_the_work_and_a_reallocation_does_not_reset_it():
    book = _book()
    book.allocate({1: (-30.0, 0.0), 2: (-30.0, 150.0)})
    mine = book.lines_of(1)
    assert len(mine) == 2 and book.progress(1) == 0.0 and book.progress(9) is None
    a, b = book.book[mine[0]].xy_m
    u = (b - a) / np.hypot(*(b - a))
    _sail(book, 1, a - 15 * u, b + 15 * u)  # boat 1's first line whole
    book.update()
    before = book.progress(1)
    assert 0.5 <= before < 0.56  # one line of two, and the neighbour's overlap on the other
    # boat 2 gone: boat 1 gets the rest, on a new route; its done line still counts
    book.allocate({1: tuple(b + 15 * u)})
    after = book.progress(1)
    assert book.book[mine[0]].vessel == 1 and len(book.lines_of(1)) == 3
    assert 0.25 <= after < 0.3  # more lines given lower it: one of four, not 0 on the new route
    _sail(book, 1, b + 15 * u, b + 15 * u + (0.0, 1.0))
    book.update()
    assert book.progress(1) >= after  # the same work: it never goes back


def test_complete_only_when_every_line_is_done_or_the_holidays_are_below_the_bound():
    book = _book()
    book.allocate({1: (-30.0, 0.0)})
    assert not book.complete and book.completion().startswith("not complete: 0 of 4 lines done")
    assert "above the 1 % bound; work left to sail" in book.completion()
    for a, b in book.lines.xy_m:
        u = (b - a) / np.hypot(*(b - a))
        _sail(book, 1, a - 15 * u, b + 15 * u)
    _sail(book, 1, book.lines.xy_m[-1][1] + 15 * u, book.lines.xy_m[-1][1] + 60 * u)
    book.update()
    assert book.complete and book.settled
    assert book.completion() == "complete: every line done"
    assert book.holiday_bound == pytest.approx(0.01)


def test_the_survey_map_has_a_legend_for_the_area_the_coverage_and_the_holidays(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gcs.survey.report import plot_report

    book = _book()
    book.allocate({1: (-30.0, 0.0)})
    a, b = book.lines.xy_m[0]
    _sail(book, 1, a, b)  # one line: the rest is holidays
    book.update()
    seen: list[list[str]] = []
    savefig = plt.Figure.savefig

    def spy(fig, *args, **kw):
        seen.append([t.get_text() for t in fig.axes[0].get_legend().get_texts()])
        return savefig(fig, *args, **kw)

    plt.Figure.savefig = spy  # type: ignore[method-assign]
    try:
        plot_report(book, str(tmp_path / "survey.png"))
    finally:
        plt.Figure.savefig = savefig  # type: ignore[method-assign]
    (labels,) = seen
    assert labels[:4] == ["survey area", "covered (swath footprint)", "holidays", "planned lines"]
    assert labels[-1] == "boat 1"


def test_the_plan_map_draws_the_geofence_edge_in_view(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planner import plan_path
    from planner.plot import plot_path

    wp = np.array([[0.0, 0.0], [200.0, 0.0], [200.0, 50.0]])
    path = plan_path(wp)
    fence = box(-100.0, -60.0, 300.0, 200.0)  # the nearest edge: the south one, 60 m off
    seen = {}
    savefig = plt.Figure.savefig

    def spy(fig, *args, **kw):
        ax = fig.axes[0]
        seen["labels"] = [t.get_text() for t in ax.get_legend().get_texts()]
        seen["ylim"] = ax.get_ylim()
        return savefig(fig, *args, **kw)

    monkeypatch.setattr(plt.Figure, "savefig", spy)
    plot_path(path, tmp_path / "plan.png", fence)
    assert "geofence edge" in seen["labels"]
    assert seen["ylim"][0] < -60.0  # the nearest edge is in view


def test_the_console_loss_cell_shows_the_refused_frames_apart():
    view = FleetView("f")
    view.apply("oceano/f/vessel/2/state", {"schema": "oceano.state/1", "sysid": 2}, 100.0)
    view.apply(
        "oceano/f/vessel/2/link",
        {"schema": "oceano.link/1", "loss": 0.062, "decode_errors": 3},
        100.5,
    )
    table = view.render(101.0)
    assert "loss_% missed on the air (random and collided), /N refused" in table.splitlines()[0]
    (row,) = [line for line in table.splitlines() if line.split()[:1] == ["2"]]
    assert "6.2/3" in row.split()


def test_a_survey_demo_on_another_area_plans_and_tells_the_gcs_that_area(tmp_path):
    # oceano demo --survey --area FILE: the GCS's [survey] names the file, and the lines are
    # spaced for the sonar over that area's seabed (its shallow quantile, not the whole area's)
    from gcs.demo import DemoConfig
    from gcs.demo.survey import gcs_config_lines, planning_swath_m
    from tests.procs import west_of_the_survey_area

    west = west_of_the_survey_area(tmp_path / "west.geojson")
    cfg = DemoConfig(boats=4, survey=True, area=str(west), out=tmp_path)
    _, table = gcs_config_lines(cfg)
    assert f'area = "{west}"' in table
    swath_m, depth_m = planning_swath_m(cfg)
    full_swath_m, full_depth_m = planning_swath_m(DemoConfig(boats=4, survey=True, out=tmp_path))
    assert 5.0 < swath_m < 60.0 and depth_m > 0.5
    assert (swath_m, depth_m) != (full_swath_m, full_depth_m)
