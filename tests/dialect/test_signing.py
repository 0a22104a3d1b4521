"""MAVLink 2 signing: key files, the verifier's verdicts, and the parser's accounting with it."""

from __future__ import annotations

import itertools
import os
import stat

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dialect as mav
from dialect.signing import (
    SIGNING_EPOCH_UNIX_S,
    SignatureVerifier,
    SigningKeyError,
    Verdict,
    compute_signature,
    create_key_file,
    fingerprint,
    load_key,
    signature_fields,
    ticks_to_unix,
    unix_to_ticks,
)
from dialect.stream import BadFrame, BadKind, Encoder, Frame, FrameParser

KEY = bytes(range(32))
OTHER = bytes(range(100, 132))


def _arm(target: int = 1):
    return mav.MAVLink_command_long_message(
        target, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
    )


def _fixed_clock(t: float):
    return lambda: t


# ----------------------------------------------------------------------------- key files
def test_create_key_file_is_owner_only_and_round_trips(tmp_path) -> None:
    path = tmp_path / "fleet.key"
    key = create_key_file(path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    text = path.read_text()
    assert text == key.hex() + "\n" and len(text.strip()) == 64
    assert load_key(path) == key


def test_create_refuses_to_overwrite_unless_forced(tmp_path) -> None:
    path = tmp_path / "fleet.key"
    first = create_key_file(path)
    with pytest.raises(SigningKeyError, match="exists"):
        create_key_file(path)
    assert load_key(path) == first
    second = create_key_file(path, force=True)
    assert second != first and load_key(path) == second
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert [p.name for p in tmp_path.iterdir()] == ["fleet.key"]  # no temporary file left


def test_load_refuses_readable_by_others_and_malformed(tmp_path) -> None:
    path = tmp_path / "k"
    create_key_file(path)
    os.chmod(path, 0o644)
    with pytest.raises(SigningKeyError, match="0644"):
        load_key(path)
    os.chmod(path, 0o600)
    path.write_text("abcd\n")
    with pytest.raises(SigningKeyError, match="4 characters"):
        load_key(path)
    path.write_text("zz" * 32)
    with pytest.raises(SigningKeyError, match="hexadecimal"):
        load_key(path)
    with pytest.raises(SigningKeyError, match="cannot read"):
        load_key(tmp_path / "missing")


def test_fingerprint_is_short_stable_and_reveals_no_key_bytes() -> None:
    fp = fingerprint(KEY)
    assert fp == fingerprint(KEY) and fp != fingerprint(OTHER)
    assert len(fp.replace(":", "")) == 16
    assert fp.replace(":", "") not in KEY.hex() and KEY.hex()[:8] not in fp.replace(":", "")


def test_keys_cli_create_and_show(tmp_path, capsys) -> None:
    from gcs.cli import main

    path = tmp_path / "fleet.key"
    assert main(["keys", "create", str(path)]) == 0
    key = load_key(path)
    assert main(["keys", "create", str(path)]) == 1
    assert load_key(path) == key
    assert main(["keys", "show", str(path)]) == 0
    out = capsys.readouterr().out
    assert fingerprint(key) in out and key.hex() not in out


def test_keys_cli_rotate_keeps_the_previous_key_owner_only_until_retired(tmp_path, capsys) -> None:
    from gcs.cli import main

    path = tmp_path / "fleet.key"
    assert main(["keys", "create", str(path)]) == 0
    old = load_key(path)
    assert main(["keys", "rotate", str(path)]) == 0
    new, prev = load_key(path), load_key(tmp_path / "fleet.key.prev")
    assert new != old and prev == old
    assert {p.name: stat.S_IMODE(p.stat().st_mode) for p in tmp_path.iterdir()} == {
        "fleet.key": 0o600,
        "fleet.key.prev": 0o600,
    }
    capsys.readouterr()
    assert (
        main(["keys", "rotate", str(path)]) == 1
    )  # a second rotation would drop a key still in use
    assert "retire the previous key first" in capsys.readouterr().err and load_key(path) == new
    assert main(["keys", "show", str(path)]) == 0
    out = capsys.readouterr().out
    assert (
        fingerprint(new) in out
        and fingerprint(old) in out
        and old.hex() not in out
        and new.hex() not in out
    )
    assert main(["keys", "retire", str(path)]) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["fleet.key"] and load_key(path) == new
    assert main(["keys", "retire", str(path)]) == 0
    assert "no previous key" in capsys.readouterr().out
    assert main(["keys", "rotate", str(tmp_path / "missing.key")]) == 1


# --------------------------------------------------------------------- the signing itself
def test_encoder_signature_matches_the_spec_and_pymavlink() -> None:
    t = SIGNING_EPOCH_UNIX_S + 1000.0
    enc = Encoder(255, 190, signing_key=KEY, link_id=7, clock=_fixed_clock(t))
    raw = enc.encode(_arm())
    link_id, ts = signature_fields(raw)
    assert link_id == 7 and ts == 1000 * 100_000  # 10 µs ticks since 2015-01-01
    assert raw[-6:] == compute_signature(KEY, raw[:-6])
    # pymavlink's own check accepts it with the key and refuses it with another one.
    ref = mav.MAVLink(None)
    ref.signing.secret_key = KEY
    assert ref.check_signature(bytearray(raw), 255, 190)
    ref2 = mav.MAVLink(None)
    ref2.signing.secret_key = OTHER
    assert not ref2.check_signature(bytearray(raw), 255, 190)


def test_encoder_timestamps_strictly_increase_within_a_tick_and_if_the_clock_steps_back() -> None:
    times = iter(
        [SIGNING_EPOCH_UNIX_S + 50.0] * 20
        + [SIGNING_EPOCH_UNIX_S + 10.0] * 5
        + [SIGNING_EPOCH_UNIX_S + 60.0]
    )
    enc = Encoder(255, 190, signing_key=KEY, clock=lambda: next(times))
    ts = [signature_fields(enc.encode(_arm()))[1] for _ in range(26)]
    assert all(b > a for a, b in itertools.pairwise(ts))
    assert ts[0] == 50 * 100_000 and ts[-1] == 60 * 100_000


def test_verifier_verdicts() -> None:
    t0 = SIGNING_EPOCH_UNIX_S + 10_000.0
    v = SignatureVerifier(KEY)
    good = Encoder(255, 190, signing_key=KEY, clock=_fixed_clock(t0))
    bad = Encoder(255, 190, signing_key=OTHER, clock=_fixed_clock(t0 + 5))
    plain = Encoder(255, 190)

    def judge(raw: bytes) -> Verdict:
        return v.check(raw, raw[5], raw[6], mav.MAVLINK_MSG_ID_COMMAND_LONG, bool(raw[2] & 1))

    first = good.encode(_arm())
    assert judge(first) is Verdict.SIGNED
    assert judge(first) is Verdict.REPLAY  # the same frame again
    assert judge(plain.encode(_arm())) is Verdict.UNSIGNED
    assert judge(bad.encode(_arm())) is Verdict.BAD_SIGNATURE
    assert judge(good.encode(_arm())) is Verdict.SIGNED  # the genuine stream goes on
    tampered = bytearray(good.encode(_arm()))
    tampered[-7] ^= 0x01  # the timestamp is signed: a replay with a new timestamp fails
    assert judge(bytes(tampered)) is Verdict.BAD_SIGNATURE
    assert v.counts == {
        "signed": 2,
        "unsigned_accepted": 0,
        "unsigned": 1,
        "bad_signature": 2,
        "replay": 1,
        "future": 0,
    }
    assert (
        SignatureVerifier(KEY, accept_unsigned=True).check(
            plain.encode(_arm()), 255, 190, 76, False
        )
        is Verdict.UNSIGNED_ACCEPTED
    )


def test_new_stream_must_start_within_the_window_of_the_newest() -> None:
    t0 = SIGNING_EPOCH_UNIX_S + 100_000.0
    v = SignatureVerifier(KEY, replay_window_s=60.0)
    a = Encoder(255, 190, signing_key=KEY, clock=_fixed_clock(t0))
    assert v.check(a.encode(_arm()), 255, 190, 76, True) is Verdict.SIGNED
    late = Encoder(255, 191, signing_key=KEY, clock=_fixed_clock(t0 - 61.0))
    assert v.check(late.encode(_arm()), 255, 191, 76, True) is Verdict.REPLAY
    ok = Encoder(255, 192, signing_key=KEY, clock=_fixed_clock(t0 - 59.0))
    assert v.check(ok.encode(_arm()), 255, 192, 76, True) is Verdict.SIGNED
    # With a clock, a fresh verifier already refuses frames recorded long before it started.
    fresh = SignatureVerifier(KEY, clock=_fixed_clock(t0 + 3600.0))
    assert fresh.check(a.encode(_arm()), 255, 190, 76, True) is Verdict.REPLAY
    assert unix_to_ticks(t0 + 3600.0) > signature_fields(a.encode(_arm()))[1]


def test_forged_future_timestamp_does_not_lock_out_the_genuine_sender() -> None:
    # pymavlink stores a stream's timestamp before checking the signature; this verifier must not.
    t0 = SIGNING_EPOCH_UNIX_S + 5000.0
    v = SignatureVerifier(KEY)
    genuine = Encoder(255, 190, signing_key=KEY, clock=_fixed_clock(t0))
    forged = Encoder(255, 190, signing_key=OTHER, clock=_fixed_clock(t0 + 10_000.0))
    assert v.check(forged.encode(_arm()), 255, 190, 76, True) is Verdict.BAD_SIGNATURE
    assert v.check(genuine.encode(_arm()), 255, 190, 76, True) is Verdict.SIGNED


def test_per_source_keys() -> None:
    v = SignatureVerifier({3: OTHER, None: KEY})
    from3 = Encoder(3, 1, signing_key=OTHER)
    from4 = Encoder(4, 1, signing_key=OTHER)
    assert v.check(from3.encode(_arm()), 3, 1, 76, True) is Verdict.SIGNED
    assert v.check(from4.encode(_arm()), 4, 1, 76, True) is Verdict.BAD_SIGNATURE
    with pytest.raises(SigningKeyError):
        SignatureVerifier(b"short")


# ------------------------------------------------------------------------- in the parser
def test_parser_with_verifier_rejects_whole_frames_and_counts_them() -> None:
    good = Encoder(255, 190, signing_key=KEY)
    g1 = good.encode(_arm())
    stream = [
        b"\x00junk",
        g1,
        Encoder(255, 190).encode(_arm()),
        Encoder(255, 190, signing_key=OTHER).encode(_arm()),
        g1,
        good.encode(_arm()),
    ]
    parser = FrameParser(verifier=SignatureVerifier(KEY))
    events = parser.feed(b"".join(stream))
    kinds = [e.kind if isinstance(e, BadFrame) else "frame" for e in events]
    assert kinds == [
        BadKind.GARBAGE,
        "frame",
        BadKind.UNSIGNED,
        BadKind.BAD_SIGNATURE,
        BadKind.REPLAY,
        "frame",
    ]
    frames = [e for e in events if isinstance(e, Frame)]
    assert all(f.signed and f.authenticated for f in frames)
    rejected = [e for e in events if isinstance(e, BadFrame) and e.kind is not BadKind.GARBAGE]
    assert [(e.nbytes, e.sysid, e.msgid) for e in rejected] == [
        (len(stream[2]), 255, 76),
        (len(stream[3]), 255, 76),
        (len(g1), 255, 76),
    ]
    s = parser.stats
    assert (s.unsigned, s.bad_signature, s.replay, s.rejected, s.bad_frames) == (1, 1, 1, 3, 0)
    assert s.bytes_in == s.bytes_good + s.bytes_discarded + parser.pending
    assert s.bytes_good == len(g1) + len(stream[5])


def test_parser_without_verifier_is_unchanged() -> None:
    raw = Encoder(255, 190, signing_key=KEY).encode(_arm())
    (f,) = FrameParser().feed(raw)
    assert f.signed and not f.authenticated


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.sampled_from(["good", "plain", "other", "replay", "noise", "cut"]), max_size=12),
    st.binary(max_size=40),
    st.integers(1, 64),
)
def test_parser_with_verifier_never_raises_and_accounts_every_byte(plan, noise, chunk) -> None:
    good = Encoder(255, 190, signing_key=KEY)
    other = Encoder(255, 190, signing_key=OTHER)
    plain = Encoder(255, 190)
    last = good.encode(_arm())
    parts = [last]
    for item in plan:
        if item == "good":
            last = good.encode(_arm())
            parts.append(last)
        elif item == "plain":
            parts.append(plain.encode(_arm()))
        elif item == "other":
            parts.append(other.encode(_arm()))
        elif item == "replay":
            parts.append(last)
        elif item == "noise":
            parts.append(noise)
        else:
            parts.append(good.encode(_arm())[:5])
    data = b"".join(parts)
    parser = FrameParser(verifier=SignatureVerifier(KEY))
    for i in range(0, len(data), chunk):
        parser.feed(data[i : i + chunk])
    parser.flush()
    s = parser.stats
    assert s.bytes_in == len(data) == s.bytes_good + s.bytes_discarded + parser.pending
    assert s.frames >= 1


