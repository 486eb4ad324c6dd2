"""MicroPython check of protocol.wire.p2os against vectors built on CPython.

Usage: micropython tests/mpy/check_p2os.py vectors.json  (prints `OK <n>` last; raises on the
first mismatch).  Bytes travel through JSON as {"$bytes": "<hex>"}; packets as hex strings.
"""

import json
import sys
from binascii import hexlify, unhexlify

from protocol.wire import p2os, p2os_tools
from protocol.wire.errors import P2OSError


def unjson(v):
    if isinstance(v, dict):
        if "$bytes" in v:
            return unhexlify(v["$bytes"])
        out = {}
        for k in v:
            out[k] = unjson(v[k])
        return out
    if isinstance(v, list):
        return [unjson(x) for x in v]
    return v


def hexs(b):
    return hexlify(b).decode()


def fail(i, what, got, want):
    raise AssertionError(f"vector {i}: {what}: got {got!r}, want {want!r}")


def check_decoded(i, d, want):
    if d.name != want["name"]:
        fail(i, "name", d.name, want["name"])
    fields = unjson(want["fields"])
    if d.fields != fields:
        fail(i, "fields of " + d.name, d.fields, fields)
    if hexs(d.raw) != want["raw"]:
        fail(i, "raw of " + d.name, hexs(d.raw), want["raw"])


def build(spec):
    # (the calls the robot gateway never makes, VEL2 and the like, are in p2os_tools)
    fn = getattr(p2os_tools if hasattr(p2os_tools, spec[0]) else p2os, spec[0])
    return fn(*unjson(spec[1:]))


def check(i, v):
    kind = v["kind"]
    if kind == "packet":
        raw = unhexlify(v["raw"])
        if "build" in v:
            got = build(v["build"])
            if hexs(got) != v["raw"]:
                fail(i, "encode " + v["build"][0], hexs(got), v["raw"])
        check_decoded(i, p2os_tools.decode_packet(raw, v["direction"]), v)
    elif kind == "checksum":
        got = p2os.checksum(unhexlify(v["data"]))
        if got != v["value"]:
            fail(i, "checksum", got, v["value"])
    elif kind == "stream":
        dec = p2os.P2OSDecoder(v["direction"])
        out = []
        for chunk in v["chunks"]:
            out.extend(dec.feed(unhexlify(chunk)))
        out.extend(dec.flush())
        if len(out) != len(v["decoded"]):
            fail(i, "stream packet count", len(out), len(v["decoded"]))
        for k in range(len(out)):  # (MicroPython's zip has no strict=)
            check_decoded(i, out[k], v["decoded"][k])
        if dec.stats.as_dict() != v["stats"]:
            fail(i, "stream stats", dec.stats.as_dict(), v["stats"])
    elif kind == "error":
        try:
            if "build" in v:
                build(v["build"])
            else:
                p2os_tools.decode_packet(unhexlify(v["raw"]), v["direction"])
        except P2OSError as e:
            if v["contains"] not in str(e):
                fail(i, "error message", str(e), v["contains"])
        else:
            fail(i, "error", "no P2OSError", v["contains"])
    else:
        raise AssertionError(f"vector {i}: unknown kind {kind!r}")


def main():
    with open(sys.argv[1]) as f:
        vectors = json.load(f)
    for i, v in enumerate(vectors):
        check(i, v)
    print(f"OK {len(vectors)}")


main()
