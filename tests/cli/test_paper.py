"""``oceano paper fig4`` prints one JSON object and writes the PNG."""

import json

from gcs.cli import main


def test_fig4_json_and_png(tmp_path, capsys):
    out = tmp_path / "fig4.png"
    assert main(["paper", "fig4", "--json", "--duration", "60", "--out", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    rmse = data["rmse_m"]
    assert set(rmse) == {"all_packets", "lost_as_zeros", "lost_masked"}
    assert rmse["lost_as_zeros"] > 5 * rmse["lost_masked"]
    assert rmse["lost_masked"] < 2 * rmse["all_packets"]
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fig4_text_output(capsys):
    assert main(["paper", "fig4", "--duration", "30", "--model", "drag"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == ["all_packets", "lost_as_zeros", "lost_masked"]
