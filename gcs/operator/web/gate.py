"""The web console's door on the HTTP side: every request's Host and Origin, the login routes, the
headers.

:class:`Gate` puts :class:`gcs.operator.web.guard.Door`'s policy on an aiohttp application: a
middleware refuses a request whose ``Host`` is not allowed (421) or whose ``Origin`` is not this
server (403), for every route; every response carries a Content-Security-Policy (own scripts, styles
and sockets only, ``frame-ancestors 'none'``), ``X-Frame-Options: DENY``, ``nosniff``,
``Referrer-Policy: same-origin`` (the token of a login URL never leaves for another site in a
Referer; ``no-referrer`` would make browsers send ``Origin: null`` with the page's own login form,
which the CSRF check must refuse) and ``Cache-Control: no-store``. ``GET /?token=...`` and
``POST /login`` (the token, or a user and password; the form's ``Origin`` must be this server: a
cross-site form cannot log a browser in) set the session cookie (HttpOnly, SameSite=Strict, named by
port so two consoles on one host keep theirs) and redirect to the clean URL. A script may instead
send the token with each request (``Authorization: Bearer``, or ``?token=``). Every refusal is
counted in the server's stats.
"""

from __future__ import annotations

import html
from collections import Counter
from collections.abc import Callable

from aiohttp import web

from .guard import Door, LoginThrottled, Session

#: Most bytes of a request body (the login form is all that has one).
MAX_BODY_BYTES = 4 * 1024
_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
    "connect-src 'self'{ws}; frame-ancestors 'none'; base-uri 'none'; form-action 'self'; "
    "object-src 'none'"
)
_MESSAGE = "<!--message-->"


