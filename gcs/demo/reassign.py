"""The demo's operator for runs longer than a mission: a boat that finished is sent its mission
again.

A fleet's operator gives a boat a new mission when it is done; a day-long demo
(:attr:`gcs.demo.DemoConfig.reassign`, ``benchmarks/soak.py --demo``) does the same through the
GCS's command queryable (verb ``assign``: the bundled mission with the boat's offset, ``start``),
so the fleet keeps working until the run's duration and every part of the GCS a mission touches
(planning, the uplink, the mission protocol, the state DB's records) runs again and again.
"""

from __future__ import annotations

from collections.abc import Mapping


class Reassigner:
    """Sends ``assign`` for every boat whose latest state says its mission is finished.

    A boat is sent it once, then again only if its state still says finished ``retry_s``
    simulated seconds later (the command's reply or the new path was lost); a state that says
    not finished clears it.

    Parameters
    ----------
    endpoint : str
        The GCS's Zenoh endpoint (``tcp/127.0.0.1:7447``).
    fleet : str
    offsets_m : mapping of system id to (east, north) in m
        Each boat's shift of the mission, as the demo's GCS configuration gives it.
    mission : str
        A mission the GCS's ``assign`` knows (a bundled one's name).
    """

    def __init__(
        self,
        endpoint: str,
        fleet: str,
        offsets_m: Mapping[int, tuple[float, float]],
        mission: str = "limfjord",
        retry_s: float = 120.0,
        timeout_s: float = 5.0,
    ) -> None:
        self.endpoint, self.fleet, self.offsets_m = endpoint, fleet, dict(offsets_m)
        self.mission, self.retry_s, self.timeout_s = mission, retry_s, timeout_s
        self.assigned = 0  # commands the GCS accepted
        self.refused: list[str] = []  # the last few refusals and timeouts
        self._sent_at: dict[int, float] = {}  # system id -> simulated s of its last assign
        self._bus = None

    def poll(self, latest: Mapping[int, dict], sim_t_s: float) -> list[int]:
        """Assign again every finished boat of ``latest`` (system id -> its latest state) that is
        due; returns their system ids."""
        due = self.due(latest, sim_t_s)
        for sysid in due:
            self._send(sysid)
        return due

    def due(self, latest: Mapping[int, dict], sim_t_s: float) -> list[int]:
        """The boats of ``latest`` to assign again now (no I/O); they count as sent at
        ``sim_t_s``."""
        due = []
        for sysid, state in latest.items():
            if sysid not in self.offsets_m:
                continue
            if not (state.get("mission") or {}).get("finished"):
                self._sent_at.pop(sysid, None)
            elif sim_t_s - self._sent_at.get(sysid, -float("inf")) >= self.retry_s:
                due.append(sysid)
        for sysid in due:
            self._sent_at[sysid] = sim_t_s
        return due

    def _send(self, sysid: int) -> None:
        from gcs.bus import BusConfig, BusError, FleetBus, send_command

        if self._bus is None:
            self._bus = FleetBus(BusConfig.client((self.endpoint,), fleet=self.fleet)).open()
        east, north = self.offsets_m[sysid]
        payload = {
            "verb": "assign",
            "vessel": sysid,
            "mission": self.mission,
            "offset_m": [east, north],
            "start": True,
        }
        try:
            reply = send_command(self._bus, None, payload, self.timeout_s)
        except BusError as exc:
            reply = {"ok": False, "error": {"message": str(exc)}}
        if reply.get("ok"):
            self.assigned += 1
        else:
            self.refused = [*self.refused[-4:], f"boat {sysid}: {reply.get('error')}"]

    def close(self) -> None:
        if self._bus is not None:
            self._bus.close()
            self._bus = None
