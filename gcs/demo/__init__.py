"""The demo: the GCS, a simulated fleet behind the radio link, and consoles, as real processes.

:mod:`~gcs.demo.run` starts and stops the processes (:func:`run_demo`), :mod:`~gcs.demo.analysis`
reads back what they wrote and makes the summary, :mod:`~gcs.demo.plots` draws it. The
names below are what the CLI, the tests and the benchmarks use.
"""

from .analysis import (
    load_paths,
    load_raw_gnss,
    load_standard_samples,
    load_states,
    load_truth,
    summarise,
)
from .config import DemoConfig
from .plots import plot_demo
from .procs import Processes
from .run import (
    BoatProgress,
    DemoError,
    DemoProgress,
    StopRequest,
    boat_offset,
    free_tcp_port,
    free_udp_port,
    run_demo,
)

__all__ = [
    "BoatProgress",
    "DemoConfig",
    "DemoError",
    "DemoProgress",
    "Processes",
    "StopRequest",
    "boat_offset",
    "free_tcp_port",
    "free_udp_port",
    "load_paths",
    "load_raw_gnss",
    "load_standard_samples",
    "load_states",
    "load_truth",
    "plot_demo",
    "run_demo",
    "summarise",
]
