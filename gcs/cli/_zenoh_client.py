"""Command-line options of a Zenoh client of the GCS (``oceano console``, ``oceano web``,
``oceano command``).

One definition of how a client names the GCS's router, the fleet, its login, its TLS files and its
zenoh configuration, and of the :class:`gcs.bus.BusConfig` those options make.
"""

from __future__ import annotations

import argparse

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


def add_client_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help=f"zenoh endpoint of the GCS or a router (repeatable; default {DEFAULT_ENDPOINT})",
    )
    parser.add_argument("--fleet", default="default", help="fleet name (default 'default')")
    parser.add_argument("--config", default=None, metavar="FILE", help="zenoh JSON5 config file")
    parser.add_argument(
        "--user",
        default=None,
        metavar="NAME",
        help="Zenoh account, when the GCS requires a login (consoles: a read-only account)",
    )
    parser.add_argument(
        "--password-file", default=None, metavar="FILE", help="file holding the account's password"
    )
    parser.add_argument(
        "--tls-ca",
        default=None,
        metavar="PEM",
        help="the CA that signed the GCS's certificate: connect to tls/HOST:PORT endpoints",
    )
    parser.add_argument(
        "--tls-cert",
        default=None,
        metavar="PEM",
        help="this console's certificate, for a GCS that asks for one (--tls-mtls)",
    )
    parser.add_argument(
        "--tls-key", default=None, metavar="PEM", help="the private key of --tls-cert (mode 0600)"
    )
    parser.add_argument(
        "--tls-mtls",
        action="store_true",
        help="mutual TLS: show --tls-cert to the GCS (which refuses a console without one)",
    )
    parser.add_argument(
        "--cfg",
        action="append",
        default=[],
        metavar="KEY:VALUE",
        help="zenoh config override, VALUE in JSON5 (repeatable), e.g. "
        "'transport/unicast/lowlatency:true'",
    )


def client_config(args: argparse.Namespace, connect_timeout_s: float):
    """The :class:`gcs.bus.BusConfig` of these options; raises :class:`gcs.bus.BusError`."""
    from gcs.bus import BusConfig, check_endpoint, read_credentials

    for endpoint in args.connect or ():
        check_endpoint(endpoint, "--connect")  # the message names the option, not the field
    credentials = read_credentials(args.user, args.password_file) if args.user else None
    return BusConfig.client(
        tuple(args.connect or (DEFAULT_ENDPOINT,)),
        fleet=args.fleet,
        credentials=credentials,
        connect_timeout_s=connect_timeout_s,
        overrides=tuple(args.cfg),
        config_file=args.config,
        tls_ca=args.tls_ca,
        tls_cert=args.tls_cert,
        tls_key=args.tls_key,
        tls_mtls=args.tls_mtls,
    )
