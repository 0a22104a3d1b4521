"""What a demo run is: the fleet, the link, the clock and what is recorded (one frozen record)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

#: The guard between slots in wall seconds: the sped-up processes' scheduling jitter, and more
#: (times the speed-up in simulated seconds: gcs.demo.run writes it to the GCS's config).
DEMO_GUARD_WALL_S = 0.004


@dataclass(frozen=True)
class DemoConfig:
    boats: int = 3
    loss: float = 0.05
    speed: float = 5.0
    duration_s: float = 900.0  # simulated seconds at most
    out: Path = Path("demo-out")
    summary_out: Path | None = None  # where summary.json goes; None: out/summary.json
    seed: int = 1
    consoles: int = 1  # recording consoles (JSON lines to files)
    table_console: bool = False  # a live table on this terminal
    late_console: bool = True  # one more console started late, asked once (latest state at once)
    zenoh_port: int = 7447
    web_port: int | None = (
        None  # oceano web on this port (a free one if taken); None: none (the CLI: 8080)
    )
    mavlink_out: bool = True
    mavlink_out_port: int | None = None  # where MAVLink out goes (udpout); None: a free port
    spacing_m: float = 2.0
    offsets_m: tuple[tuple[float, float], ...] = field(default=())
    # Stock ArduPilot boats (oceano sim --standard-only) driven through MAVSDK.
    standard_boats: int = 0
    # The Limfjord survey area shared by the boats, the last one dropped (gcs.demo.survey).
    survey: bool = False
    # The survey's area: a bundled name or a GeoJSON file (planner.survey_io: its area polygon and
    # the water it names), in the bundled mission's frame; the Limfjord area by default.
    area: str = "limfjord"
    # The sea floor under a survey's boats (oceano sim --seabed): a GeoTIFF, netCDF or XYZ file,
    # or None for the bundled synthetic Limfjord seabed; each boat carries a multibeam over it.
    seabed: str | None = None
    # Whether a survey's boats carry their multibeams (coverage then comes from the soundings'
    # compliant cells); False: a survey judged by the tracks with a constant swath, as before the
    # boats could sound (issue 18's survey).
    sonar: bool = True
    # A run longer than a mission (benchmarks/soak.py --demo): a boat that finished is assigned its
    # mission again (gcs.demo.reassign), so only duration_s ends the run; files as a season keeps
    # them.
    reassign: bool = False
    truth: bool = (
        True  # the boats keep their true track (truth.npz, the RMSE): it grows with the run
    )
    state_db: bool = False  # the GCS's state DB (gcs.db) beside the tlog
    tlog_rotate_mb: float = (
        0.0  # the tlog rotated at this size (files gcs-<UTC start>.tlog); 0: one gcs.tlog
    )

    @property
    def summary_path(self) -> Path:
        return self.out / "summary.json" if self.summary_out is None else self.summary_out

    @property
    def sysids(self) -> list[int]:
        return list(range(1, self.boats + self.standard_boats + 1))
