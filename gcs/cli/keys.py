"""``oceano keys``: create, inspect and rotate MAVLink 2 signing keys.

``oceano keys create FILE`` writes a new random 32-byte key as one line of 64 hex characters
into ``FILE`` with mode 0600 (only its owner may read it), refusing to overwrite an existing
file unless ``--force``. ``oceano keys show FILE`` prints the key's fingerprint (16 hex
characters of a domain-separated SHA-256 of the key, see :func:`dialect.signing.fingerprint`),
never the key itself, so two machines can compare keys over an open channel; and the previous
key's, while a rotation's overlap lasts. Give the same file to the GCS and the boats with
``--signing-key FILE`` (the fleet key) or as ``DIR/<vessel id>.key`` with ``--signing-key-dir``.

Rotation without stopping the fleet (the README's "Keys" section gives the whole procedure):
``oceano keys rotate FILE`` writes a new key to ``FILE`` and keeps the old one as ``FILE.prev``
(0600); copy both to the peers, then send SIGHUP to ``oceano sim`` / the boats, then to
``oceano gcs``: each verifies with both keys. ``oceano keys retire FILE`` deletes ``FILE.prev``;
after it, SIGHUP again and the old key is refused everywhere.
"""

from __future__ import annotations

import argparse

COMMAND = "keys"
HELP = "create, show, rotate or retire a MAVLink 2 signing key file (mode 0600)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="keys_action", required=True, metavar="ACTION")
    create = sub.add_parser("create", help="write a new random key to FILE (mode 0600)")
    create.add_argument("file", metavar="FILE")
    create.add_argument("--force", action="store_true", help="replace an existing file")
    show = sub.add_parser(
        "show",
        help="print the fingerprint of the key in FILE (never the key), "
        "and of FILE.prev while a rotation lasts",
    )
    show.add_argument("file", metavar="FILE")
    rotate = sub.add_parser(
        "rotate",
        help="new key in FILE, the old one kept as FILE.prev (then SIGHUP the boats, then the GCS)",
    )
    rotate.add_argument("file", metavar="FILE")
    retire = sub.add_parser(
        "retire", help="delete FILE.prev, the key a rotation replaced (then SIGHUP)"
    )
    retire.add_argument("file", metavar="FILE")


def run(args: argparse.Namespace) -> int:
    import sys

    from dialect.signing import (
        SigningKeyError,
        create_key_file,
        fingerprint,
        load_key_pair,
        previous_path,
        retire_key_file,
        rotate_key_file,
    )

    try:
        if args.keys_action == "create":
            key = create_key_file(args.file, force=args.force)
            print(f"{args.file}: new signing key {fingerprint(key)}")
        elif args.keys_action == "rotate":
            new, old = rotate_key_file(args.file)
            print(
                f"{args.file}: new signing key {fingerprint(new)}; previous {fingerprint(old)} "
                f"kept in {previous_path(args.file).name} until retired"
            )
        elif args.keys_action == "retire":
            old = retire_key_file(args.file)
            if old is None:
                print(f"{args.file}: no previous key to retire")
            else:
                print(f"{args.file}: previous key {fingerprint(old)} retired")
        else:
            key, prev = load_key_pair(args.file)
            print(
                f"{args.file}: {fingerprint(key)}"
                + (f" (previous {fingerprint(prev)})" if prev else "")
            )
    except SigningKeyError as exc:
        print(f"oceano keys: {exc}", file=sys.stderr)
        return 1
    return 0
