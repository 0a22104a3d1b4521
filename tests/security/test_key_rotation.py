"""Keys rotated while the fleet runs, in-process on the simulated clock (GCS core, two SITL
boats, the radio): boat 1 holds a key of its own, boat 2 only the fleet key, both sign their
telemetry. The GCS reloads first (new keys, previous ones kept), then the boats; later the
previous keys are retired, GCS first again. Not one frame is refused on either side at any
step (beyond what the same run without a rotation refuses: on the shared channel a boat hears
the other's telemetry and the GCS's beacon once per destination), the fleet's picture gets
exactly the states a run without a rotation gets, every frame
after the overlap is signed with a new key, and after the retirement the old keys are refused."""

from __future__ import annotations

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.core import CoreConfig, GcsCore
from gcs.sitl.harness import Harness
from planner import GeoOrigin
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams

ORIGIN = GeoOrigin(57.0525, 9.9270)
T0_UNIX = 1.8e9
FLEET, OWN1 = bytes(range(32)), bytes(range(40, 72))
NEW_FLEET, NEW1 = bytes(range(100, 132)), bytes(range(140, 172))


def _fleet() -> tuple[GcsCore, SimFleet, Harness]:
    sim = SimFleet(
        2,
        ORIGIN,
        seed=5,
        signing_key=FLEET,
        boat_keys={1: OWN1},
        sign_telemetry=True,
        utc_at_boot_s=T0_UNIX,
    )
    core = GcsCore(
        CoreConfig(origin=ORIGIN),
        signing_key=FLEET,
        vessel_keys={1: OWN1},
        wall=lambda: T0_UNIX + h.t_s,
    )
    h = Harness(core, sim, RadioChannel(RadioParams(), seed=5), dt_s=0.01, keep_states=False)
    return core, sim, h


def _refused(core: GcsCore, sim: SimFleet) -> dict:
    out = {f"gcs_{k}": n for k, n in core.refused.items() if n}
    for c in sim.cores:
        out.update(
            {
                f"boat{c.sysid}_{k}": c.stats[k]
                for k in (
                    "rejected_bad_signature",
                    "rejected_replay",
                    "rejected_future",
                    "rejected_unsigned",
                )
                if c.stats[k]
            }
        )
    return out


def test_keys_rotated_mid_run_lose_nothing_and_the_old_keys_are_refused_after_retire() -> None:
    quiet_core, quiet_sim, quiet = _fleet()
    quiet.run(60.0)
    baseline, noise = quiet.stats.states, _refused(quiet_core, quiet_sim)
    assert not any(k.startswith("gcs_") for k in noise)

    core, sim, h = _fleet()
    one, two = sim.cores
    h.run(20.0)
    assert sorted(core.vessels) == [1, 2] and h.stats.states > 0
    # Rotation: the GCS first (it verifies both; its uplink stays on the previous keys) ...
    core.rekey(NEW_FLEET, {1: NEW1}, FLEET, {1: OWN1})
    h.run(5.0)
    assert core.keys.summary(core.vessels)["on_previous_key"] == [1, 2]
    # ... then the boats: they verify both and sign their telemetry with the new key at once.
    one.rekey([NEW1, OWN1], [NEW_FLEET, FLEET])
    two.rekey([NEW_FLEET, FLEET])
    h.run(5.0)
    # Each boat's telemetry showed the new key: the GCS signs its uplink with it now.
    status = core.status(h.t_s)["keys"]
    assert status["on_previous_key"] == [] and status["previous_key_frames"] > 0
    # Retirement, GCS first again, then the boats.
    core.rekey(NEW_FLEET, {1: NEW1})
    h.run(5.0)
    one.rekey([NEW1], [NEW_FLEET])
    two.rekey([NEW_FLEET])
    h.run(25.0)
    assert _refused(core, sim) == noise, "a frame was refused during the rotation"
    assert h.stats.states == baseline, (h.stats.states, baseline)  # not one sample lost
    # After the overlap every frame went with a new key.
    gcs_verifier = core.parser("radio").verifier
    assert gcs_verifier.key_of == {1: NEW1, 2: NEW_FLEET}
    assert set(gcs_verifier.accepted_by_key) == {NEW1, NEW_FLEET}
    assert one.verifier.key_of[255] in (NEW1, NEW_FLEET) and two.verifier.key_of[255] == NEW_FLEET
    # The old keys are refused now, on both sides.
    old_telemetry = Encoder(1, 1, signing_key=OWN1, clock=lambda: T0_UNIX + h.t_s)
    core.receive(
        "radio",
        "spoofer",
        old_telemetry.encode(dm.split_batches(realistic_samples(5), 5)[0]),
        h.t_s,
    )
    assert core.refused["bad_signature"] == 1
    hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    old_gcs = Encoder(255, 190, signing_key=FLEET, clock=lambda: T0_UNIX + h.t_s)
    for c in sim.cores:
        c.receive(old_gcs.encode(hb), h.t_s)
    for c in sim.cores:
        assert (
            c.stats["rejected_bad_signature"]
            == noise.get(f"boat{c.sysid}_rejected_bad_signature", 0) + 1
        )


def test_the_gcs_reload_reads_the_rotated_files_and_a_bad_file_changes_nothing(tmp_path) -> None:
    import os

    import pytest

    from dialect.signing import create_key_file, fingerprint, retire_key_file, rotate_key_file
    from gcs.config import ConfigError
    from gcs.keyfiles import load_key_set, reload_keys

    fleet_file, boats = tmp_path / "fleet.key", tmp_path / "boats"
    boats.mkdir()
    fleet, own = create_key_file(fleet_file), create_key_file(boats / "1.key")
    ks = load_key_set(str(fleet_file), str(boats))
    core = GcsCore(CoreConfig(), signing_key=ks.fleet, vessel_keys=ks.vessels)
    core.add_link("radio")
    new_fleet, _ = rotate_key_file(fleet_file)
    new_own, _ = rotate_key_file(boats / "1.key")
    line = reload_keys(core, str(fleet_file), str(boats))
    assert "2 previous key(s) still verify" in line and fingerprint(new_fleet) in line
    held = core.status(0.0)["keys"]
    assert held["fleet"] == fingerprint(new_fleet) and held["previous_fleet"] == fingerprint(fleet)
    assert held["vessels"] == {"1": fingerprint(new_own)} and held["previous_vessels"] == {
        "1": fingerprint(own)
    }
    assert core.parser("radio").verifier.keys_for(1) == (
        new_own,
        own,
    )  # never the fleet key for vessel 1
    assert core.parser("radio").verifier.keys_for(2) == (new_fleet, fleet)
    os.chmod(fleet_file, 0o644)  # a file that cannot be used: refused, keys as they were
    with pytest.raises(ConfigError, match="0644"):
        reload_keys(core, str(fleet_file), str(boats))
    os.chmod(fleet_file, 0o600)
    assert core.parser("radio").verifier.keys_for(2) == (new_fleet, fleet)
    with pytest.raises(ConfigError, match="restart"):
        reload_keys(core, None, None)  # signing off needs a restart
    retire_key_file(fleet_file)
    retire_key_file(boats / "1.key")
    assert "0 previous key(s)" in reload_keys(core, str(fleet_file), str(boats))
    assert core.parser("radio").verifier.keys_for(1) == (new_own,)
    assert core.status(0.0)["keys"]["previous_fleet"] is None
