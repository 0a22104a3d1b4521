"""``oceano web``'s words: bad options and an unreachable router are refused with a line naming
them."""

from __future__ import annotations

import pytest

from gcs.cli import main
from tests.procs import free_tcp_port


@pytest.mark.parametrize(
    "args, words",
    [
        (["--listen", "8080"], "--listen '8080': expected HOST:PORT"),
        (["--listen", "127.0.0.1:99999"], "expected HOST:PORT"),
        (["--max-rate", "0"], "--max-rate, --replay-speed and --command-timeout must be > 0"),
        (
            ["--mission", "atlantis"],
            "no such mission file, and not a bundled mission (bundled: limfjord)",
        ),
        (["--connect", "nonsense"], "--connect"),
        (["--user", "viewer"], "needs a password file"),
        (
            ["--allow-host", "console.example:http"],
            "--allow-host 'console.example:http': expected NAME or NAME:PORT",
        ),
        (["--token-file", "no-such.token"], "--token-file 'no-such.token': No such file"),
        (["--accounts", "no-such.accounts"], "--accounts 'no-such.accounts': No such file"),
    ],
)
def test_bad_options_exit_2_naming_them(args: list[str], words: str, capsys) -> None:
    assert main(["web", *args]) == 2
    assert words in capsys.readouterr().err


def test_a_token_file_others_may_read_is_refused(tmp_path, capsys) -> None:
    token = tmp_path / "web.token"
    token.write_text("s" * 40 + "\n")
    token.chmod(0o644)
    assert main(["web", "--token-file", str(token), "--listen", "127.0.0.1:0"]) == 2
    assert (
        "--token-file 'web.token': mode 0644 lets others read it; chmod 600 it"
        in capsys.readouterr().err
    )


def test_a_missing_replay_file_exits_1_naming_it(tmp_path, capsys) -> None:
    assert main(["web", "--replay", str(tmp_path / "none.jsonl"), "--listen", "127.0.0.1:0"]) == 1
    assert "none.jsonl: No such file" in capsys.readouterr().err


def test_no_router_exits_1_saying_where_it_looked(capsys) -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    assert main(["web", "--connect", endpoint, "--wait", "0.5", "--listen", "127.0.0.1:0"]) == 1
    assert f"cannot connect to ['{endpoint}']" in capsys.readouterr().err


def test_listening_beyond_this_machine_warns_that_logins_cross_in_plain_http(
    tmp_path, capsys
) -> None:
    # The warning comes before anything opens; the router is not there, so it then exits 1.
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    assert main(["web", "--connect", endpoint, "--wait", "0.5", "--listen", "0.0.0.0:0"]) == 1
    assert (
        "logins and the token cross the network in plain HTTP; put TLS in front"
        in capsys.readouterr().err
    )
