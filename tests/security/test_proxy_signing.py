"""Attacks on the MAVLink vehicle proxy's signing (issue 32, "Trust, second pass"), over real
sockets.

- A signed HEARTBEAT + DO_SET_MODE HOLD captured from an operator and replayed from another UDP
  port, to real ``oceano gcs``/``link``/``sim`` processes: the replay is refused (the boat stays
  in the mode it was put in since, no COMMAND_ACK, counted as REPLAY) and the replayer is sent
  nothing, since the proxy judges timestamps per endpoint, not per client address.
- Sixteen and more unsigned sockets chattering at a signing ``udpin`` endpoint (a real service
  and proxy shell, in process): a signed operator is still admitted and served.
- A PARAM_SET signed with the fleet key or a boat's key is refused by a proxy that holds the
  operators' own key; the same PARAM_SET signed with that key is taken.
- The operators' key may be neither the fleet key nor a boat's, and a GCS that signs its links
  needs one: a ConfigError naming both files.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.modes import RoverMode
from dialect.signing import SignatureVerifier, create_key_file
from dialect.stream import Encoder, Frame, FrameParser
from gcs.config import GcsConfig, LinkConfig, MavlinkOutConfig, load_config
from gcs.errors import ConfigError
from gcs.service.shell import GcsService
from tests.e2e.proxy_fleet import proxy_fleet
from tests.procs import oceano_process, wait_until


class _Station:
    """A ground station on a UDP socket of its own: signs with ``key`` (None: unsigned), keeps every
    frame heard."""

    def __init__(
        self, to: tuple[str, int], key: bytes | None, check_key: bytes | None = None
    ) -> None:
        self.to = to
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.enc = Encoder(255, mav.MAV_COMP_ID_MISSIONPLANNER, signing_key=key)
        verifier = None if check_key is None else SignatureVerifier(check_key)
        self.parser = FrameParser(
            datagram=True, verifier=verifier
        )  # with check_key: only frames it signed
        self.frames: list[Frame] = []
        self.datagrams = 0

    def send(self, *frames: bytes) -> None:
        for f in frames:
            self.sock.sendto(f, self.to)

    def heartbeat(self) -> bytes:
        return self.enc.encode(
            mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
        )

    def read(self) -> list[Frame]:
        new = []
        while True:
            try:
                data = self.sock.recv(4096)
            except BlockingIOError:
                break
            self.datagrams += 1
            new += [e for e in self.parser.feed(data) if isinstance(e, Frame)]
        self.frames += new
        return new

    def of(self, sysid: int, msgid: int) -> list[Frame]:
        return [f for f in self.frames if f.sysid == sysid and f.msgid == msgid]

    def close(self) -> None:
        self.sock.close()


def _set_mode(enc: Encoder, sysid: int, mode: RoverMode) -> bytes:
    return enc.encode(
        mav.MAVLink_command_long_message(
            sysid,
            1,
            mav.MAV_CMD_DO_SET_MODE,
            0,
            mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            int(mode),
            0,
            0,
            0,
            0,
            0,
        )
    )


def _accepted_mode_acks(st: _Station, sysid: int) -> int:
    return sum(
        1
        for f in st.of(sysid, mav.MAVLINK_MSG_ID_COMMAND_ACK)
        if f.message.command == mav.MAV_CMD_DO_SET_MODE
        and f.message.result == mav.MAV_RESULT_ACCEPTED
    )


def _modes(st: _Station, sysid: int) -> list[int]:
    return [f.message.custom_mode for f in st.of(sysid, mav.MAVLINK_MSG_ID_HEARTBEAT)]


# ------------------------------------------------------------------- replay from another port
@pytest.mark.e2e
def test_a_signed_hold_replayed_from_another_port_is_refused_and_the_replayer_hears_nothing(
    tmp_path: Path,
) -> None:
    with proxy_fleet(tmp_path, boats=2, signing=True) as fleet:
        gcs = [p for n, p, _ in fleet.procs.procs if n == "gcs"]
        to = ("127.0.0.1", fleet.proxy_port)
        op = _Station(to, fleet.operators_key, check_key=fleet.operators_key)

        def beat_and_read(pred):
            op.send(op.heartbeat())
            op.read()
            return pred()

        wait_until(
            lambda: beat_and_read(lambda: _modes(op, 2)),
            "vessel 2's HEARTBEAT to the operator",
            gcs,
            90,
        )
        captured = [op.heartbeat(), _set_mode(op.enc, 2, RoverMode.HOLD)]
        op.send(*captured)
        wait_until(
            lambda: beat_and_read(
                lambda: _accepted_mode_acks(op, 2) == 1 and _modes(op, 2)[-1] == RoverMode.HOLD
            ),
            "HOLD accepted and shown",
            gcs,
            60,
        )
        op.send(
            _set_mode(op.enc, 2, RoverMode.RTL)
        )  # the operator moves on: a replayed HOLD would undo it
        wait_until(
            lambda: beat_and_read(
                lambda: _accepted_mode_acks(op, 2) == 2 and _modes(op, 2)[-1] == RoverMode.RTL
            ),
            "RTL accepted and shown",
            gcs,
            60,
        )

        replayer = _Station(to, None)
        for _ in range(3):
            replayer.send(*captured)
        seen = len(_modes(op, 2))
        # Twenty more of vessel 2's heartbeats (4 s of GCS time at 5x): a HOLD run would show in
        # them.
        wait_until(
            lambda: beat_and_read(lambda: len(_modes(op, 2)) >= seen + 20),
            "20 more heartbeats",
            gcs,
            60,
        )
        replayer.read()
        assert set(_modes(op, 2)[seen:]) == {int(RoverMode.RTL)}
        assert _accepted_mode_acks(op, 2) == 2
        assert replayer.datagrams == 0  # no COMMAND_ACK, no telemetry: never a client
        assert op.frames and all(
            f.authenticated for f in op.frames
        )  # everything the operator got: signed
        fleet.procs.stop("gcs")
        summary = json.loads((tmp_path / "gcs-summary.json").read_text())["mavlink_out"][0]
        assert (
            summary["signing"]["replay"] == 6 and summary["bad_signatures"] == 6
        )  # both frames, three times
        assert (
            summary["commands"] == 2
            and summary["peers"]["admitted"] == 1
            and summary["peers"]["refused"] == 6
        )
        op.close()
        replayer.close()


# --------------------------------------------------------- a service with its own operators' key
def _keys(tmp_path: Path) -> dict[str, bytes]:
    (tmp_path / "boats").mkdir()
    return {
        "fleet": create_key_file(tmp_path / "fleet.key"),
        "operators": create_key_file(tmp_path / "operators.key"),
        "boat": create_key_file(tmp_path / "boats" / "7.key"),
    }


def _config(tmp_path: Path, read_only_unsigned: bool = False, **out) -> GcsConfig:
    signing = {"signing_key": str(tmp_path / "operators.key")} | out
    return GcsConfig(
        fleet="p",
        links=(LinkConfig("udpin:127.0.0.1:0"),),
        signing_key=str(tmp_path / "fleet.key"),
        signing_key_dir=str(tmp_path / "boats"),
        mavlink_out=MavlinkOutConfig(
            "udpin:127.0.0.1:0", read_only_unsigned=read_only_unsigned, **signing
        ),
    )


@contextlib.contextmanager
def _served(
    cfg: GcsConfig, keys: dict[str, bytes]
) -> Iterator[tuple[GcsService, tuple[str, int], Callable]]:
    """The service on an event loop of its own thread, boat 7 reporting (signed with its own key).

    Yields the service, its proxy's address and ``on_loop(fn)``, which runs ``fn()`` on the
    service's loop and returns its value (the service's counters are read there, not raced).
    """
    loop = asyncio.new_event_loop()
    service = GcsService(cfg)
    stop = asyncio.Event()
    thread = threading.Thread(
        target=loop.run_until_complete, args=(service.run(stop),), daemon=True
    )
    thread.start()

    async def call(fn):
        return fn()

    try:
        wait_until(
            lambda: service.ready.is_set() or not thread.is_alive(),
            "the service ready",
            timeout_s=60,
        )
        assert thread.is_alive(), "the service ended before it was ready"
        boat = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        boat.sendto(
            Encoder(7, 1, signing_key=keys["boat"]).encode(
                dm.SampleBatch(tuple(realistic_samples(5)))
            ),
            service.local_address(),
        )
        boat.close()
        yield (
            service,
            service.proxy_address(),
            lambda fn: asyncio.run_coroutine_threadsafe(call(fn), loop).result(30),
        )
    finally:
        loop.call_soon_threadsafe(stop.set)
        thread.join(60)
        loop.close()


@pytest.mark.parametrize("read_only_unsigned", [False, True])
def test_sixteen_unsigned_sockets_do_not_lock_a_signed_operator_out(
    tmp_path: Path, read_only_unsigned: bool
) -> None:
    keys = _keys(tmp_path)
    with _served(_config(tmp_path, read_only_unsigned), keys) as (service, to, on_loop):
        chatter = [_Station(to, None) for _ in range(20)]
        op = _Station(to, keys["operators"], check_key=keys["operators"])

        def chatter_then_operator():
            for s in chatter:
                s.send(s.heartbeat())
                s.read()
            op.send(op.heartbeat())
            op.read()
            return op.of(7, mav.MAVLINK_MSG_ID_HEARTBEAT) and op.of(
                7, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
            )

        wait_until(
            chatter_then_operator, "the operator's vessel-7 HEARTBEAT and position", timeout_s=30
        )
        peers = on_loop(lambda: service.service_status()["mavlink_out"][0]["peers"])
        readers = sum(1 for s in chatter if s.frames)
        for s in chatter + [op]:
            s.close()
    assert all(f.authenticated for f in op.frames)
    if read_only_unsigned:  # one host's readers: four ports of it, never more
        assert readers <= 4 and peers["peers"] <= 5 and peers["refused_host"] >= 16
    else:  # unsigned sockets are no clients of a signing endpoint at all
        assert readers == 0 and peers["peers"] == 1 and peers["refused_unsigned"] >= 20


def test_a_param_set_signed_with_the_fleet_or_a_boats_key_is_refused(tmp_path: Path) -> None:
    keys = _keys(tmp_path)

    def param_set(key: bytes, rate_hz: float) -> bytes:
        return Encoder(255, 190, signing_key=key).encode(
            mav.MAVLink_param_set_message(7, 1, b"OCN_RATE_HZ", rate_hz, mav.MAV_PARAM_TYPE_REAL32)
        )

    def rate_values(op: _Station) -> list[float]:
        op.read()
        return [
            f.message.param_value
            for f in op.of(7, mav.MAVLINK_MSG_ID_PARAM_VALUE)
            if f.message.param_id == "OCN_RATE_HZ"
        ]

    with _served(_config(tmp_path), keys) as (service, to, on_loop):
        op = _Station(to, keys["operators"], check_key=keys["operators"])
        wait_until(
            lambda: (op.send(op.heartbeat()), op.read(), op.of(7, mav.MAVLINK_MSG_ID_HEARTBEAT))[
                -1
            ],
            "the operator's vessel-7 HEARTBEAT",
            timeout_s=30,
        )
        op.send(
            param_set(keys["fleet"], 2.0), param_set(keys["boat"], 3.0)
        )  # from the admitted client's port
        # A PARAM_SET signed with the operators' key after them: its PARAM_VALUE says both went by.
        op.send(param_set(keys["operators"], 4.0))
        values = wait_until(lambda: rate_values(op), "the operators' PARAM_VALUE", timeout_s=30)
        status = on_loop(lambda: service.service_status()["mavlink_out"][0])
        op.close()
    assert values == [4.0]  # only the operators' PARAM_SET was answered, and it took
    assert status["bad_signatures"] == 2 and status["signing"]["bad_signature"] == 2


@pytest.mark.parametrize("which", ["fleet", "boat"])
def test_an_operators_key_that_is_the_fleet_or_a_boats_key_is_a_config_error(
    tmp_path: Path, which: str
) -> None:
    _keys(tmp_path)
    same = tmp_path / "fleet.key" if which == "fleet" else tmp_path / "boats" / "7.key"
    with pytest.raises(
        ConfigError, match="is the fleet key" if which == "fleet" else "is boat 7's key"
    ) as err:
        GcsService(_config(tmp_path, signing_key=str(same)))
    assert same.name in str(err.value) and str(tmp_path) not in str(
        err.value
    )  # both named, no directories


def test_the_operators_key_file_is_found_beside_the_config_file(tmp_path: Path) -> None:
    _keys(tmp_path)
    (tmp_path / "gcs.toml").write_text(
        '[mavlink_out]\nurl = "udpin:127.0.0.1:0"\nsigning_key = "operators.key"\n'
    )
    assert load_config(tmp_path / "gcs.toml").mavlink_outs[0].signing_key == str(
        tmp_path / "operators.key"
    )
    (tmp_path / "gcs.toml").write_text(
        '[mavlink_out]\nurl = "udpin:127.0.0.1:0"\nsigning_key = "nobody.key"\n'
    )
    with pytest.raises(
        ConfigError, match=r"mavlink_out\.signing_key = 'nobody\.key': no such file"
    ):
        load_config(tmp_path / "gcs.toml")


def test_a_signing_gcs_with_a_mavlink_out_without_its_own_key_is_a_config_error(
    tmp_path: Path,
) -> None:
    _keys(tmp_path)
    cfg = _config(tmp_path)
    with pytest.raises(ConfigError, match="no signing_key"):
        GcsService(
            GcsConfig(
                fleet="p",
                links=cfg.links,
                signing_key=cfg.signing_key,
                mavlink_out=MavlinkOutConfig("udpin:127.0.0.1:0"),
            )
        )


def test_oceano_gcs_refuses_to_start_when_the_operators_key_is_the_fleet_key(
    tmp_path: Path,
) -> None:
    create_key_file(tmp_path / "fleet.key")
    args = (
        "gcs",
        "--no-zenoh",
        "--link",
        "udpin:127.0.0.1:0",
        "--signing-key",
        str(tmp_path / "fleet.key"),
        "--mavlink-out",
        "udpin:127.0.0.1:0",
        "--duration",
        "30",
    )
    with oceano_process(*args, "--mavlink-out-key", str(tmp_path / "fleet.key")) as same:
        _, err = same.communicate(timeout=60)
    assert same.returncode == 2
    assert "mavlink_out.signing_key = fleet.key is the fleet key (signing_key = fleet.key)" in err
    assert str(tmp_path) not in err  # file names, not the host's directories
    with oceano_process(*args) as missing:  # no operators' key at all: no fallback to the fleet key
        _, err = missing.communicate(timeout=60)
    assert missing.returncode == 2 and "no signing_key" in err
