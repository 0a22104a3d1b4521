"""``oceano web``: the fleet on a map in browsers, served by one Zenoh client of the fleet's key
space.

One module a role: :mod:`~gcs.operator.web.outbox` (a browser's pending messages, coalesced and
bounded), :mod:`~gcs.operator.web.feed` (watch events in, browser messages and alerts out; sans-IO),
:mod:`~gcs.operator.web.basemap` (the mission's water polygon and waypoints),
:mod:`~gcs.operator.web.geometry` (position ellipses, web-mercator tiles in the local frame),
:mod:`~gcs.operator.web.chart` (an operator's MBTiles or PMTiles chart, ``/chart/...``),
:mod:`~gcs.operator.web.server` (aiohttp: the page, the WebSockets, commands in),
:mod:`~gcs.operator.web.guard` (who may come in: hosts, token, accounts, sessions, throttling;
sans-IO), :mod:`~gcs.operator.web.gate` (that policy on every HTTP request, the login routes, the
security headers), :mod:`~gcs.operator.web.bridge` (the Zenoh session),
:mod:`~gcs.operator.web.replay` (a recorded ``states.jsonl``) and :mod:`~gcs.operator.web.run` (all
of it on one loop). The page (``static/``: HTML, CSS and plain JavaScript drawing SVG and canvas)
ships in the package and needs no network.
"""
