"""Generate the MAVLink code of the oceano dialect with pymavlink's mavgen.

The Python module ``dialect/_generated/oceano.py`` is committed and never edited by hand;
regenerate it after changing ``dialect/oceano.xml`` with::

    python -m dialect.generate

A test regenerates it into a temporary folder and checks the bytes are identical. C headers
for the boats' firmware come from the same XML::

    python -m dialect.generate --c OUTDIR

The XML of ``common.xml`` and the files it includes are vendored next to ``oceano.xml`` (the
copies pymavlink 2.4.50 ships), so the generated code does not change with the installed
pymavlink's own message definitions.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
from pathlib import Path

DIALECT_DIR = Path(__file__).resolve().parent
XML_PATH = DIALECT_DIR / "oceano.xml"
PYTHON_OUT = DIALECT_DIR / "_generated" / "oceano.py"


def _mavgen(output: Path, language: str) -> str:
    """Run mavgen on ``oceano.xml``; return what it printed (it talks a lot)."""
    from pymavlink.generator import mavgen

    opts = mavgen.Opts(str(output), wire_protocol="2.0", language=language, validate=True)
    log = io.StringIO()
    with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
        ok = mavgen.mavgen(opts, [str(XML_PATH)])
    if not ok:
        raise RuntimeError(f"mavgen failed for {XML_PATH.name}:\n{log.getvalue()}")
    return log.getvalue()


def generate_python(output: Path = PYTHON_OUT) -> Path:
    """Write the Python module for the dialect to ``output`` and return its path."""
    output.parent.mkdir(parents=True, exist_ok=True)
    _mavgen(output, "Python3")
    return output


def generate_c(outdir: Path) -> Path:
    """Write the C headers (``outdir/oceano/oceano.h`` and the protocol headers)."""
    outdir.mkdir(parents=True, exist_ok=True)
    _mavgen(outdir, "C")
    return outdir


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m dialect.generate", description=__doc__.split("\n")[0]
    )
    parser.add_argument(
        "--c", metavar="OUTDIR", type=Path, help="write C headers to OUTDIR instead"
    )
    args = parser.parse_args(argv)
    if args.c is not None:
        print(generate_c(args.c))
    else:
        print(generate_python())
    return 0


if __name__ == "__main__":
    sys.exit(main())
