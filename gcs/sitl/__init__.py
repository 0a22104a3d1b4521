"""The SITL fleet's process shells and the whole-system harness, on the GCS side of the house.

The simulator's cores (:class:`simulator.fleet.SimFleet`, :class:`simulator.radio_relay.RelayCore`)
take links that are already open; the modules here open them with :mod:`gcs.link`:
:mod:`gcs.sitl.vehicle_io` runs the fleet over UDP or a serial port (``oceano sim``),
:mod:`gcs.sitl.relay` puts the radio model between two UDP sockets (``oceano link``), and
:mod:`gcs.sitl.harness` runs the GCS core, the boats and the radio in one process on one clock.
"""
