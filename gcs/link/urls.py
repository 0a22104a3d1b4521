"""Link URLs as pymavlink, MAVProxy and MAVSDK write them.

``udpin:HOST:PORT`` listens (answers whoever sent last), ``udpout:HOST:PORT`` sends to a fixed
peer, ``tcp:HOST:PORT`` connects to a TCP server (ArduPilot SITL's ``tcp:127.0.0.1:5760``),
``tcpin:HOST:PORT`` is a TCP server that one or more clients connect to, ``serial:DEVICE:BAUD``
opens a serial port, ``xbee:DEVICE:BAUD`` a serial port to an XBee in API mode 1 (``xbee2:`` in
API mode 2, escaped) that carries MAVLink in its API frames. MAVSDK's spellings
(``udpin://0.0.0.0:14540``, ``udp://:14540``, ``tcp://127.0.0.1:5760``,
``serial:///dev/ttyUSB0:57600``) are accepted too.
"""

from __future__ import annotations

from dataclasses import dataclass

from gcs.errors import LinkUrlError


@dataclass(frozen=True)
class LinkUrl:
    scheme: str  # "udpin" | "udpout" | "tcp" | "tcpin" | "serial" | "xbee" | "xbee2"
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    def __str__(self) -> str:
        if self.scheme in _DEVICES:
            return f"{self.scheme}:{self.device}:{self.baud}"
        return f"{self.scheme}:{self.host}:{self.port}"


#: Every form :func:`parse_url` accepts, for the messages that refuse a URL.
FORMS = (
    "udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, serial:DEVICE:BAUD, "
    "xbee:DEVICE:BAUD, xbee2:DEVICE:BAUD"
)
#: What each form is, for ``--help`` texts (one place, every command's words).
FORM_HELP = (
    "udpin:HOST:PORT (listen, answer whoever sent), udpout:HOST:PORT (send to a peer), "
    "tcp:HOST:PORT (connect to a server; retried with backoff until it is up), "
    "tcpin:HOST:PORT (a server), serial:DEVICE:BAUD (a serial radio, reopened when it returns), "
    "xbee:DEVICE:BAUD / xbee2:DEVICE:BAUD (an XBee in API mode 1 / 2)"
)
_DEVICES = ("serial", "xbee", "xbee2")
_LISTENING = ("udpin", "tcpin")  # port 0 allowed (the system picks one), host defaults to any


def parse_url(url: str) -> LinkUrl:
    """Parse a link URL; raises :class:`LinkUrlError` naming the accepted forms."""
    text = url.strip()
    scheme, sep, rest = text.partition(":")
    if not sep:
        raise LinkUrlError(f"link URL {url!r}: expected SCHEME:..., one of {FORMS}")
    rest = rest[2:] if rest.startswith("//") else rest
    scheme = {"udp": "udpin"}.get(scheme, scheme)
    if scheme in ("udpin", "udpout", "tcp", "tcpin"):
        host, sep, port_text = rest.rpartition(":")
        if not sep:
            raise LinkUrlError(f"link URL {url!r}: expected {scheme}:HOST:PORT")
        try:
            port = int(port_text)
        except ValueError:
            raise LinkUrlError(f"link URL {url!r}: port {port_text!r} is not a number") from None
        if not 0 <= port <= 65535 or (scheme not in _LISTENING and port == 0):
            raise LinkUrlError(
                f"link URL {url!r}: port {port} outside [{0 if scheme in _LISTENING else 1}, 65535]"
            )
        host = host.strip("[]") or ("0.0.0.0" if scheme in _LISTENING else "127.0.0.1")
        return LinkUrl(scheme, host=host, port=port)
    if scheme in _DEVICES:
        device, sep, baud_text = rest.rpartition(":")
        if not sep or not device:
            raise LinkUrlError(f"link URL {url!r}: expected {scheme}:DEVICE:BAUD")
        try:
            baud = int(baud_text)
        except ValueError:
            raise LinkUrlError(f"link URL {url!r}: baud {baud_text!r} is not a number") from None
        if baud <= 0:
            raise LinkUrlError(f"link URL {url!r}: baud {baud} must be positive")
        return LinkUrl(scheme, device=device, baud=baud)
    raise LinkUrlError(f"link URL {url!r}: unknown scheme {scheme!r}; expected one of {FORMS}")
