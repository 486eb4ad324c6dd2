"""`python -m bench.readme [--write | --check]`: the README's figures, from bench/results.json.

A tagged figure is a number, an optional unit, and `<!--bench:section.name-->` right after it
(bench/results.py).  With `--write` (the default) every tagged number is rewritten from the
file, in the precision it is written with; with `--check` nothing is written and every
difference is listed (exit 1).  Thousands are grouped with a space, as the README writes them.

A figure a test measures and holds instead is tagged `<!--held:tests/test_x.py::name-->`: the
test file must hold a figure of that name with the `held` fixture (tests/conftest.py).

Every other number with a unit of measurement (ms, µs, s, %, ×, B, KB, MB, m, m/s, cm, px, °) the
README states must be a fact of the design, not a measurement (on SPEC below, each with why it
is one).  Any other is listed by `untagged()` (and `--check`): a figure nothing reproduces, to
be produced by a bench section, held by a test, or written out of the README.  Hertz, hours,
units written out and unitless ratios are not looked for.

After `make bench`: `python -m bench.readme --write` rewrites the tagged figures and lists what
a rewrite cannot mend (exit 1): a tag the file does not have, a held tag no test holds, an
untagged figure.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

from bench import results

README = results.ROOT / "README.md"
# The number starts a word (not "95" of "p95 184 ms"); a unit has no digits or brackets (not
# " (40" of "640×480 (40").
TAG = re.compile(
    r"(?<![\w.])(?P<num>-?\d{1,3}(?:[  ]\d{3})+(?:\.\d+)?|-?\d+(?:\.\d+)?)"
    r"(?P<unit>[^\S\n]?[^\s<\d()\[\],;|][^\s<\d()\[\],;|]*)?<!--bench:(?P<key>[\w.]+)-->"
)


HELD = re.compile(r"<!--held:(?P<file>[\w/.-]+)::(?P<name>[^>]+?)-->")
_NUM = r"\d+(?:[  ]\d{3})*(?:\.\d+)?"
UNIT = r"(?:ms|µs|us|s|frames/s|windows/s|kB/s|×|%|KB|kB|MB|B|m/s|cm|m|px|°)"
# A number (or range) with a unit, not inside a word or another number, and not tagged.
FIGURE = re.compile(
    rf"(?<![\w.,/=])(?P<fig>{_NUM}(?:\s?[–-]\s?{_NUM})?[^\S\n]?{UNIT})(?![\w/])"
    r"(?!<!--(?:bench|held):)"
)
CODE = re.compile(r"```.*?```|`[^`\n]*`|<!--.*?-->", re.S)

# Facts of the design or its data, not measurements: a value as written, and why it is one.  A
# value that is also a measurement somewhere is given with the words around it ("every 0.5 s"):
# an entry covers a figure where the README has the entry's words around it.
SPEC: dict[str, str] = {
    "3 cm by default": "[planning] tracking_allowance_m's default (host/gateway/settings.py)",
    "the 3 cm tracking allowance": "[planning] tracking_allowance_m's default",
    "the 3° that counts as moving": "demo/run.py's turn threshold for the base moving",
    "more than 6° off the heading": "the follower's START_ALIGN_RAD (host/robot/follower.py)",
    "6 % of the load": "the onset detector's edge branch: load-drop threshold (host/pose/onset.py)",
    "6 % of the bed's load": "the onset detector's edge branch: its load-drop threshold",
    "at most 0.6 s": "the onset's wait for a clear lean (host/pose/tracker.py)",
    "the other one within 0.6 s": "how long the onset's side stays open (host/pose/tracker.py)",
    "every 8 KB": "the MicroPython loop's GC_EVERY",
    "about 2.4 s at most": "PEER_QUIET_S (2 s) plus a handshake's retries (host/radio/session.py)",
    # protocol and links
    "200 ms": "the board link's last retransmission delay (25, 50, 100, 200 ms)",
    "100 ms": "the Pioneer's SIP period (P2OS)",
    "up to 2 s first": "the bootloader's wait",
    "the 2 s watchdog": "the Pioneer's watchdog",
    "its 2 s watchdog": "the Pioneer's watchdog",
    "within 2 s, never": "the live view's command deadline",
    "at most every 2 s": "the live view's roadmap period (ROADMAP_EVERY_S)",
    "2.5 s": "a radio command's default deadline",
    "8 ms": "the emulated radio channel's mean latency (configured)",
    "3 s": "command_max_age_s's default; the test's radio cut",
    # safety rules and mission settings
    "more than 0.4 s": "the radio-silence rule (radio_timeout_s's default)",
    "silence > 0.4 s": "the radio-silence rule (radio_timeout_s's default)",
    "at most 0.5 s": "radio_timeout_s's upper bound",
    "(0.4 s after": "the radio-silence rule (radio_timeout_s's default)",
    "the 0.4 s silence rule": "the radio-silence rule (radio_timeout_s's default)",
    "holds 0.5 s": "the issue's bound for the stop on a radio cut",
    "every 0.2 s": "HEARTBEAT's period (host/room/app.py HEARTBEAT_PERIOD_S)",
    "will be 0.5 s later": "the speed limit's look-ahead",
    "1 s": "the pose fix's age limit; a stale person; a recording chunk; [record] interval",
    "0.3 m/s": "the speed limit near the person, and the room's speed per path",
    "0.5 m/s": "the robot's own speed limit away from the person (config default)",
    "0.2 s": "the robot's pose report period; MQTT's minimum state interval; a test's bound",
    "5 s": "settle times and outages the tests and rules are made of",
    "30 s": "the maintained background's learning time (UpkeepConfig.absorb_s)",
    "90 s": "the maintained background's motion memory; the demo's length",
    "5 cm": "the planner's margin around the robot",
    "arrays below 4 MB from the heap": "voronoi.HEAP_MAX (keep_freed_pages' malloc setting)",
    "up to 64 MB of freed memory kept": "voronoi.KEEP_FREED (keep_freed_pages' malloc setting)",
    "15 %": "PathKeeper's shorter-path threshold",
    "50 ms": "the room loop's stall budget and its tick",
    "12 cm": "the IR touch's distance",
    "0.4 s": "the IR touch's dwell",
    "6 s": "the sit-up onset's cancel time",
    "20 s": "the enrolment's length",
    "600 s": "NIGHTSTAND_SOAK_S's default",
    "under 1 px rms": "what a good calibration's floor fit is",
    "to 1 px:": "the saved camera's reproduction check",
    "more than 5 % from": "the configured focal length's tolerance",
    "5 % wheel-scale drift": "the drift a test injects",
    "4°": "the tilt above which the focal length is checked",
    "10°": "the emulated camera's tilt",
    "30°": "PMD's raised-head threshold (the data's own labels)",
    "0–20°": "PMD's head-of-bed angles (the data's own labels)",
    "50–60°": "PMD's head-of-bed angles (the data's own labels)",
    "45–65°": "the emulator's one-knee-up flexion",
    "70–85°": "the emulator's earlier one-knee-up flexion",
    "256 KB": "an RP2350's SRAM, the target board heap",
    "390 px": "a phone's screen width the page is laid out for",
    "10 %": "a budget (recording's CPU); the radio loss a test injects",
    "20 %": "the radio loss the bench injects",
    "30 %": "the 1024x1024 random map's clutter",
    "3 ms": "the small-change goal",
    "20×": "the build goal",
    "1.0 s": "the sit-up onset's bar (median)",
    "1.5 s": "the sit-up onset's bar (p95), and the dispatch bar",
    "12 500 µs": "the time between two samples at 80 Hz",
    "150 ms": "the fix delay a test injects",
    "10 ms": "the build goal for a new map's first query",
    "to 2.5 ms": "the planning tests' bound on a map's median query CPU time (QUERY_CPU_MS)",
    # geometry of the room, the robot and the tests' set-ups
    "0.3 m": "the chair scenario's trigger; the keep-out margin; the bed's unlearnt band",
    "1 m": "the slow zone around the person",
    "0.5 m": "the speed ramp beyond the slow zone; the bench's box",
    "0.7 m": "the nightstand's top above the floor",
    "2.6 m": "the emulated camera's height",
    "1.3 m": "how high above the bed the keep-out zone reaches",
    "0.35 m": "the nightstand's radius and margin",
    "2.1 m": "the robot gateway test's path",
    "0.8 m": "where the robot gateway test reports the person",
    # the firmware's budgets (firmware/avr/Makefile)
    "8 192 B": "a budget",
    "14 336 B": "a budget",
    "4 096 B": "a budget",
    "512 B": "a budget",
    "768 B": "a budget",
    "256 B": "a budget",
    "15.2 KB": "StandardFirmataPlus's flash (its build)",
    "1.27 KB": "and its RAM",
}


def _clean(text: str) -> str:
    """The text with code (fenced, inline) and comments blanked, line for line; a tag keeps its
    opening `<!--bench:` / `<!--held:` (so that the figure before it is seen as tagged)."""

    def blank(m: re.Match) -> str:
        c = m.group(0)
        keep = next((k for k in ("<!--bench:", "<!--held:") if c.startswith(k)), "")
        return keep + re.sub(r"[^\n]", " ", c[len(keep) :])

    return CODE.sub(blank, text)


def stated(text: str) -> list[tuple[int, int, int, str]]:
    """Every number with a unit the README states and does not tag: (line, start, end, the
    figure as written with its spaces normalised)."""
    return [(text.count("\n", 0, m.start()) + 1, m.start(), m.end(), re.sub(r"\s+", " ", m["fig"]))
            for m in FIGURE.finditer(_clean(text))]  # fmt: skip


def _spans(text: str, entries: dict[str, str]) -> list[tuple[int, int]]:
    """Where each entry's words stand in the text (any whitespace between them)."""
    out = []
    for key in entries:
        rx = r"\s+".join(re.escape(w) for w in key.split())
        out += [m.span() for m in re.finditer(rx, text)]
    return out