class Gate:
    """Host and Origin checks, security headers and logins for one
    :class:`gcs.operator.web.server.WebServer`.

    Parameters
    ----------
    door : Door
        The policy (its ``hosts`` are filled in once the server knows its port).
    counts : Counter
        The server's stats, where every refusal is counted.
    login_page : callable
        Returns the login page's HTML (with a ``<!--message-->`` marker).
    on_logout : callable
        Called with a session's cookie id when it logs out (the server closes its sockets).
    """

    def __init__(
        self,
        door: Door,
        counts: Counter,
        login_page: Callable[[], bytes],
        on_logout: Callable[[str], None] = lambda sid: None,
    ) -> None:
        self.door = door
        self.counts = counts
        self.login_page = login_page
        self.on_logout = on_logout
        self.cookie = "oceano_session"

    def install(self, app: web.Application) -> None:
        app.middlewares.append(self._middleware)
        app.on_response_prepare.append(self._headers)
        app.add_routes(
            [
                web.get("/login", self._login_form),
                web.post("/login", self._login),
                web.post("/logout", self._logout),
            ]
        )

    def bound(self, port: int) -> None:
        """The server listens on ``port``: its cookie's name (cookies are per host, not per
        port)."""
        self.cookie = f"oceano_session_{port}"

    # ------------------------------------------------------------------ every request
    @web.middleware
    async def _middleware(self, request: web.Request, handler) -> web.StreamResponse:
        if not self.door.host_ok(request.headers.get("Host")):
            self.counts["refused_host"] += 1
            raise web.HTTPMisdirectedRequest(
                text="this server does not answer to that Host (see --allow-host)"
            )
        origin = request.headers.get("Origin")
        if origin is not None and not self.door.origin_ok(origin):
            self.counts["refused_origin"] += 1
            raise web.HTTPForbidden(
                text=f"a request from origin {origin[:100]!r} refused: not this server's page"
            )
        return await handler(request)

    async def _headers(self, request: web.Request, response: web.StreamResponse) -> None:
        host = request.headers.get("Host", "")
        ws = f" ws://{host} wss://{host}" if self.door.host_ok(host) else ""
        response.headers["Content-Security-Policy"] = _CSP.format(ws=ws)
        response.headers["X-Frame-Options"] = "DENY"
        response.headers["X-Content-Type-Options"] = "nosniff"
        response.headers["Referrer-Policy"] = "same-origin"
        response.headers["Cache-Control"] = "no-store"

    # ------------------------------------------------------------------ who asks
    def principal(self, request: web.Request) -> Session | None:
        """The request's login: its session cookie, or the token it carries (a login attempt: a
        wrong one is counted and throttled). Raises HTTP 429 while its address must wait, 401 for a
        wrong
        token."""
        session = self.door.session(request.cookies.get(self.cookie))
        if session is not None:
            return session
        auth = request.headers.get("Authorization", "")
        token = auth[7:] if auth.startswith("Bearer ") else request.query.get("token")
        if token is None:
            return None
        found = self._attempt(request, token=token)
        if found is None:
            raise web.HTTPUnauthorized(text="wrong token")
        return found

    def refuse_no_login(self) -> None:
        """Raises HTTP 401 for a request that needs a login and has none (counted)."""
        self.counts["refused_no_login"] += 1
        raise web.HTTPUnauthorized(text="log in first (the console's token, or an account)")

    def _attempt(self, request: web.Request, **secret: str) -> Session | None:
        address = request.remote or "?"
        try:
            session = self.door.login(address, **secret)
        except LoginThrottled as wait:
            self.counts["refused_throttled"] += 1
            raise web.HTTPTooManyRequests(
                text=f"too many failed logins from this address: try again in "
                f"{wait.retry_after_s:.0f} s",
                headers={"Retry-After": str(int(wait.retry_after_s) + 1)},
            ) from None
        self.counts["logins" if session is not None else "login_failed"] += 1
        return session

    def page(self, message: str = "", status: int = 200) -> web.Response:
        """The login form (what a browser without a login gets instead of the console)."""
        body = self.login_page().replace(
            _MESSAGE.encode(),
            f'<p class="error">{html.escape(message)}</p>'.encode() if message else b"",
        )
        return web.Response(body=body, status=status, content_type="text/html", charset="utf-8")

    def token_login(self, request: web.Request) -> web.StreamResponse:
        """``GET /?token=``: a session cookie and a redirect to ``/`` for the right token; the form
        otherwise."""
        session = self._attempt(request, token=request.query["token"])
        if session is None:
            return self.page("That token is not this server's.", 401)
        return self._enter(request, session)

    def _enter(self, request: web.Request, session: Session) -> web.StreamResponse:
        redirect = web.HTTPSeeOther("/")
        redirect.set_cookie(
            self.cookie,
            self.door.open_session(session),
            max_age=int(self.door.session_ttl_s),
            path="/",
            httponly=True,
            samesite="Strict",
            secure=request.secure,
        )
        raise redirect

    # ------------------------------------------------------------------ login routes
    async def _login_form(self, request: web.Request) -> web.Response:
        return self.page("", 200)

    async def _login(self, request: web.Request) -> web.StreamResponse:
        # The middleware refused a foreign Origin; a form without one is no browser's (they all send
        # it).
        if request.headers.get("Origin") is None:
            self.counts["refused_csrf"] += 1
            raise web.HTTPForbidden(text="a login form must come from this server's page")
        if (request.content_length or 0) > MAX_BODY_BYTES:
            self.counts["refused_body"] += 1
            raise web.HTTPRequestEntityTooLarge(
                max_size=MAX_BODY_BYTES, actual_size=request.content_length
            )
        form = await request.post()
        token, user, password = (form.get(k) for k in ("token", "user", "password"))
        if isinstance(token, str) and token:
            session = self._attempt(request, token=token)
        elif isinstance(user, str) and isinstance(password, str) and user and password:
            session = self._attempt(request, user=user, password=password)
        else:
            return self.page("Give the token, or a user and password.", 400)
        if session is None:
            return self.page("Wrong token, or wrong user or password.", 401)
        return self._enter(request, session)

    async def _logout(self, request: web.Request) -> web.StreamResponse:
        if request.headers.get("Origin") is None:
            self.counts["refused_csrf"] += 1
            raise web.HTTPForbidden(text="a logout must come from this server's page")
        sid = request.cookies.get(self.cookie)
        if self.door.session(sid) is not None:
            self.door.end_session(sid)
            self.on_logout(sid)
        redirect = web.HTTPSeeOther("/login")
        redirect.del_cookie(self.cookie, path="/")
        raise redirect
