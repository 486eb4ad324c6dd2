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


def test_a_section_is_stamped_with_its_time_and_load_and_merged_alone(tmp_path, monkeypatch):
    path = tmp_path / "results.json"
    path.write_text('{"format": 1, "sections": {"old": {"run": {}, "figures": {"x": {}}}}}')
    monkeypatch.setattr(results, "_run", {})
    monkeypatch.setattr(results, "_stamps", {})
    results.started("sec")
    results.figure("sec.a_ms", 2.5, "ms", {"floor_ms": 0.5}, "a")
    results.finished("sec")
    results.save(path)
    doc = results.load(path)
    assert set(doc["sections"]) == {"old", "sec"}  # the other section is kept
    run = doc["sections"]["sec"]["run"]
    assert run["at"] and run["machine"] and run["secs"] >= 0
    assert len(run["load_avg_start"]) == 3 and len(run["load_avg_end"]) == 3
    assert results.lookup(doc, "sec.a_ms")["baselines"] == {"floor_ms": 0.5}


def test_the_readme_command_refuses_what_it_does_not_know(capsys):
    assert readme.main(["--wrong"]) == 2
    assert "usage: python -m bench.readme [--write | --check]" in capsys.readouterr().err


def test_every_bench_section_reports_to_results_json():
    """Each section of `make bench` is wired to bench/results.py (a section that only prints
    leaves the README's figures with nothing to come from)."""
    import inspect

    from bench import __main__ as bench_main

    for name, run in bench_main.SECTIONS.items():
        src = inspect.getsource(run)
        if "import" in src:  # the section's module
            mod = src.split("from bench import ")[1].split()[0]
            src = (results.ROOT / "bench" / f"{mod}.py").read_text()
        assert "results.figure(" in src, f"bench section {name} reports no figure"


def test_the_demo_section_keeps_a_summary_s_figures_beside_their_baselines(monkeypatch):
    from bench import demo

    monkeypatch.setattr(results, "_run", {})
    s = {"sat_up_onset_to_dispatch_s": 1.8, "sat_up_onset_to_driving_s": 2.0,
         "dispatch_to_arrival_s": 17.0, "trip_length_m": 4.0, "trip_avg_speed_mps": 0.24,
         "top_speed_mps": 0.32, "top_speed_near_person_mps": 0.31, "near_person_limit_mps": 0.3,
         "arrival_error_m": 0.015, "return_error_m": 0.02, "min_clearance_m": 0.06,
         "collisions": 0, "plans": 2, "replans": 0, "sat_up_onset_t": 10.0,
         "events": [{"t": 11.2, "source": "room", "event": "bed", "name": "sitting_up_started"},
                    {"t": 11.3, "source": "room", "event": "plan", "took_s": 0.1}]}  # fmt: skip
    demo.report("paper", s)
    got = results.run_figures()["demo"]
    assert got["paper_onset_to_dispatch_s"]["value"] == 1.8
    assert got["paper_arrival_error_cm"]["value"] == pytest.approx(1.5)
    assert got["paper_bed_onset_report_s"]["value"] == pytest.approx(1.2)
    base = got["paper_onset_to_dispatch_s"]["baselines"]
    assert base["bed_onset_report_s"] == pytest.approx(1.2) and base["plan_s"] == 0.1
    assert "paper_replan_after_obstacle_s" not in got  # no obstacle in this run


def test_a_tag_takes_only_its_own_number():
    d = doc(a__p95=40.0, a__n=300.0, a__r=2.0)
    text = "(p95 184 ms<!--bench:a.p95-->), 512×512 (300<!--bench:a.n-->), 2.5×<!--bench:a.r-->"
    assert [m["num"] for m in readme.tags(text)] == ["184", "300", "2.5"]
    assert readme.rewrite(text, d) == ("(p95 40 ms<!--bench:a.p95-->), 512×512 "
                                       "(300<!--bench:a.n-->), 2.0×<!--bench:a.r-->")  # fmt: skip


def test_a_held_tag_names_a_figure_a_test_holds_literally_or_through_an_f_string(tmp_path):
    t = tmp_path / "tests"
    t.mkdir()
    src = 'held("arrival (m)", e, "<", 0.1)\nheld(\n    f"L path ({how}): error", e, "<", 0.02)\n'
    (t / "test_x.py").write_text(src)
    ok = ("1 cm<!--held:tests/test_x.py::arrival (m)--> "
          "0.4 cm<!--held:tests/test_x.py::L path (exact odometry): error-->")  # fmt: skip
    assert readme.unheld(ok, tmp_path) == []
    bad = ("1 cm<!--held:tests/test_x.py::arrival-->, 2 cm<!--held:tests/test_x.py::L path: "
           "error-->, 3 cm<!--held:tests/test_y.py::arrival (m)-->")  # fmt: skip
    got = readme.unheld(bad, tmp_path)
    assert len(got) == 3 and "does not exist" in got[2], got


def test_a_hold_in_a_comment_or_a_string_holds_nothing(tmp_path):
    t = tmp_path / "tests"
    t.mkdir()
    src = ('# held("commented out", e, "<", 0.1)\n'
           'def test_it(held):\n    """held("in a docstring", e, "<", 0.1)"""\n'
           '    print(\'held("in a string", e)\')\n    held("held", e, "<", 0.1)\n')  # fmt: skip
    (t / "test_x.py").write_text(src)
    tags = {n: f"1 cm<!--held:tests/test_x.py::{n}-->" for n in
            ("commented out", "in a docstring", "in a string", "held")}  # fmt: skip
    assert readme.unheld(tags["held"], tmp_path) == []
    for n in ("commented out", "in a docstring", "in a string"):
        (p,) = readme.unheld(tags[n], tmp_path)
        assert f"holds no figure {n!r}" in p
