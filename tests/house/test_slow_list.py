"""tests/slow_tests.txt (the tests `make test-fast` leaves out, marked `slow` by tests/conftest.py)
names only tests that exist: a renamed or deleted test would otherwise drop out of the list
silently and slow the edit loop down again."""

from __future__ import annotations

import ast
from pathlib import Path

from conftest import SLOW_LIST, slow_tests

ROOT = Path(__file__).resolve().parents[2]


def _test_functions(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return {n.name for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
            and n.name.startswith("test")}


def missing(entries: set[str], root: Path) -> list[str]:
    """The entries (path::function, or path: a whole module) whose file or test function does
    not exist under ``root``."""
    out = []
    for e in sorted(entries):
        path, sep, fn = e.partition("::")
        f = root / path
        if not f.is_file() or not f.name.startswith("test_") or (sep and fn not in _test_functions(f)):
            out.append(e)
    return out


def test_every_listed_slow_test_exists():
    entries = slow_tests()
    assert len(entries) > 50, SLOW_LIST
    assert missing(entries, ROOT) == []


def test_the_check_finds_a_stale_entry(tmp_path):
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "test_a.py").write_text("def test_kept():\n    pass\n")
    assert missing({"tests/test_a.py::test_kept", "tests/test_a.py::test_gone", "tests/test_b.py::test_x",
                    "tests/test_a.py", "tests/test_c.py"},
                   tmp_path) == ["tests/test_a.py::test_gone", "tests/test_b.py::test_x", "tests/test_c.py"]


def test_a_listed_test_is_marked_slow_and_another_is_not():
    """conftest's hook marks a listed test (every parameter of it) and leaves the others alone."""
    import conftest
    import pytest

    class Item:
        def __init__(self, path: str, name: str):
            self.fspath, self.name, self.originalname = ROOT / path, name, name.split("[")[0]
            self.marks: list[str] = []

        def add_marker(self, mark) -> None:
            self.marks.append(mark.name)

    listed = sorted(slow_tests())[0]
    path, _, fn = listed.partition("::")
    module = sorted(e for e in slow_tests() if "::" not in e)[0]
    items = [Item(path, fn + "[a]"), Item(path, fn), Item(path, "test_not_listed_here"),
             Item("tests/e2e/test_x.py", "test_y"), Item(module, "test_any_of_the_module")]
    conftest.pytest_collection_modifyitems(None, items)
    assert [i.marks for i in items] == [["slow"], ["slow"], [], ["e2e"], ["slow"]]
    assert pytest.mark.slow.name == "slow"
