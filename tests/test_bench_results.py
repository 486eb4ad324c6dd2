"""bench/results.py and bench/readme.py: figures kept by key, tagged numbers in a README checked
and rewritten against them (the real README's check is tests/test_readme_figures.py)."""

from __future__ import annotations

import pytest

from bench import readme, results


def doc(**figs: float) -> dict:
    out: dict = {"format": 1, "sections": {}}
    for key, v in figs.items():
        section, _, name = key.partition("__")
        out["sections"].setdefault(section, {"figures": {}})["figures"][name] = {"value": v}
    return out


def test_a_tag_names_a_figure_and_the_number_before_it_is_held_to_its_precision():
    d = doc(planning__update_ms=2.84, protocol__board_fps=165321.0)
    ok = ("update 2.8 ms<!--bench:planning.update_ms--> and "
          "165 321 frames/s<!--bench:protocol.board_fps-->")  # fmt: skip
    assert readme.problems(ok, d) == []
    off = "update 3.0 ms<!--bench:planning.update_ms-->"
    (p,) = readme.problems(off, d)
    assert "says 3.0" in p and "2.84" in p and "python -m bench.readme" in p
    (p,) = readme.problems("x 12 ms<!--bench:planning.nothing-->", d)
    assert "does not produce this figure" in p


def test_rewrite_keeps_each_number_s_precision_grouping_and_unit():
    d = doc(a__x=12.3456, a__big=1234567.0, a__r=3.75)
    text = "t 0.00 ms<!--bench:a.x-->, 9 999 frames/s<!--bench:a.big-->, 1×<!--bench:a.r-->"
    new = readme.rewrite(text, d)
    assert (
        new
        == "t 12.35 ms<!--bench:a.x-->, 1 234 567 frames/s<!--bench:a.big-->, 4×<!--bench:a.r-->"
    )
    assert readme.problems(new, d) == []


def test_figures_are_numbers_with_a_section():
    with pytest.raises(ValueError, match="section.name"):
        results.figure("nosection", 1.0, "ms")
    with pytest.raises(ValueError, match="not a number"):
        results.figure("a.b", float("nan"), "ms")