def test_verifier_refuses_a_good_signature_from_the_future_and_forgets_a_stream():
    """A key holder a year ahead of the clock is refused (FUTURE) and never advances the stream;
    without a bound its frame is taken but moves the stream only to the clock, so the genuine
    sender goes on at once; ``forget`` starts a stream afresh."""
    now = [1_800_000_000.0]
    bounded = SignatureVerifier(KEY, clock=lambda: now[0], max_lead_s=5.0)
    ahead = Encoder(1, 1, signing_key=KEY, clock=lambda: now[0] + 365 * 86400)
    genuine = Encoder(1, 1, signing_key=KEY, clock=lambda: now[0])
    judge = lambda v, raw: v.check(raw, raw[5], raw[6], 76, True)  # noqa: E731
    assert judge(bounded, ahead.encode(_arm())) is Verdict.FUTURE
    assert judge(bounded, genuine.encode(_arm())) is Verdict.SIGNED
    assert bounded.counts["future"] == 1
    slight = Encoder(1, 1, signing_key=KEY, clock=lambda: now[0] + 4.0)
    assert judge(bounded, slight.encode(_arm())) is Verdict.SIGNED  # inside the documented lead

    unbounded = SignatureVerifier(KEY, clock=lambda: now[0])
    assert judge(unbounded, ahead.encode(_arm())) is Verdict.SIGNED
    assert judge(unbounded, genuine.encode(_arm())) is Verdict.SIGNED  # not locked out
    unbounded.forget(1)
    assert unbounded.streams == {}
    assert judge(unbounded, genuine.encode(_arm())) is Verdict.SIGNED