def listed(text: str, entries: dict[str, str]) -> list[tuple[int, int, int, str]]:
    """The stated figures an entry of SPEC covers."""
    spans = _spans(_clean(text), entries)
    return [f for f in stated(text) if any(a <= f[1] and f[2] <= b for a, b in spans)]


def idle(text: str, entries: dict[str, str]) -> list[str]:
    """The entries that cover no figure the README states (a list must not outlive its use)."""
    clean, figs = _clean(text), stated(text)

    def covers(key: str) -> bool:
        return any(a <= f[1] and f[2] <= b for a, b in _spans(clean, {key: ""}) for f in figs)

    return [key for key in entries if not covers(key)]


def untagged(text: str) -> list[str]:
    """Every number with a unit that is neither tagged, held by a test, nor a fact on SPEC."""
    ok = set(listed(text, SPEC))
    return [f"README.md:{line}: {fig!r} is neither tagged to bench/results.json, held by a test, "
            "nor a design fact on bench/readme.py's SPEC"
            for line, a, b, fig in stated(text) if (line, a, b, fig) not in ok]  # fmt: skip


def held_names(source: str) -> list[re.Pattern]:
    """The names a test file holds figures by: each call `held("name", ...)`, and each
    `held(f"... {x} ...", ...)` as a pattern (what the placeholder stands for is any text).  The
    calls are read from the parsed code: a hold in a comment or a string holds nothing."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id == "held" and node.args):  # fmt: skip
            continue
        name = node.args[0]
        if isinstance(name, ast.Constant) and isinstance(name.value, str):
            parts = [name.value]
        elif isinstance(name, ast.JoinedStr):
            parts, text = [], ""
            for v in name.values:
                if isinstance(v, ast.Constant):
                    text += str(v.value)
                else:  # a placeholder ends a literal part
                    parts.append(text)
                    text = ""
            parts.append(text)
        else:
            continue  # a name held from a variable: no tag can name it
        out.append(re.compile(".+".join(re.escape(x) for x in parts) + r"\Z"))
    return out


def unheld(text: str, root: Path = results.ROOT) -> list[str]:
    """Every held tag whose test file does not hold a figure of that name."""
    out = []
    for m in HELD.finditer(text):
        line = text.count("\n", 0, m.start()) + 1
        f = root / m["file"]
        if not f.exists():
            out.append(f"README.md:{line}: {m['file']} does not exist")
        elif not any(p.match(m["name"]) for p in held_names(f.read_text())):
            out.append(f"README.md:{line}: {m['file']} holds no figure {m['name']!r}")
    return out


def parse_number(text: str) -> tuple[float, int]:
    """The value and the number of decimals it is written with."""
    clean = text.replace(" ", "").replace(" ", "")
    decimals = len(clean.partition(".")[2])
    return float(clean), decimals


def format_like(old: str, value: float) -> str:
    _, decimals = parse_number(old)
    text = f"{value:,.{decimals}f}"
    grouped = " " in old or " " in old or (abs(value) >= 10000 and "," in text)
    return text.replace(",", " " if grouped else "")


def tags(text: str) -> list[re.Match]:
    return list(TAG.finditer(text))


def problems(text: str, doc: dict) -> list[str]:
    """Every tagged figure the file does not have, or that the README states differently."""
    out = []
    for m in tags(text):
        key = m["key"]
        fig = results.lookup(doc, key)
        line = text.count("\n", 0, m.start()) + 1
        if fig is None:
            out.append(f"README.md:{line}: {key}: `make bench` does not produce this figure")
            continue
        stated, decimals = parse_number(m["num"])
        # the README may round, to the precision it writes: half its last digit, no more
        if abs(stated - fig["value"]) > 0.5 * 10**-decimals + 1e-9:
            out.append(f"README.md:{line}: {key}: the README says {m['num']}, bench/results.json "
                       f"has {fig['value']:g} (run `python -m bench.readme`)")  # fmt: skip
    return out


def rewrite(text: str, doc: dict) -> str:
    def sub(m: re.Match) -> str:
        fig = results.lookup(doc, m["key"])
        if fig is None:
            return m.group(0)
        return format_like(m["num"], fig["value"]) + (m["unit"] or "") + f"<!--bench:{m['key']}-->"

    return TAG.sub(sub, text)


def main(argv: list[str] | None = None) -> int:
    """`python -m bench.readme [--write | --check]`: rewrite (the default) or only check."""
    argv = sys.argv[1:] if argv is None else argv
    if any(a not in ("--write", "--check") for a in argv) or len(argv) > 1:
        print("usage: python -m bench.readme [--write | --check]", file=sys.stderr)
        return 2
    doc = results.load()
    text = README.read_text()
    if "--check" in argv:
        found = problems(text, doc) + unheld(text) + untagged(text)
        for p in found:
            print(p)
        return 1 if found else 0
    new = rewrite(text, doc)
    if new != text:
        Path(README).write_text(new)
    print(f"README.md: {len(tags(new))} tagged figures from {results.RESULTS.name}")
    left = problems(new, doc) + unheld(new) + untagged(new)  # what a rewrite cannot mend
    for p in left:
        print(p)
    return 1 if left else 0


if __name__ == "__main__":
    sys.exit(main())
