"""The GCS as a MAVLink vehicle proxy: every fused vessel as an ArduPilot Rover boat for standard
tools.

:class:`ProxyCore` (:mod:`gcs.proxy.core`) is the sans-IO core, :class:`CoreFleet`
(:mod:`gcs.proxy.fleet`) its window on the GCS core, :class:`ProxyEndpoint`
(:mod:`gcs.proxy.shell`) the thin asyncio shell on a UDP (in or out) or TCP endpoint, and
:func:`~gcs.proxy.keys.proxy_signings` the operators' own key of each endpoint
(:class:`~gcs.proxy.signing.ProxySigning`: its verifier, and what unsigned clients may read).
:mod:`gcs.proxy.habits` keeps ArduPilot Rover's habits that stock clients rely on (HOLD at a
mission's end, DO_CHANGE_SPEED, PROTOCOL_VERSION); :mod:`gcs.proxy.params` the parameters.
"""

from .core import Datagram, ProxyCore, ProxyFleet, ProxyStats
from .fleet import CoreFleet
from .signing import ProxySigning
from .telemetry import VesselView

__all__ = [
    "CoreFleet",
    "Datagram",
    "ProxyCore",
    "ProxyFleet",
    "ProxySigning",
    "ProxyStats",
    "VesselView",
]