def _judge(v: SignatureVerifier, raw: bytes) -> Verdict:
    return v.check(raw, raw[5], raw[6], int.from_bytes(raw[7:10], "little"), True)


def test_a_key_holder_dating_a_frame_every_9_5_s_by_9_9_s_ahead_costs_the_genuine_sender_nothing():
    """The issue's lock-out: with max_lead_s = 10, today's verifier let one frame dated +9.9 s
    refuse the genuine sender for 9.9 s of every 9.5 s. Now the stream moves only to the clock."""
    now = [1_800_000_000.0]
    v = SignatureVerifier(KEY, clock=lambda: now[0], max_lead_s=10.0)
    genuine = Encoder(1, 1, signing_key=KEY, clock=lambda: now[0])
    holder = Encoder(1, 1, signing_key=KEY, clock=lambda: now[0] + 9.9)
    sent = taken = forged = 0
    for k in range(1, 5 * 120 + 1):  # 120 s at 5 frames/s, each judged as it lands
        now[0] += 0.1
        if k % 95 == 0:  # every 9.5 s, between two genuine frames
            forged += _judge(v, holder.encode(_arm())) is Verdict.SIGNED
            lead_s = ticks_to_unix(v.streams[(0, 1, 1)]) - now[0]
            assert abs(lead_s) < 1e-3  # the stream sits at the clock, not 9.9 s ahead
        now[0] += 0.1
        sent += 1
        taken += _judge(v, genuine.encode(_arm())) is Verdict.SIGNED
    assert forged == 6 and taken == sent == 600


