"""The import graph of ``expert``: no cycles among its modules, no private names across them.

An AST pass over every module of the package reads its top-level imports (including those under
``if TYPE_CHECKING:``, but not imports inside functions, which run only when called).
"""

from __future__ import annotations

import ast
from pathlib import Path

import expert

ROOT = Path(expert.__file__).resolve().parent


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _top_level(tree: ast.Module) -> list[ast.Import | ast.ImportFrom]:
    out: list[ast.Import | ast.ImportFrom] = []
    stack: list[ast.stmt] = list(tree.body)
    while stack:
        node = stack.pop()
        if isinstance(node, ast.Import | ast.ImportFrom):
            out.append(node)
        elif isinstance(node, ast.If | ast.Try):
            stack.extend(node.body + node.orelse)
            for handler in getattr(node, "handlers", []):
                stack.extend(handler.body)
    return out


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _graph() -> tuple[dict[str, set[str]], list[str]]:
    """``module -> expert modules it imports at top level``, and every private name imported
    from another expert module (``"importer: module.name"``)."""
    paths = {_module_name(p): p for p in ROOT.rglob("*.py")}
    edges: dict[str, set[str]] = {m: set() for m in paths}
    private: list[str] = []
    for module, path in paths.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in _top_level(tree):
            targets: list[tuple[str, str | None]]
            if isinstance(node, ast.Import):
                targets = [(a.name, None) for a in node.names]
            else:
                source = _resolve(module, path.name == "__init__.py", node)
                targets = []
                for alias in node.names:
                    sub = f"{source}.{alias.name}"
                    targets.append((sub, None) if sub in paths else (source, alias.name))
            for target, name in targets:
                if target in paths and target != module:
                    edges[module].add(target)
                    if name is not None and name.startswith("_"):
                        private.append(f"{module}: {target}.{name}")
        # private names across modules inside functions count too
        top = _top_level(tree)
        for inner in ast.walk(tree):
            if isinstance(inner, ast.ImportFrom) and inner not in top:
                source = _resolve(module, path.name == "__init__.py", inner)
                if source in paths and source != module:
                    private += [
                        f"{module}: {source}.{a.name}"
                        for a in inner.names
                        if a.name.startswith("_")
                    ]
    return edges, private


def _package_parents(edges: dict[str, set[str]]) -> dict[str, set[str]]:
    """The graph without the edges from a package's ``__init__`` to its own submodules and from
    a submodule to the ``__init__`` of a package it belongs to (``expert`` re-exports its API
    from submodules; that is not a cycle of the code)."""
    out = {}
    for module, targets in edges.items():
        out[module] = {
            t for t in targets if not t.startswith(module + ".") and not module.startswith(t + ".")
        }
    return out


def test_the_graph_sees_every_module_and_its_imports() -> None:
    edges, _ = _graph()
    assert "expert.milp.highs" in edges and "expert.formulations.exact.closed_form" in edges
    assert "expert.milp.model" in edges["expert.milp.highs"]
    assert "expert.formulations.exact.model" in edges["expert.formulations.exact.closed_form"]
    assert "expert.blocks.mld" in edges["expert.formulations.literature"]
    assert "expert.formulations.literature" in edges["expert.formulations.limetime"]


def test_the_cycle_finder_finds_a_cycle(import_cycles) -> None:
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert import_cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_among_expert_modules(import_cycles) -> None:
    edges, _ = _graph()
    assert import_cycles(_package_parents(edges)) == []


def test_no_private_name_is_imported_across_expert_modules() -> None:
    _, private = _graph()
    assert private == []


def _below(edges: dict[str, set[str]], package: str) -> set[str]:
    """Every expert module that a module of ``package`` imports at top level."""
    return {t for m, ts in edges.items() if m == package or m.startswith(package + ".") for t in ts}


def test_the_layers_of_the_package_point_one_way() -> None:
    """``milp`` (container and runner) ← ``blocks`` ← ``formulations``: the container imports
    no block, a block no formulation, and the thesis's formulations nothing of ``exact``."""
    edges, _ = _graph()
    assert {m for m in edges if m.startswith("expert.blocks.")} >= {
        "expert.blocks.mld",
        "expert.blocks.efficiency",
        "expert.blocks.interval_time",
    }
    assert not {t for t in _below(edges, "expert.milp") if not t.startswith("expert.milp")}
    assert not {t for t in _below(edges, "expert.blocks") if t.startswith("expert.formulations")}
    thesis = _below(edges, "expert.formulations.literature") | _below(
        edges, "expert.formulations.limetime"
    )
    assert not {t for t in thesis if t.startswith("expert.formulations.exact")}
