"""Who may do what on the bus: Zenoh logins and the access control that gives each account its role.

Three roles, by account name (zenoh ``usrpwd`` login): the GCS, operators and readers.
:func:`access_control` writes zenoh's ``access_control`` section for them (deny by default,
rules only allow) and :func:`auth_settings` the login settings of one session;
:class:`gcs.bus.BusConfig` calls both with its fields. Passwords come from files, never
from the command line.
"""

from __future__ import annotations

import json
import os
import stat
from collections.abc import Iterable
from pathlib import Path

from .errors import BusConfigError
from .keys import command_keys, data_keys, fleet_prefix, gcs_key

#: The messages zenoh's access control knows (zenoh 1.x ``access_control/rules/messages``).
ACL_MESSAGES = (
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
)
#: The GCS's own Zenoh account, when the configuration names none.
GCS_USER = "oceano-gcs"


def check_private(path: str, what: str) -> None:
    """Refuse a secret file (passwords, a private key) that group or others may read or write.

    As :func:`dialect.signing.load_key` does for MAVLink keys: the message names ``what`` (the
    setting), the file and its mode, and the fix. On systems without POSIX modes nothing is checked.
    """
    try:
        mode = Path(path).stat().st_mode
    except OSError as exc:
        raise BusConfigError(f"{what} {path!r}: {exc.strerror or exc}") from exc
    if os.name == "posix" and mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise BusConfigError(
            f"{what} {path!r}: mode {stat.S_IMODE(mode):04o}, others may read it; "
            f"a file of secrets must be 0600 (chmod 600 {Path(path).name})"
        )


def read_users_file(path: str) -> dict[str, str]:
    """``user:password`` lines (zenoh's dictionary format); errors name the file and line.

    A file that group or others may read is refused (:func:`check_private`).
    """
    users: dict[str, str] = {}
    check_private(path, "users_file")
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as exc:
        raise BusConfigError(f"users_file={path!r}: {exc.strerror or exc}") from exc
    for n, line in enumerate(lines, 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        user, sep, password = line.strip().partition(":")
        if not sep or not user or not password:
            raise BusConfigError(f"{path}:{n}: expected user:password")
        users[user] = password
    return users


def read_credentials(user: str, password_file: str | None) -> tuple[str, str]:
    """``(user, password)`` with the password read from a file (never from the command line).

    A password file that group or others may read is refused (:func:`check_private`).
    """
    if password_file is None:
        raise BusConfigError(f"user {user!r}: needs a password file")
    check_private(password_file, "password file")
    try:
        password = Path(password_file).read_text().strip()
    except OSError as exc:
        raise BusConfigError(f"password file {password_file!r}: {exc.strerror or exc}") from exc
    if not password:
        raise BusConfigError(f"password file {password_file!r} is empty")
    return user, password


def access_control(
    fleet: str, users: Iterable[str], operators: tuple[str, ...], gcs_accounts: tuple[str, ...]
) -> dict:
    """The zenoh ``access_control`` section that gives every account of the fleet its role.

    - the GCS (``gcs_accounts``): everything on ``oceano/<fleet>/**``, both ways: it puts
      ``vessel/**`` and ``survey/**``, declares the queryables (``command``, the latest
      values) and the liveliness tokens, and gets the queries for them;
    - operators (``operators``): what a reader may, and queries on ``command``;
    - readers (every other account of ``users``, e.g. a console's): subscribe and
      liveliness-subscribe on the fleet, query and liveliness-query its ``vessel/**`` and
      ``survey/**`` keys, see the GCS processes' ``gcs/*/alive`` and ``gcs/*/owns/**`` tokens
      (who owns which network); nothing else. Operators' commands may also go to each GCS's
      own ``gcs/<name>/command``.

    The permission is *deny* by default and rules only allow, so what is not listed here (a
    reader's put, queryable, reply or token; a query on another fleet or on the admin space)
    is dropped by the router where the session connects. ``ingress`` is what the account
    sends; ``egress`` is what the router sends it: readers are sent the puts, the replies to
    their queries, the tokens and the queryables' declarations (a querier's matching status
    needs them), never a query. The router's own session (the GCS when it is the embedded
    router) does not pass through a transport, so no rule applies to it; when the GCS
    connects to a ``zenohd`` mesh instead, this section belongs in the config of the
    ``zenohd`` it connects to.
    """
    everything = [f"{fleet_prefix(fleet)}/**"]
    data = list(data_keys(fleet))
    # each GCS's own command key (several GCS on one mesh), and every GCS's tokens for readers
    commands = list(command_keys(fleet)) + [
        gcs_key(fleet, "*", "command"),
        gcs_key(fleet, "*", "command/**"),
    ]
    presence = [gcs_key(fleet, "*", "alive"), gcs_key(fleet, "*", "owns/**")]
    readers = [u for u in users if u not in operators and u not in gcs_accounts]
    rules = [
        {
            "id": "gcs",
            "permission": "allow",
            "flows": ["ingress", "egress"],
            "messages": list(ACL_MESSAGES),
            "key_exprs": everything,
        },
        {
            "id": "subscribe",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
            "key_exprs": everything,
        },
        {
            "id": "get",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["query"],
            "key_exprs": data,
        },
        {
            "id": "receive",
            "permission": "allow",
            "flows": ["egress"],
            "messages": ["put", "reply", "liveliness_token", "declare_queryable"],
            "key_exprs": data + presence,
        },
        {
            "id": "command",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["query"],
            "key_exprs": commands,
        },
        {
            "id": "command-reply",
            "permission": "allow",
            "flows": ["egress"],
            "messages": ["reply", "declare_queryable"],
            "key_exprs": commands,
        },
    ]
    # zenoh refuses a subject without any name; no account of a users file can be
    # called ":nobody" (its name ends at the first colon), so an empty role stays empty.
    subjects = [
        {"id": "gcs", "usernames": list(gcs_accounts)},
        {"id": "operators", "usernames": list(operators) or [":nobody"]},
        {"id": "readers", "usernames": readers or [":nobody"]},
    ]
    policies = [
        {"rules": ["gcs"], "subjects": ["gcs"]},
        {
            "rules": ["subscribe", "get", "receive", "command", "command-reply"],
            "subjects": ["operators"],
        },
        {"rules": ["subscribe", "get", "receive"], "subjects": ["readers"]},
    ]
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def auth_settings(
    credentials: tuple[str, str] | None, users_file: str | None, router_user: str, acl: dict | None
) -> list[tuple[str, str]]:
    """Zenoh's user/password authentication and, on the GCS, its access control ``acl``.

    With ``users_file`` every session must log in (zenoh refuses the others at the
    transport), and ``acl`` gives each account its role. A router without ``credentials``
    logs in to other routers as ``router_user`` with a random password (zenoh needs one;
    nobody else can learn it). Returns ``(key, json5_value)`` settings.
    """
    out: list[tuple[str, str]] = []
    usrpwd: dict[str, str] = {}
    if credentials is not None:
        usrpwd.update(user=credentials[0], password=credentials[1])
    if users_file is not None:
        usrpwd["dictionary_file"] = str(Path(users_file).resolve())
        if "user" not in usrpwd:  # a router authenticates itself to other routers too
            usrpwd.update(user=router_user, password=os.urandom(16).hex())
        if acl is not None:
            out.append(("access_control", json.dumps(acl)))
    if usrpwd:
        out.append(("transport/auth/usrpwd", json.dumps(usrpwd)))
    return out