def test_frames_dated_ahead_are_still_replays_when_captured() -> None:
    now = [1_800_000_000.0]
    v = SignatureVerifier(KEY, clock=lambda: now[0], max_lead_s=10.0)
    ahead = Encoder(1, 1, signing_key=KEY, clock=lambda: now[0] + 3.0)  # a sender whose clock leads
    frames = [ahead.encode(_arm()) for _ in range(3)]
    assert [_judge(v, f) for f in frames] == [Verdict.SIGNED] * 3
    assert [_judge(v, f) for f in frames] == [Verdict.REPLAY] * 3  # at once
    now[0] += 5.0
    assert _judge(v, ahead.encode(_arm())) is Verdict.SIGNED  # the stream passed them
    assert [_judge(v, f) for f in frames] == [Verdict.REPLAY] * 3  # and later
    assert v._ahead[(0, 1, 1)] and len(v._ahead[(0, 1, 1)]) == 1  # only the last, still ahead


def test_a_stream_remembers_a_bounded_number_of_frames_ahead() -> None:
    from dialect.signing import MAX_AHEAD_FRAMES

    now = [1_800_000_000.0]
    v = SignatureVerifier(KEY, clock=lambda: now[0], max_lead_s=10.0)
    flood = Encoder(1, 1, signing_key=KEY, clock=lambda: now[0] + 5.0)
    verdicts = [_judge(v, flood.encode(_arm())) for _ in range(MAX_AHEAD_FRAMES + 10)]
    assert (
        verdicts.count(Verdict.SIGNED) == MAX_AHEAD_FRAMES and verdicts.count(Verdict.FUTURE) == 10
    )
    assert v.counts["future"] == 10
    genuine = Encoder(1, 1, signing_key=KEY, clock=lambda: now[0])
    now[0] += 0.1
    assert _judge(v, genuine.encode(_arm())) is Verdict.SIGNED  # the flood locked nobody out


