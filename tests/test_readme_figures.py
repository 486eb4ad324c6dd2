"""The README's tagged figures are the ones `make bench` wrote to bench/results.json: each tag
names a figure the bench produces, and the number before it is that figure to the precision the
README writes (`python -m bench.readme` rewrites them after a bench run)."""

from __future__ import annotations

from bench import readme, results


def test_every_tagged_figure_is_the_bench_s():
    doc = results.load()
    text = readme.README.read_text()
    assert len(readme.tags(text)) >= 30  # the protocol and radio figures at least
    assert readme.problems(text, doc) == []
    for section in {m["key"].partition(".")[0] for m in readme.tags(text)}:
        run = doc["sections"][section]["run"]
        assert run["at"] and run["machine"], section  # when and where it was measured


def test_the_check_fails_on_a_figure_the_bench_does_not_have_or_states_otherwise():
    doc = results.load()
    text = readme.README.read_text()
    m = readme.tags(text)[0]
    changed = text[: m.start()] + "123456" + text[m.start() + len(m["num"]) :]
    assert readme.problems(changed, doc), "a changed figure must be found"
    unknown = text.replace(f"<!--bench:{m['key']}-->", "<!--bench:protocol.no_such-->", 1)
    assert any("does not produce" in p for p in readme.problems(unknown, doc))


def test_every_figure_with_a_unit_is_tagged_held_or_a_design_fact():
    """No number with a unit of measurement in the README that nothing reproduces: each is a
    bench figure (tagged), a test's held figure (tagged), or a design fact on bench/readme.py's
    SPEC list."""
    text = readme.README.read_text()
    assert readme.untagged(text) == []
    assert readme.unheld(text) == []


def test_the_spec_list_names_only_what_the_readme_states():
    text = readme.README.read_text()
    assert readme.idle(text, readme.SPEC) == [], "on SPEC, covering no figure the README states"


def test_the_figure_check_fails_on_a_figure_nothing_reproduces():
    text = readme.README.read_text()
    at = text.index("## Known gaps")
    for stated in ("12.3 ms", "4 000 frames/s", "0.7 %", "2.5×", "13 KB", "0.2 m/s", "3.4 cm"):
        bad = text[:at] + f"It now takes {stated} here.\n" + text[at:]
        (p,) = readme.untagged(bad)
        assert repr(stated) in p and "README.md:" in p
    # the same figure tagged, held, or a design fact on SPEC is not flagged
    ok = text[:at] + "A 12.3 ms<!--bench:protocol.board_fps-->, sent every 0.2 s.\n" + text[at:]
    assert readme.untagged(ok) == []
    # ... and a design fact's value is one only in the words SPEC gives it with
    (p,) = readme.untagged(text[:at] + "It answered 0.5 s later.\n" + text[at:])
    assert "'0.5 s'" in p
    held = text[:at] + "3 cm<!--held:tests/test_e2e_runs.py::no such figure-->\n" + text[at:]
    assert readme.untagged(held) == []
    (p,) = readme.unheld(held)
    assert "holds no figure 'no such figure'" in p
    # a figure in code (a config example, a command line) is not a statement
    assert readme.untagged(text[:at] + "`sleep 12.3 s`\n" + text[at:]) == []


def test_a_held_figure_without_its_tag_is_a_figure_nothing_reproduces():
    """No list covers a figure a test measures: its tag does, and without the tag it is
    flagged (every held tag, one at a time)."""
    text = readme.README.read_text()
    found = list(readme.HELD.finditer(text))
    assert len(found) >= 40
    for m in found:
        (p,) = readme.untagged(text[: m.start()] + text[m.end() :])
        assert f"README.md:{text.count(chr(10), 0, m.start()) + 1}:" in p, (m.group(0), p)


def test_a_rewrite_from_another_run_leaves_the_readme_checkable():
    """What `python -m bench.readme` does after the next `make bench`: every figure different
    (larger, smaller, past 10 000, negative), every tag still found, and the check still clean."""
    import copy

    doc = results.load()
    text = readme.README.read_text()
    for factor in (1.37, 0.04, 123.0, -0.5):
        other = copy.deepcopy(doc)
        for sec in other["sections"].values():
            for fig in sec["figures"].values():
                fig["value"] *= factor
        new = readme.rewrite(text, other)
        assert [m["key"] for m in readme.tags(new)] == [m["key"] for m in readme.tags(text)]
        assert readme.problems(new, other) == [], factor
        assert readme.untagged(new) == [], factor
