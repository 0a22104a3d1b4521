"""``oceano gcs --mavlink-out`` repeatable: each flag one endpoint, as ``[[mavlink_out]]`` tables
are."""

from __future__ import annotations

import argparse
import socket

import pytest

from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.cli.gcs import add_arguments, build_config
from gcs.config import ConfigError, MavlinkOutConfig
from tests.procs import free_udp_port, mavlink_listener, oceano_process, wait_until


def _config(*argv: str):
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return build_config(parser.parse_args(list(argv)))


def test_every_flag_is_an_endpoint_and_replaces_the_configs(tmp_path) -> None:
    toml = tmp_path / "gcs.toml"
    toml.write_text(
        '[[mavlink_out]]\nurl = "udpout:127.0.0.1:14551"\n[[mavlink_out]]\n'
        'url = "udpout:127.0.0.1:14552"\nnetwork = 2\n'
    )
    assert [(o.url, o.network) for o in _config("--config", str(toml)).mavlink_outs] == [
        ("udpout:127.0.0.1:14551", 0),
        ("udpout:127.0.0.1:14552", 2),
    ]
    cfg = _config(
        "--config",
        str(toml),
        "--mavlink-out",
        "udpin:127.0.0.1:14561",
        "--mavlink-out",
        "udpout:127.0.0.1:14562?network=1",
    )
    assert cfg.mavlink_outs == (
        MavlinkOutConfig("udpin:127.0.0.1:14561"),
        MavlinkOutConfig("udpout:127.0.0.1:14562", network=1),
    )


@pytest.mark.parametrize(
    "text, match",
    [
        ("udpout:127.0.0.1", "--mavlink-out: link URL"),
        ("udpout:127.0.0.1:14551?network=x", "--mavlink-out: link"),
        ("udpout:127.0.0.1:14551?accept_unsigned=1", "accept_unsigned is a link's"),
    ],
)
def test_a_bad_endpoint_is_a_config_error_naming_the_flag(text: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        _config("--mavlink-out", text)


@pytest.mark.e2e
def test_two_endpoints_on_the_command_line_both_serve_the_vessel() -> None:
    link = free_udp_port()
    boat = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    enc = Encoder(3, 1)
    samples = iter(realistic_samples(2000))
    with (
        mavlink_listener() as (port_a, seen_a),
        mavlink_listener() as (port_b, seen_b),
        oceano_process(
            "gcs",
            "--link",
            f"udpin:127.0.0.1:{link}",
            "--no-zenoh",
            "-q",
            "--duration",
            "60",
            "--mavlink-out",
            f"udpout:127.0.0.1:{port_a}",
            "--mavlink-out",
            f"udpout:127.0.0.1:{port_b}",
        ) as gcs,
    ):

        def both_have_a_position() -> bool:
            boat.sendto(enc.encode(next(samples)), ("127.0.0.1", link))
            return all(
                any(m.get_type() == "GLOBAL_POSITION_INT" for m in seen.get(3, ()))
                for seen in (seen_a, seen_b)
            )

        try:
            wait_until(
                both_have_a_position,
                "GLOBAL_POSITION_INT of vessel 3 on both endpoints",
                procs=[gcs],
                timeout_s=30,
            )
        finally:
            boat.close()
