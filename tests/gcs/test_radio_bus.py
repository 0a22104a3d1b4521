"""A radio's report on the bus and in the console: its key ``network/<n>/radio``, its
``oceano.radio/1`` payload, the publisher's put and the console's line."""

from __future__ import annotations

import json

import pytest

import dialect as mav
from gcs.bus.claims import Claim, merge_replies
from gcs.bus.errors import BusKeyError
from gcs.bus.keys import network_key, parse_network_key
from gcs.bus.payloads import encode_payload
from gcs.core import Publish
from gcs.core.radio import RadioHealth
from gcs.operator.console import FleetView
from gcs.schemas import SCHEMA_RADIO
from gcs.service.publisher import FleetPublisher
from gcs.service.states import StatesWriter
from gcs.service.stats import ServiceStats


def _payload() -> dict:
    msg = mav.mavlink_map[109](106, 108, 97, 22, 21, 3, 1)
    return RadioHealth().report(2, "link0", 51, 68, msg, 10.0)


def test_the_radio_key_round_trips_and_refuses_what_is_no_network() -> None:
    key = network_key("limfjord", 2)
    assert key == "oceano/limfjord/network/2/radio"
    assert parse_network_key(key) == ("limfjord", 2, "radio")
    assert network_key("limfjord", "*") == "oceano/limfjord/network/*/radio"
    assert parse_network_key("oceano/limfjord/network/x/radio") is None
    assert parse_network_key("oceano/limfjord/vessel/2/state") is None
    with pytest.raises(BusKeyError, match="network=1000"):
        network_key("limfjord", 1000)
    with pytest.raises(BusKeyError, match="kind='state'"):
        network_key("limfjord", 0, "state")


def test_the_payload_carries_its_schema_and_encodes() -> None:
    p = _payload()
    data, replaced = encode_payload("radio", p)
    back = json.loads(data)
    assert back["schema"] == SCHEMA_RADIO == "oceano.radio/1" and not replaced
    assert (back["network"], back["radio"], back["txbuf_pct"]) == (2, "link0/51.68", 97)


class _Bus:
    def __init__(self) -> None:
        self.radio: list[tuple[int, dict]] = []
        self.put_calls = 0

    def put_radio(self, network: int, payload: dict) -> None:
        self.radio.append((network, payload))

    def put(self, *args) -> None:
        self.put_calls += 1


def test_the_publisher_puts_a_radio_report_on_its_network() -> None:
    bus, stats = _Bus(), ServiceStats()
    pub = FleetPublisher(bus, StatesWriter(None), stats, lambda: 0.0, lambda: False)
    pub.publish(Publish("radio", 2, _payload()))
    assert [n for n, _ in bus.radio] == [2] and bus.put_calls == 0
    assert stats.published["radio"] == 1


def test_the_console_shows_a_line_per_radio() -> None:
    view = FleetView("limfjord")
    assert view.apply(network_key("limfjord", 2), _payload(), 0.0)
    assert not view.apply(network_key("limfjord", 2), {"schema": "oceano.radio/9"}, 0.0)
    assert not view.apply(network_key("other", 2), _payload(), 0.0)  # another fleet's
    assert view.ignored["schema:oceano.radio/9"] == 1 and view.ignored["foreign_key"] == 1
    lines = [line for line in view.render(0.0).splitlines() if line.startswith("radio ")]
    assert lines == [
        "radio net 2 link0/51.68: rssi -71.2 dBm, remote -70.2 dBm, noise -115.4/-115.9 dBm, "
        "txbuf 97 % free, 3 rx errors, 1 fixed"
    ]


def test_the_fleet_wide_status_keeps_each_networks_radios_from_its_owner() -> None:
    owned = {0: Claim(0, 1, "alpha"), 1: Claim(1, 1, "bravo")}
    radio = {"radios": [{"radio": "link0/51.68", "txbuf_pct": 97}]}
    replies = {
        "alpha": {"ok": True, "result": {"vessels": [], "radios": {"0": radio}}},
        "bravo": {
            "ok": True,
            "result": {"vessels": [], "radios": {"1": {"radios": []}, "0": {"radios": []}}},
        },
    }
    r = merge_replies("status", replies, owned)["result"]
    assert r["radios"] == {"0": radio, "1": {"radios": []}}  # bravo's view of 0 is not its own


def test_the_web_feed_passes_a_radio_report_by() -> None:
    """The web console's feed (its own messages are of vessels and surveys) takes the radio's put
    without failing, and its table keeps the radio's line."""
    from gcs.bus.client import Received
    from gcs.operator.web.feed import WebFeed

    feed = WebFeed("limfjord")
    data = json.dumps(_payload()).encode()
    feed.handle(Received("sub", network_key("limfjord", 2), data, 1), 0.0)
    assert list(feed.view.radios) == [(2, "link0/51.68")]
