"""The SITL boat: dynamics, sensors, navigation, LQR and guidance, and the radio-link model.

Physics and radio live here as sans-IO code on simulated time; the MAVLink vehicle is
built on top of :class:`simulator.boat.Fleet` and :class:`simulator.radio.RadioChannel`.
"""
