"""``oceano web``: the fleet on a map in browsers, served by one Zenoh client of the fleet's key space.

One module a role: :mod:`~gcs.web.outbox` (a browser's pending messages, coalesced and bounded),
:mod:`~gcs.web.feed` (watch events in, browser messages and alerts out; sans-IO),
:mod:`~gcs.web.basemap` (the mission's water polygon and waypoints), :mod:`~gcs.web.server`
(aiohttp: the page, the WebSockets, commands in), :mod:`~gcs.web.guard` (who may come in: hosts,
token, accounts, sessions, throttling; sans-IO), :mod:`~gcs.web.gate` (that policy on every HTTP
request, the login routes, the security headers), :mod:`~gcs.web.bridge` (the Zenoh session),
:mod:`~gcs.web.replay` (a recorded ``states.jsonl``) and :mod:`~gcs.web.run` (all of it on one
loop). The page (``static/``: HTML, CSS and plain JavaScript drawing SVG) ships in the package
and needs no network.
"""
