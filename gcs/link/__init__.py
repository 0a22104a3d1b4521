"""Link I/O shared by every process shell: the URL grammar and the transports that open it.

:mod:`gcs.link.urls` parses ``udpin:``/``udpout:``/``tcp:``/``tcpin:``/``serial:`` URLs
(pymavlink's, MAVProxy's and MAVSDK's spellings), the one parser of link URLs in the project;
:mod:`gcs.link.transports` opens them as thin asyncio transports (UDP, TCP and serial). The sans-IO cores of the GCS and of the simulator never
import these: a shell opens the link and hands the core bytes.
"""

from gcs.link.transports import (
    Link,
    SerialLink,
    TcpLink,
    TransportError,
    UdpLink,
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
    "is_datagram",
    "open_link",
    "parse_url",
]
