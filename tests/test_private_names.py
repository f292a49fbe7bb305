"""No module reads another module's private names (issue 24: the live estimators read the
accumulator's ``_fill`` and ``_acc``; a fact read through a private name has no carrier).

A private name is one with a leading underscore (not a dunder). A module may use its own: the
names it defines (``def _x``, ``self._x = ...``, ``_x = ...``). Anything else, an attribute
``obj._x`` on an object other than ``self`` / ``cls`` or ``from engine.m import _x``, is a read
of another module's private name. ``KNOWN`` lists the reads that were there when this test was
written, outside the estimators (issue 24 items 3, 4, 6 remove them); the list may only shrink.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: (file, expression) reads left to other items of issue 24 (or reads of the standard
#: library's argparse internals, which has no public way to list its actions).
KNOWN = {
    ("engine/cli/explain.py", "argparse._StoreTrueAction"),
    ("engine/cli/explain.py", "argparse._HelpAction"),
    ("engine/cli/explain.py", "argparse._VersionAction"),
    ("engine/cli/sweep_cmd.py", "p._actions"),
}


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _own_names(tree: ast.AST) -> set[str]:
    own = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            own.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            own.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            own.add(node.attr)
        elif isinstance(node, ast.arg):
            own.add(node.arg)
    return {n for n in own if _private(n)}


def foreign_private_reads(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    own = _own_names(tree)
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr) and node.attr not in own:
            if not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                found.add(ast.unparse(node))
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in ("engine", "sacapp"):
            found |= {f"from {node.module} import {a.name}" for a in node.names if _private(a.name)}
    return found


def test_no_module_reads_another_modules_private_names():
    reads = set()
    for package in ("engine", "sacapp"):
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            reads |= {(rel, expr) for expr in foreign_private_reads(path)}
    new = sorted(reads - KNOWN)
    assert not new, "private names read from another module: " + "; ".join(f"{f}: {e}" for f, e in new)
    gone = sorted(KNOWN - reads)  # the list only shrinks: a read removed leaves it too
    assert not gone, "KNOWN lists reads that are gone: " + "; ".join(f"{f}: {e}" for f, e in gone)


def test_the_check_sees_a_private_read(tmp_path):
    sample = tmp_path / "sample.py"
    sample.write_text("def f(live):\n    return live._acc._fill, live.public\n"
                      "from engine.recon.accumulator import _as_mask\n")
    assert foreign_private_reads(sample) == {"live._acc", "live._acc._fill",
                                             "from engine.recon.accumulator import _as_mask"}
