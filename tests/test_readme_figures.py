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
