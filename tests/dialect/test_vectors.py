"""Python and C (mavgen's headers plus dialect/c/oceano_codec.h) pack the same bytes."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

import dialect as mav
from dialect import codec, generate
from dialect import telemetry_codec as tc
from dialect.messages import Telemetry, VesselSample
from dialect.stream import Encoder

VECTORS = json.loads((Path(__file__).resolve().parents[1] / "vectors" / "frames.json").read_text())
C_CODEC = Path(generate.__file__).resolve().parent / "c"

_C_TYPES = {
    "uint8_t",
    "int8_t",
    "uint16_t",
    "int16_t",
    "uint32_t",
    "int32_t",
    "uint64_t",
    "int64_t",
    "float",
    "double",
    "char",
}


def _python_frame(vec: dict) -> bytes:
    cls = mav.mavlink_map[getattr(mav, f"MAVLINK_MSG_ID_{vec['message']}")]
    args = [
        bytes(v) if isinstance(v, list) else v for v in (vec["fields"][f] for f in cls.fieldnames)
    ]
    enc = Encoder(vec["sysid"], vec["compid"])
    enc._mav.seq = vec["seq"]
    return enc.encode(cls(*args))


def test_python_packs_the_vectors() -> None:
    for vec in VECTORS["frames"]:
        assert _python_frame(vec).hex() == vec["hex"], vec["name"]
    for vec in VECTORS["states"]:
        values = [float("nan") if v is None else v for v in vec["values"]]
        counts = codec.quantize_sample(tuple(values), vec["valid"])
        assert codec.pack_state(counts, vec["valid"]).hex() == vec["hex"]
    for vec in VECTORS["telemetry"]:
        samples = tuple(
            VesselSample(t, *(float("nan") if v is None else v for v in row), valid=valid)
            for t, row, valid in zip(vec["times"], vec["values"], vec["valids"])
        )
        path = tuple(vec["path"][:3]) + (bool(vec["path"][3]),) if vec["path"] else None
        frame = Telemetry(
            samples,
            tc.Status(vec["mode"], vec["armed"], vec["failsafe"], path),
            tuple(vec["steps"]),
            vec["coarse"],
        )
        assert bytes(frame.to_mavlink().data).rstrip(b"\0").hex() == vec["hex"], vec["name"]


def _c_program() -> str:
    lines = [
        "#include <stdio.h>",
        '#include "oceano/mavlink.h"',
        '#include "oceano_codec.h"',
        "static void hex(const uint8_t *b, unsigned n) {"
        ' for (unsigned i = 0; i < n; i++) printf("%02x", b[i]);'
        ' printf("\\n"); }',
        "int main(void) {",
        "  mavlink_message_t msg; uint8_t buf[300]; uint16_t n;",
    ]
    for k, vec in enumerate(VECTORS["frames"]):
        cls = mav.mavlink_map[getattr(mav, f"MAVLINK_MSG_ID_{vec['message']}")]
        args = []
        for name, ctype in zip(cls.fieldnames, cls.fieldtypes):
            assert ctype in _C_TYPES
            value = vec["fields"][name]
            if isinstance(value, list):
                lines.append(
                    f"  static const {ctype} a{k}_{name}[{len(value)}] = "
                    f"{{{', '.join(map(str, value))}}};"
                )
                args.append(f"a{k}_{name}")
            else:
                args.append(f"({ctype}){value}" + ("u" if ctype.startswith("uint") else ""))
        lines.append(
            f"  mavlink_get_channel_status(MAVLINK_COMM_0)->current_tx_seq = {vec['seq']};"
        )
        lines.append(
            f"  mavlink_msg_{vec['message'].lower()}_pack_chan({vec['sysid']}, {vec['compid']}, "
            f"MAVLINK_COMM_0, &msg, {', '.join(args)});"
        )
        lines.append("  n = mavlink_msg_to_send_buffer(buf, &msg); hex(buf, n);")
    for vec in VECTORS["states"]:
        vals = ", ".join("0.0" if v is None else repr(float(v)) for v in vec["values"])
        lines.append(
            f"  {{ const double v[8] = {{{vals}}}; uint8_t s[16]; int bad = -1;"
            f" if (oceano_pack_state(v, {vec['valid']}, s, &bad) != OCEANO_OK)"
            f' {{ printf("range %d\\n", bad);'
            f" }} else hex(s, 16); }}"
        )
    for k, vec in enumerate(VECTORS["telemetry"]):
        lines += _c_telemetry(k, vec)
    lines += ["  return 0;", "}"]
    return "\n".join(lines)


def _c_telemetry(k: int, vec: dict) -> list[str]:
    """C lines that pack one OCEANO_TELEMETRY vector with oceano_pack_telemetry and print its
    data."""
    n = len(vec["times"])
    path = vec["path"] or [0, 0, 0, 0]
    rows = ", ".join(
        "{" + ", ".join("0.0" if v is None else repr(float(v)) for v in row) + "}"
        for row in vec["values"]
    )
    return [
        f"  {{ static const double v[{n}][8] = {{{rows}}};",
        f"    static const uint32_t t[{n}] = {{{', '.join(f'{x}u' for x in vec['times'])}}};",
        f"    static const uint8_t valid[{n}] = {{{', '.join(map(str, vec['valids']))}}};",
        f"    static const uint8_t steps[8] = {{{', '.join(map(str, vec['steps']))}}};",
        f"    oceano_status_t st = {{{vec['mode']}, {int(vec['armed'])}, {int(vec['failsafe'])}, "
        f"{int(vec['path'] is not None)}, {int(path[3])}, {path[0]}, {path[1]}, {path[2]}}};",
        "    uint8_t d[OCEANO_TELEMETRY_BYTES]; int bad = -1;",
        f"    int len = oceano_pack_telemetry(&st, {n}, t, v, valid, steps, "
        f"{int(vec['coarse'])}, d, &bad);",
        f'    if (len < 0) printf("error%d_{k}\\n", len); else hex(d, OCEANO_TELEMETRY_BYTES); }}',
    ]


def _strip(hex_data: str) -> str:
    """Hex of packed data without its trailing zero bytes (MAVLink 2 truncates them)."""
    return bytes.fromhex(hex_data).rstrip(b"\0").hex()


def test_c_headers_pack_the_same_bytes(tmp_path: Path) -> None:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.fail("no C compiler on PATH: the firmware vectors cannot be checked")
    generate.generate_c(tmp_path / "include")
    src = tmp_path / "vectors.c"
    src.write_text(_c_program())
    exe = tmp_path / "vectors"
    subprocess.run(
        [
            cc,
            "-std=c99",
            "-Wall",
            "-Werror",
            "-Wno-address-of-packed-member",
            "-I",
            str(tmp_path / "include"),
            "-I",
            str(C_CODEC),
            str(src),
            "-o",
            str(exe),
            "-lm",
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
    expected = [v["hex"] for v in VECTORS["frames"]] + [v["hex"] for v in VECTORS["states"]]
    telemetry = [v["hex"] for v in VECTORS["telemetry"]]
    assert out[: len(expected)] == expected
    assert [_strip(h) for h in out[len(expected) :]] == telemetry


def test_c_codec_refuses_out_of_range(tmp_path: Path) -> None:
    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc is not None
    src = tmp_path / "range.c"
    src.write_text(
        '#include <stdio.h>\n#include "oceano_codec.h"\nint main(void) { const double v[8] = '
        "{0, 0, 0, 20.48, 0, 0, 0, 0}; uint8_t s[16]; int bad = -1;\n"
        'int r = oceano_pack_state(v, 255, s, &bad); printf("%d %d\\n", r, bad); return 0; }\n'
    )
    exe = tmp_path / "range"
    subprocess.run(
        [cc, "-std=c99", "-I", str(C_CODEC), str(src), "-o", str(exe), "-lm"], check=True
    )
    assert subprocess.run(
        [str(exe)], check=True, capture_output=True, text=True
    ).stdout.split() == ["-1", "3"]
