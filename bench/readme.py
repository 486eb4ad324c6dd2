"""`python -m bench.readme [--check]`: the README's tagged figures, from bench/results.json.

A tagged figure is a number, an optional unit, and `<!--bench:section.name-->` right after it
(bench/results.py).  Without `--check` every tagged number is rewritten from the file, in the
precision it is written with; with `--check` nothing is written and every difference is listed
(exit 1).  Thousands are grouped with a space, as the README writes them.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from bench import results

README = results.ROOT / "README.md"
TAG = re.compile(
    r"(?P<num>-?\d{1,3}(?:[  ]\d{3})+(?:\.\d+)?|-?\d+(?:\.\d+)?)"
    r"(?P<unit>[^\S\n]?[^\s<\d][^\s<]*)?<!--bench:(?P<key>[\w.]+)-->"
)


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
    argv = sys.argv[1:] if argv is None else argv
    doc = results.load()
    text = README.read_text()
    if "--check" in argv:
        found = problems(text, doc)
        for p in found:
            print(p)
        return 1 if found else 0
    new = rewrite(text, doc)
    if new != text:
        Path(README).write_text(new)
    print(f"README.md: {len(tags(new))} tagged figures from {results.RESULTS.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
