"""One naming rule for the package's names (issue #20 item 4; ARCHITECTURE.md "Contributing",
"Naming").

Read from the source of ``pipeline/seatrial/**/*.py`` with ``ast``, every import between the
package's modules (at module level, inside a function, under ``if TYPE_CHECKING:``) and every
attribute read of an imported package module (``driver.run_archive``):

(a) **imported elsewhere means public**: no module imports another module's underscore name
    (``from seatrial.x import _f``, ``from .x import _f``, ``x._f``); dunders (``__version__``)
    are not private. ``PRIVATE_ALLOWED`` would list an exception with its reason (none today).
(b) **``__all__`` on the modules with an API**: a module one of whose names another module
    imports has ``__all__``; its ``__all__`` lists only public names the module defines; every
    name another module imports from it is in it.
(c) **no re-export hub**: a module does not import a name from another package module only to
    offer it to others: no importer reaches a name through a module that imported it, no
    ``__all__`` lists an imported name, and no package name is imported without being used.
    ``HUBS`` lists the modules allowed to, with the reason.

Tests and bench are not read by these checks: a test may import the private names of the module
it tests (the rule in ARCHITECTURE.md), and bench only public ones.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import seatrial

PACKAGE_ROOT = Path(seatrial.__file__).resolve().parent.parent  # pipeline/

#: (module, name) -> why it must keep its underscore though another module imports it
PRIVATE_ALLOWED: dict[tuple[str, str], str] = {}

#: module -> why it may re-export names of other modules
HUBS = {
    # the documented Python API (docs/api.md): `import seatrial` gives the stage functions
    # defined in their stage modules, lazily (its `_LAZY` table) and by TYPE_CHECKING imports.
    "seatrial": "the Python API of docs/api.md",
}


@dataclass(frozen=True)
class Use:
    """``importer`` reads ``name`` of ``module`` (an import or an attribute), at ``line``."""

    importer: str
    module: str
    name: str
    line: int

    def __str__(self) -> str:
        return f"{self.importer}:{self.line} uses {self.module}.{self.name}"


@dataclass
class Module:
    name: str
    path: Path
    tree: ast.Module
    is_package: bool
    defined: set[str]                         # top-level names the module defines itself
    imported: dict[str, tuple[str, str]]      # top-level name -> (package module, name) it imports
    all_: list[str] | None                    # __all__ when the module has one
    lazy: set[str]                            # names of a module-level `_LAZY` table


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _module_names(root: Path) -> dict[str, Path]:
    mods = {}
    for p in sorted((root / "seatrial").rglob("*.py")):
        parts = list(p.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = p
    return mods


def _resolve_from(mod: str, is_package: bool, node: ast.ImportFrom) -> str:
    base = node.module or ""
    if node.level:
        pkg = mod if is_package else mod.rpartition(".")[0]
        parts = pkg.split(".")
        parts = parts[: len(parts) - node.level + 1]
        base = ".".join(parts + ([base] if base else []))
    return base


def _top_level(body: list[ast.stmt]):
    """The statements that run at import, through if/try/with blocks (not into functions)."""
    for stmt in body:
        yield stmt
        if isinstance(stmt, ast.If | ast.With):
            yield from _top_level(stmt.body)
            if isinstance(stmt, ast.If):
                yield from _top_level(stmt.orelse)
        elif isinstance(stmt, ast.Try):
            yield from _top_level(stmt.body)
            for h in stmt.handlers:
                yield from _top_level(h.body)
            yield from _top_level(stmt.orelse)
            yield from _top_level(stmt.finalbody)


def _targets(t: ast.expr):
    if isinstance(t, ast.Name):
        yield t.id
    elif isinstance(t, ast.Tuple | ast.List):
        for e in t.elts:
            yield from _targets(e)
    elif isinstance(t, ast.Starred):
        yield from _targets(t.value)


def _str_list(node: ast.expr | None) -> list[str]:
    out: list[str] = []
    if isinstance(node, ast.List | ast.Tuple):
        for e in node.elts:
            if isinstance(e, ast.Constant) and isinstance(e.value, str):
                out.append(e.value)
    return out


def read_package(root: Path = PACKAGE_ROOT) -> dict[str, Module]:
    paths = _module_names(root)
    mods: dict[str, Module] = {}
    for name, path in paths.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_package = path.name == "__init__.py"
        defined: set[str] = set()
        imported: dict[str, tuple[str, str]] = {}
        all_: list[str] | None = None
        lazy: set[str] = set()
        for stmt in _top_level(tree.body):
            if isinstance(stmt, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                defined.add(stmt.name)
            elif isinstance(stmt, ast.Assign | ast.AnnAssign | ast.AugAssign):
                targets = stmt.targets if isinstance(stmt, ast.Assign) else [stmt.target]
                for t in targets:
                    for n in _targets(t):
                        defined.add(n)
                        if n == "__all__":
                            all_ = (all_ or []) + _str_list(stmt.value) if isinstance(stmt, ast.AugAssign) \
                                else _str_list(stmt.value)
                        if n == "_LAZY" and isinstance(stmt.value, ast.Dict):
                            lazy |= {k.value for k in stmt.value.keys if isinstance(k, ast.Constant)}
            elif isinstance(stmt, ast.For):
                defined |= set(_targets(stmt.target))
            elif isinstance(stmt, ast.Import):
                for a in stmt.names:
                    defined.add(a.asname or a.name.split(".")[0])
            elif isinstance(stmt, ast.ImportFrom):
                base = _resolve_from(name, is_package, stmt)
                for a in stmt.names:
                    local = a.asname or a.name
                    if base in paths and f"{base}.{a.name}" not in paths and a.name != "*":
                        imported[local] = (base, a.name)
                    else:
                        defined.add(local)
        mods[name] = Module(name, path, tree, is_package, defined, imported, all_, lazy)
    return mods


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return f"{base}.{node.attr}" if base else None
    return None


def uses(mods: dict[str, Module]) -> list[Use]:
    """Every read of one package module's name by another: imports and module attributes."""
    found: list[Use] = []
    for m in mods.values():
        aliases: dict[str, str] = {}  # local name -> package module it is bound to
        for node in ast.walk(m.tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.split(".")[0] == "seatrial":
                        if a.asname:
                            aliases[a.asname] = a.name
                        else:
                            aliases["seatrial"] = "seatrial"
            elif isinstance(node, ast.ImportFrom):
                base = _resolve_from(m.name, m.is_package, node)
                if base not in mods:
                    continue
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    if sub in mods:
                        aliases[a.asname or a.name] = sub
                    elif a.name != "*" and base != m.name:
                        found.append(Use(m.name, base, a.name, node.lineno))
        seen: set[int] = set()
        for node in ast.walk(m.tree):
            if not isinstance(node, ast.Attribute) or id(node) in seen:
                continue
            dotted = _dotted(node)
            if dotted is None:
                continue
            # the chain a.b.c.d: skip the inner Attribute nodes, resolve the longest module prefix
            inner = node.value
            while isinstance(inner, ast.Attribute):
                seen.add(id(inner))
                inner = inner.value
            head, *rest = dotted.split(".")
            if head not in aliases:
                continue
            target = aliases[head]
            for part in rest:
                if f"{target}.{part}" in mods:
                    target = f"{target}.{part}"
                    continue
                if target != m.name:
                    found.append(Use(m.name, target, part, node.lineno))
                break
    return found


def private_uses(mods: dict[str, Module]) -> list[str]:
    """Rule (a): underscore names read across modules."""
    return sorted(str(u) for u in uses(mods)
                  if _private(u.name) and (u.module, u.name) not in PRIVATE_ALLOWED)


def all_problems(mods: dict[str, Module]) -> list[str]:
    """Rule (b): `__all__` on every module with an importer, true and complete."""
    bad = []
    wanted: dict[str, set[str]] = {}
    for u in uses(mods):
        if _private(u.name) or u.name in mods[u.module].defined | mods[u.module].lazy:
            wanted.setdefault(u.module, set()).add(u.name)  # (not a module's own __file__, __name__)
    for name, m in sorted(mods.items()):
        if m.all_ is None:
            if name in wanted:
                bad.append(f"{name} has no __all__ (imported: {', '.join(sorted(wanted[name]))})")
            continue
        for n in m.all_:
            if _private(n):
                bad.append(f"{name}.__all__ lists the private name {n}")
            if n not in m.defined and n not in m.imported and n not in m.lazy:
                bad.append(f"{name}.__all__ lists {n}, which the module does not define")
        missing = sorted(wanted.get(name, set()) - set(m.all_))
        if missing:
            bad.append(f"{name}.__all__ lacks {', '.join(missing)} (imported by other modules)")
    return bad


def _used_locally(m: Module, local: str) -> bool:
    word = re.compile(rf"\b{re.escape(local)}\b")
    docstrings = {id(n.body[0].value) for n in ast.walk(m.tree)
                  if isinstance(n, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
                  and n.body and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    in_all = {id(e) for n in ast.walk(m.tree) if isinstance(n, ast.Assign | ast.AugAssign)
              for t in (n.targets if isinstance(n, ast.Assign) else [n.target])
              if isinstance(t, ast.Name) and t.id == "__all__" for e in ast.walk(n.value)}
    for node in ast.walk(m.tree):
        if isinstance(node, ast.Name) and node.id == local:
            return True
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings \
                and id(node) not in in_all and word.search(node.value):
            return True  # a string annotation ("Vessel")
    return False


def reexports(mods: dict[str, Module]) -> list[str]:
    """Rule (c): no module offers another module's name."""
    bad = []
    for u in uses(mods):
        m = mods[u.module]
        if u.name in m.imported and u.module not in HUBS:
            src, orig = m.imported[u.name]
            bad.append(f"{u}: re-exported from {src}.{orig} (import it from {src})")
    for name, m in sorted(mods.items()):
        if name in HUBS:
            continue
        for n in m.all_ or []:
            if n in m.imported:
                bad.append(f"{name}.__all__ lists {n}, imported from {m.imported[n][0]}")
        for local, (src, orig) in sorted(m.imported.items()):
            if not _used_locally(m, local):
                bad.append(f"{name} imports {src}.{orig} and does not use it (a re-export?)")
    return sorted(set(bad))


# -- the package ------------------------------------------------------------------------------


def test_the_reader_finds_the_package_uses():
    mods = read_package()
    found = uses(mods)
    assert len(mods) > 90 and len(found) > 300, (len(mods), len(found))
    assert any(u.importer == "seatrial.run.driver" and u.module == "seatrial.run.jobs" for u in found)


def test_imported_elsewhere_means_public():
    assert private_uses(read_package()) == []


def test_modules_with_an_api_have_a_true_all():
    assert all_problems(read_package()) == []


def test_no_reexport_hub():
    assert reexports(read_package()) == []


def test_allow_lists_are_still_needed():
    mods = read_package()
    names = {(u.module, u.name) for u in uses(mods)}
    assert set(PRIVATE_ALLOWED) <= names, set(PRIVATE_ALLOWED) - names
    assert set(HUBS) <= set(mods)


# -- each rule fails on a small package ---------------------------------------------------------


def _package(tmp_path: Path, files: dict[str, str]) -> dict[str, Module]:
    for rel, text in {"seatrial/__init__.py": "", **files}.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return read_package(tmp_path)


def test_rule_a_fails_on_private_imports_and_attributes(tmp_path):
    mods = _package(tmp_path, {
        "seatrial/a/__init__.py": "",
        "seatrial/a/x.py": "__all__ = ['f']\ndef f(): pass\ndef _g(): pass\n_h = 1\n__version__ = '1'\n",
        "seatrial/a/y.py": "from .x import _g\n",
        "seatrial/b.py": "from seatrial.a import x\ndef k():\n    return x._h\n",
        "seatrial/c.py": "import seatrial.a.x as xx\nfrom seatrial.a.x import __version__\nxx.f()\n",
    })
    assert private_uses(mods) == ["seatrial.a.y:1 uses seatrial.a.x._g", "seatrial.b:3 uses seatrial.a.x._h"]


def test_rule_b_fails_without_a_true_all(tmp_path):
    mods = _package(tmp_path, {
        "seatrial/x.py": "def f(): pass\n",
        "seatrial/y.py": "__all__ = ['g', '_p', 'gone']\ndef g(): pass\ndef h(): pass\ndef _p(): pass\n",
        "seatrial/z.py": "from seatrial.x import f\nfrom seatrial import y\ny.h()\nf()\n",
    })
    assert all_problems(mods) == [
        "seatrial.x has no __all__ (imported: f)",
        "seatrial.y.__all__ lists the private name _p",
        "seatrial.y.__all__ lists gone, which the module does not define",
        "seatrial.y.__all__ lacks h (imported by other modules)",
    ]


def test_rule_c_fails_on_a_reexport(tmp_path):
    mods = _package(tmp_path, {
        "seatrial/x.py": "__all__ = ['f', 'g']\ndef f(): pass\ndef g(): pass\n",
        "seatrial/hub.py": '"""Offers f and g."""\nfrom seatrial.x import f, g  # noqa: F401\n__all__ = ["f"]\n',
        "seatrial/z.py": "from seatrial.hub import f\nf()\n",
        "seatrial/w.py": "from seatrial.x import g\ng()\n",
    })
    assert reexports(mods) == [
        "seatrial.hub imports seatrial.x.f and does not use it (a re-export?)",
        "seatrial.hub imports seatrial.x.g and does not use it (a re-export?)",
        "seatrial.hub.__all__ lists f, imported from seatrial.x",
        "seatrial.z:1 uses seatrial.hub.f: re-exported from seatrial.x.f (import it from seatrial.x)",
    ]
