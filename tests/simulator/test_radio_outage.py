"""Scheduled outages (``oceano link --outage START:DURATION[,...]``): every profile drops what is on
the air both ways inside a window and counts it as ``dropped_outage``; what goes after it arrives.
The radios' packets (``max_frame_bytes``) are each profile's documented ones."""

from __future__ import annotations

import argparse

import pytest

import dialect as mav
from dialect.stream import Encoder
from gcs.cli.link import _outages
from simulator.radio import BOATS, GCS, RadioParams, make_radio
from simulator.radio.profiles import max_frame_bytes
from simulator.radio.sik import SikLink, SikParams

HB = Encoder(1, 1).encode(mav.mavlink_map[0](10, 3, 0, 0, 0, 3))


def test_the_outage_option_reads_windows_of_link_time() -> None:
    assert _outages("40:8") == ((40.0, 48.0),)
    assert _outages("90:10, 30:5") == ((30.0, 35.0), (90.0, 100.0))
    for bad in ("40", "40:0", "-1:5", "a:5", "30:10,35:5"):
        with pytest.raises(argparse.ArgumentTypeError, match="--outage"):
            _outages(bad)


@pytest.mark.parametrize("profile", ["transparent", "sik"])
def test_an_outage_drops_both_ways_and_the_link_comes_back(profile: str) -> None:
    radio = make_radio(profile, RadioParams(outages=((2.0, 4.0),)), seed=1)
    got: dict[str, list[float]] = {BOATS: [], GCS: []}
    t = 0.0
    while t < 6.0:
        radio.transmit(t, BOATS, HB, station=(BOATS, "boat"))
        radio.transmit(t + 0.25, GCS, HB, station=(GCS, "gcs"))
        for d in radio.deliveries(t + 0.5):
            if d.data == HB:  # not the SiK radio's own RADIO_STATUS
                got[d.side].append(d.t_s)
        t += 0.5
    stats = radio.stats.as_dict()
    assert stats["dropped_outage"] >= 6  # 4 writes a side in the 2 s window
    for side in (BOATS, GCS):
        assert not [x for x in got[side] if 2.05 < x < 4.0]  # nothing across the window
        assert [x for x in got[side] if x < 2.0] and [x for x in got[side] if 4.0 <= x <= 5.0]


def test_each_radio_has_its_packet() -> None:
    assert max_frame_bytes("sik") == SikLink(SikParams()).timing.max_data == 250
    assert max_frame_bytes("sik", ecc=True) == SikLink(SikParams(ecc=True)).timing.max_data == 118
    assert max_frame_bytes("xbee") == 256 and max_frame_bytes("transparent") is None
