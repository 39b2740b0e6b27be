"""The import graph of ``limetime_env``: no cycles among its modules.

An AST pass over every module of the package reads its imports of other ``limetime_env``
modules, each with its kind: ``top`` (executed at import, also under ``try``/``if``), ``typing``
(under ``if TYPE_CHECKING:``, read by the type checker only) or ``lazy`` (inside a function,
executed when it is called). An import of a package runs its ``__init__``, which counts as that
module's imports. Edges from a submodule to the ``__init__`` of a package it belongs to are left
out: Python runs that ``__init__`` before the submodule anyway (``limetime_env/__init__.py``
re-exports the API and registers the environment).

Every other edge counts, except the lazy and typing imports listed in :data:`KNOWN_UPWARD`:
each points from a lower layer up to a higher one and would close a cycle. They are deferred on
purpose (listed with the reason) and the test checks that each still exists, so the list cannot
go stale; a new upward import has to be added here, visibly.
"""

from __future__ import annotations

import ast
from pathlib import Path

import limetime_env

ROOT = Path(limetime_env.__file__).resolve().parent

KNOWN_UPWARD: dict[tuple[str, str], str] = {
    # The stepper hands the general (non-closed-form) step and the power envelope to
    # numerical.py, which reads the stepper's fields; numerical imports the class for types.
    ("limetime_env.numerical", "limetime_env.simulator"): "typing",
    # The exact step's root finder is shared with the environment's protection rule; the
    # environment's course reads the rules, the rules read the course's fields.
    ("limetime_env.envs.rules", "limetime_env.envs.course"): "typing",
    ("limetime_env.envs.costs", "limetime_env.envs.course"): "typing",
    # A trajectory reads its stepper's accelerations; the simulator builds trajectories.
    ("limetime_env.trajectory", "limetime_env.simulator"): "typing",
    # Route and vehicle names ``ttobench:...`` load through the TTOBench reader, which builds
    # Route and Vehicle objects.
    ("limetime_env.route", "limetime_env.ttobench"): "lazy",
    ("limetime_env.vehicle", "limetime_env.ttobench"): "lazy",
}
"""``(importer, imported) -> kind`` of the imports that point up a layer, by design."""


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.Module) -> list[tuple[ast.Import | ast.ImportFrom, str]]:
    """Every import statement of a module with its kind (``top``, ``typing`` or ``lazy``)."""
    out: list[tuple[ast.Import | ast.ImportFrom, str]] = []

    def walk(body: list[ast.stmt], kind: str) -> None:
        for node in body:
            if isinstance(node, ast.Import | ast.ImportFrom):
                out.append((node, kind))
            elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                walk(node.body, "lazy")
            elif isinstance(node, ast.ClassDef):
                walk(node.body, kind)
            elif isinstance(node, ast.If):
                walk(node.body, "typing" if _is_type_checking(node.test) else kind)
                walk(node.orelse, kind)
            elif isinstance(node, ast.Try):
                walk(node.body + node.orelse + node.finalbody, kind)
                for handler in node.handlers:
                    walk(handler.body, kind)
            else:
                for field in ("body", "orelse"):
                    inner = getattr(node, field, None)
                    if isinstance(inner, list) and inner and isinstance(inner[0], ast.stmt):
                        walk(inner, kind)

    walk(tree.body, "top")
    return out


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _graph() -> dict[str, dict[str, str]]:
    """``module -> {limetime_env module it imports: kind}`` (``top`` wins over ``typing``
    over ``lazy`` where a module is imported more than once)."""
    paths = {_module_name(p): p for p in ROOT.rglob("*.py")}
    rank = {"top": 0, "typing": 1, "lazy": 2}
    edges: dict[str, dict[str, str]] = {m: {} for m in paths}
    for module, path in paths.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node, kind in _imports(tree):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                source = _resolve(module, path.name == "__init__.py", node)
                targets = [
                    f"{source}.{a.name}" if f"{source}.{a.name}" in paths else source
                    for a in node.names
                ]
            for target in targets:
                while target not in paths and "." in target:
                    target = target.rsplit(".", 1)[0]  # import a.b.c of a module a.b
                if target not in paths or target == module:
                    continue
                old = edges[module].get(target)
                if old is None or rank[kind] < rank[old]:
                    edges[module][target] = kind
    return edges


def _code_edges(edges: dict[str, dict[str, str]]) -> dict[str, set[str]]:
    """The graph without the edges to an enclosing package and without :data:`KNOWN_UPWARD`."""
    out: dict[str, set[str]] = {}
    for module, targets in edges.items():
        out[module] = {
            t for t in targets if not module.startswith(t + ".") and (module, t) not in KNOWN_UPWARD
        }
    return out


def test_the_graph_sees_every_module_and_each_kind_of_import() -> None:
    edges = _graph()
    assert {"limetime_env.simulator", "limetime_env.envs.rules", "limetime_env.trajectory"} <= set(
        edges
    )
    assert edges["limetime_env.simulator"]["limetime_env.trajectory"] == "top"
    assert edges["limetime_env.profiles"]["limetime_env.simulator"] == "lazy"
    assert edges["limetime_env.numerical"]["limetime_env.simulator"] == "typing"
    assert edges["limetime_env.route"]["limetime_env.journey"] == "top"
    assert edges["limetime_env.ttobench"]["limetime_env.ttobench.routes"] == "top"


def test_a_lazy_import_that_closes_a_cycle_is_found_once_it_is_not_listed(import_cycles) -> None:
    edges = _graph()
    listed = _code_edges(edges)
    listed["limetime_env.route"].add("limetime_env.ttobench")
    assert any(
        "limetime_env.route" in c and "limetime_env.ttobench" in c for c in import_cycles(listed)
    )


def test_the_cycle_finder_finds_a_cycle(import_cycles) -> None:
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert import_cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_among_limetime_env_modules(import_cycles) -> None:
    assert import_cycles(_code_edges(_graph())) == []


def test_every_known_upward_import_still_exists_with_its_kind() -> None:
    edges = _graph()
    for (importer, imported), kind in KNOWN_UPWARD.items():
        assert edges[importer].get(imported) == kind, (importer, imported)
