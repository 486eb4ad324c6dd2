"""The repository's layout rules (docs/DESIGN.md §2): which package may import which, nothing
outside tests/ imports from it, the repository stands alone, and the design notes it cites exist."""

from __future__ import annotations

import ast
import functools
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TEST_MODULES = {p.stem for p in (ROOT / "tests").glob("*.py")} | {"tests"}


@functools.cache
def _tree(path: Path) -> ast.AST:
    """A file's syntax tree, parsed once for all the checks here."""
    return ast.parse(path.read_text(), str(path))


def _imports(path: Path) -> set[str]:
    """Top-level module names a file imports (absolute imports only)."""
    tree = _tree(path)
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def _offenders(files: list[Path], banned: set[str]) -> list[str]:
    return sorted(
        f"{p.relative_to(ROOT)} imports {sorted(_imports(p) & banned)}"
        for p in files
        if _imports(p) & banned
    )


def _py(*dirs: str) -> list[Path]:
    return [p for d in dirs for p in (ROOT / d).rglob("*.py")]


def test_protocol_imports_nothing_of_ours():
    assert _offenders(_py("protocol"), {"host", "sim_devices", "bench"} | TEST_MODULES) == []


def test_host_never_imports_the_emulators():
    # The `nightstand` front door names sim_devices.cli as a string and imports it by name
    # only for `nightstand sim`; no import statement in host/ may name sim_devices.
    assert _offenders(_py("host"), {"sim_devices"}) == []


def test_nothing_outside_tests_imports_from_tests():
    product = _py("host", "protocol", "sim_devices", "bench") + list(ROOT.glob("*.py"))
    assert _offenders(product, TEST_MODULES) == []


def test_the_repository_stands_alone():
    """A clone from a public host has nothing beside it: no file reads or cites the folder of
    outside material that sat beside the repository while it was written."""
    sibling = "shared"  # spelt apart so that this file does not match its own pattern
    pattern = r"\.\./" + sibling + "|" + sibling + "/data"
    out = subprocess.run(
        ["git", "grep", "-n", "-E", pattern, "--", ".", ":!tests/test_layout.py"],
        cwd=ROOT, capture_output=True, text=True, timeout=30,
    )  # fmt: skip
    assert out.returncode in (0, 1), out.stderr
    assert out.stdout == ""


def test_cited_design_notes_exist():
    """Every `DESIGN.md` or `docs/*.md` a tracked file names is in the repository."""
    files = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, timeout=30, check=True
    ).stdout.split()
    assert (ROOT / "docs" / "DESIGN.md").is_file()
    cited: set[str] = set()
    for name in files:
        if not name.endswith((".py", ".md", ".c", ".h", ".toml")) or name.startswith("tests/data"):
            continue
        text = (ROOT / name).read_text(errors="replace")
        cited |= set(re.findall(r"\bdocs/[\w.-]+\.md\b", text))
    missing = sorted(c for c in cited if not (ROOT / c).is_file())
    assert missing == []


def test_core_events_are_classes_not_name_dict_tuples():
    """Events are small classes told apart with isinstance (docs/gateway.md, "How a core
    looks"): no `(name, dict)` tuple is queued as an event, no board_event takes one, and no
    code tells classes apart by their name."""
    bad = []
    for path in _py("host", "protocol"):
        where = str(path.relative_to(ROOT))
        text = path.read_text()
        # (the bare `if __name__ == "__main__"` guard is not a class-name test)
        if re.search(r"\.__name__\s*[=!]=", text):
            bad.append(f"{where}: tells classes apart by name")
        for node in ast.walk(_tree(path)):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr == "append" and node.args
                    and isinstance(node.args[0], ast.Tuple)):  # fmt: skip
                elts = node.args[0].elts
                target = node.func.value
                queue = isinstance(target, ast.Attribute) and "events" in target.attr
                named = (len(elts) == 2 and isinstance(elts[0], ast.Constant)
                         and isinstance(elts[0].value, str)
                         and isinstance(elts[1], (ast.Dict, ast.Call)))  # fmt: skip
                if queue or named:
                    bad.append(f"{where}:{node.lineno}: a tuple queued as an event")
            if isinstance(node, ast.FunctionDef) and node.name == "board_event":
                args = [a.arg for a in node.args.args]
                if args != ["self", "ev", "now"]:
                    bad.append(f"{where}:{node.lineno}: board_event{tuple(args)}, not (ev, now)")
    assert bad == []


def test_the_robot_options_are_defined_once():
    """host/robot/options.py is the one table of the robot's options: no second schema, no
    defaults dict, no reader that spells an option out with its own default and range."""
    from host.robot.options import OPTIONS

    names = {row[0] for rows in OPTIONS.values() for row in rows}
    # also options of the room's sections ([planning], [camera]) or of [radio]: a room reader
    # may name them
    robot_only = names - {"max_speed_mps", "fix_max_age_s", "baud"}
    assert not (ROOT / "host/robot/config_mpy.py").exists()
    bad = []
    for path in _py("host", "tests/mpy"):
        if path == ROOT / "host/robot/options.py":
            continue
        where = str(path.relative_to(ROOT))
        for node in ast.walk(_tree(path)):
            if isinstance(node, ast.Dict):
                keys = {k.value for k in node.keys if isinstance(k, ast.Constant)}
                if len(keys & names) >= 2:
                    bad.append(f"{where}:{node.lineno}: a table of {sorted(keys & names)}")
            elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr.startswith(("get", "_raw")) and node.args
                    and isinstance(node.args[0], ast.Constant)
                    and node.args[0].value in robot_only):  # fmt: skip
                bad.append(f"{where}:{node.lineno}: reads {node.args[0].value} by hand")
    assert bad == []