def test_msgid_keys_sign_only_their_messages() -> None:
    v = SignatureVerifier(OTHER, msgid_keys={mav.MAVLINK_MSG_ID_HEARTBEAT: KEY})
    fleet = Encoder(255, 190, signing_key=KEY, clock=_fixed_clock(SIGNING_EPOCH_UNIX_S + 50.0))
    hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    assert _judge(v, fleet.encode(hb)) is Verdict.SIGNED
    assert _judge(v, fleet.encode(_arm())) is Verdict.BAD_SIGNATURE  # a command needs the own key
    assert _judge(v, Encoder(255, 190, signing_key=OTHER).encode(_arm())) is Verdict.SIGNED
    assert v.accepted_by_key == {KEY: 1, OTHER: 1}


def test_rekey_keeps_the_streams_and_counts_per_key() -> None:
    now = [1_800_000_000.0]
    v = SignatureVerifier(KEY, clock=lambda: now[0])
    old = Encoder(1, 1, signing_key=KEY, clock=lambda: now[0])
    captured = old.encode(_arm())
    assert _judge(v, captured) is Verdict.SIGNED
    v.rekey([OTHER, KEY])  # the overlap of a rotation: the new key and the previous one
    assert _judge(v, captured) is Verdict.REPLAY  # still refused: the stream was kept
    now[0] += 0.1
    new = Encoder(1, 1, signing_key=OTHER, clock=lambda: now[0])
    assert _judge(v, new.encode(_arm())) is Verdict.SIGNED
    assert v.accepted_by_key == {KEY: 1, OTHER: 1}
    v.rekey(OTHER)  # retired
    now[0] += 0.1
    assert _judge(v, old.encode(_arm())) is Verdict.BAD_SIGNATURE
    assert v.accepted_by_key == {OTHER: 1}
    with pytest.raises(SigningKeyError, match="no key"):
        v.rekey([])
    assert v.keys_for(1) == (OTHER,)  # a failed rekey keeps the keys
