"""``benchmarks/refresh.py``'s rewriting of the figures between markers (pure text), and the blocks
it makes of a demo's summary; the repository's documents hold the blocks it writes."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _refresh():
    spec = importlib.util.spec_from_file_location("refresh", REPO / "benchmarks" / "refresh.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["refresh"] = mod
    spec.loader.exec_module(mod)
    return mod


refresh = _refresh()

DOC = """# Title
Some words.
<!-- refresh:demo-rmse -->
RMSE 0.25–0.37 m (stale)
<!-- /refresh -->
between
<!-- refresh:other -->
left alone
<!-- /refresh -->
end
"""


def test_a_block_is_rewritten_between_its_markers_and_the_rest_is_kept():
    text, changed = refresh.rewrite(DOC, {"demo-rmse": "RMSE 0.12–0.16 m"})
    assert changed == ["demo-rmse"]
    assert text == DOC.replace("RMSE 0.25–0.37 m (stale)", "RMSE 0.12–0.16 m")
    # the same figures again: nothing changes; an empty block is filled
    assert refresh.rewrite(text, {"demo-rmse": "RMSE 0.12–0.16 m\n"}) == (text, [])
    empty = "a\n<!-- refresh:demo-rmse -->\n<!-- /refresh -->\nb\n"
    assert refresh.rewrite(empty, {"demo-rmse": "x\ny"})[0] == (
        "a\n<!-- refresh:demo-rmse -->\nx\ny\n<!-- /refresh -->\nb\n"
    )
    assert refresh.blocks_in(DOC) == ["demo-rmse", "other"]


def test_broken_markers_name_the_document_and_the_block():
    with pytest.raises(refresh.RefreshError, match=r"README.md: refresh block 'demo-rmse' has no"):
        refresh.rewrite("<!-- refresh:demo-rmse -->\nx\n", {"demo-rmse": "y"}, "README.md")
    twice = DOC + "<!-- refresh:other -->\n<!-- /refresh -->\n"
    with pytest.raises(refresh.RefreshError, match="'other' appears 2 times"):
        refresh.rewrite(twice, {}, "doc")


def test_the_blocks_of_a_demo_summary_carry_its_figures():
    summary = {
        "ended": "finished",
        "simulated_s": 530.2,
        "wall_s": 118.4,
        "config": {"speed": 5.0, "loss": 0.05},
        "boats": {
            str(i): {
                "kind": "oceano",
                "finished": True,
                "fused_rmse_m": r,
                "gnss_rmse_m": 0.7,
                "cross_track_rms_m": 0.15,
                "cross_track_max_m": 0.6,
                "gcs_loss": 0.06 + 0.01 * i,
            }
            for i, r in ((1, 0.121), (2, 0.158), (3, 0.14))
        },
        "link": {"per_side": {"boats": {"sent": 2000, "delivered": 1850, "collided": 50}}},
        "gcs_summary": {"core": {"bad_frames": 0, "decode_errors": 0}},
    }
    b = refresh.demo_blocks(summary, "oceano demo X")
    assert b["demo-run"].startswith("`oceano demo X` (refreshed by `python benchmarks/refresh.py`)")
    assert "3 boats, 3 finished, 530 simulated s in 118 wall s" in b["demo-run"]
    assert b["demo-rmse"].startswith("Fused position RMSE 0.12–0.16 m against raw GNSS 0.70 m")
    assert (
        "5.0 % lost at random" in b["demo-loss"]
        and "2.5 % collided (50 collisions)" in b["demo-loss"]
    )
    assert (
        "missed 7.0–9.0 %" in b["demo-loss"] and "25 ms of simulated airtime" not in b["demo-loss"]
    )
    assert "20 ms of simulated airtime" in b["demo-loss"]


def test_the_documents_hold_the_demo_blocks_once_each():
    for doc in refresh.DOCS:
        names = refresh.blocks_in(doc.read_text())
        assert names.count("demo-rmse") == 1 and names.count("demo-loss") == 1, doc
        refresh.rewrite(doc.read_text(), {}, doc.name)  # well formed


def test_the_readme_s_link_budget_is_what_the_command_computes_now():
    # the block as the command computes it today: README's boats-on-a-channel cannot go stale
    readme = refresh.DOCS[0].read_text()
    assert refresh.blocks_in(readme).count("link-budget") == 1
    _, stale = refresh.rewrite(readme, {"link-budget": refresh._budget()}, "README.md")
    assert stale == [], "README's link budget is stale: python benchmarks/refresh.py"
    plain = {
        "in_use": "oceano_telemetry",
        "link": {"uplink_reserve": 0.15, "cycle_s": 1.0},
        "encodings": {"oceano_telemetry": {"max_boats": 7}, "oceano_batch": {"max_boats": 5}},
    }
    signed = {"encodings": {"oceano_telemetry": {"max_boats": 6}}}
    text = refresh.budget_block(plain, signed)
    assert "7 boats at 5 Hz in a 1 s cycle" in text and "(6 signed)" in text and ": 5)" in text
