"""Link I/O shared by every process shell: the URL grammar and the transports that open it.

:mod:`gcs.link.urls` parses ``udpin:``/``udpout:``/``tcp:``/``tcpin:``/``serial:``/``xbee:`` URLs
(pymavlink's, MAVProxy's and MAVSDK's spellings), the one parser of link URLs in the project;
:mod:`gcs.link.transports` opens them as thin asyncio transports (UDP, TCP, serial, XBee API
mode), which come back after a drop (TCP retried with backoff, a serial device reopened);
:mod:`gcs.link.xbee` is the XBee API codec's face; :mod:`gcs.link.pty` makes pty pairs (the
emulator's serial devices). The
sans-IO cores of the GCS and of the simulator never import this package (its face loads the
transports, and with them asyncio and sockets): a shell opens the link and hands the core bytes.
``tests/test_architecture.py`` keeps it so (the ``sans-io`` contract of ``pyproject.toml``, and
the package faces every import runs).
"""

from gcs.link.transports import (
    Link,
    SerialLink,
    TcpLink,
    TransportError,
    UdpLink,
    XBeeLink,
    is_datagram,
    open_link,
)
from gcs.link.urls import LinkUrl, LinkUrlError, parse_url

__all__ = [
    "Link",
    "LinkUrl",
    "LinkUrlError",
    "SerialLink",
    "TcpLink",
    "TransportError",
    "UdpLink",
    "XBeeLink",
    "is_datagram",
    "open_link",
    "parse_url",
]
