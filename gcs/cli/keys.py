"""``oceano keys``: create and inspect MAVLink 2 signing keys.

``oceano keys create FILE`` writes a new random 32-byte key as one line of 64 hex characters
into ``FILE`` with mode 0600 (only its owner may read it), refusing to overwrite an existing
file unless ``--force``. ``oceano keys show FILE`` prints the key's fingerprint (16 hex
characters of a domain-separated SHA-256 of the key, see :func:`dialect.signing.fingerprint`),
never the key itself, so two machines can compare keys over an open channel. Give the same
file to the GCS and the boats with ``--signing-key FILE``.
"""

from __future__ import annotations

import argparse

COMMAND = "keys"
HELP = "create a MAVLink 2 signing key file (mode 0600) or show a key's fingerprint"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="keys_action", required=True, metavar="ACTION")
    create = sub.add_parser("create", help="write a new random key to FILE (mode 0600)")
    create.add_argument("file", metavar="FILE")
    create.add_argument("--force", action="store_true", help="replace an existing file")
    show = sub.add_parser("show", help="print the fingerprint of the key in FILE (never the key)")
    show.add_argument("file", metavar="FILE")


def run(args: argparse.Namespace) -> int:
    import sys

    from dialect.signing import SigningKeyError, create_key_file, fingerprint, load_key

    try:
        if args.keys_action == "create":
            key = create_key_file(args.file, force=args.force)
            print(f"{args.file}: new signing key {fingerprint(key)}")
        else:
            print(f"{args.file}: {fingerprint(load_key(args.file))}")
    except SigningKeyError as exc:
        print(f"oceano keys: {exc}", file=sys.stderr)
        return 1
    return 0
