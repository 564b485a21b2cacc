"""Import cycles inside kr6gen/: among the modules' top-level imports (those that run
when a module is imported) there is none; counting the imports inside functions too
(late bindings, still a dependency), none either (KNOWN lists what would remain)."""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "kr6gen"


# module pairs that still reach each other through imports inside functions: none
# (the trig table's proof, kr6gen.verify.trig_table, sits between the interval
# recurrences, kr6gen.verify.rounding, and the bounds that charge its result)
KNOWN: list[list[str]] = []


def import_graph(late: bool = False) -> dict[str, set[str]]:
    mods = {}
    for p in PKG.rglob("*.py"):
        parts = p.relative_to(PKG.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = p
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m, p in mods.items():
        pkg = m if p.name == "__init__.py" else m.rsplit(".", 1)[0]
        tree = ast.parse(p.read_text(encoding="utf-8"))
        for node in (ast.walk(tree) if late else tree.body):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg.split(".")[:len(pkg.split(".")) - node.level + 1]
                    tgt = ".".join(base + ([node.module] if node.module else []))
                else:
                    tgt = node.module or ""
                subs = [f"{tgt}.{a.name}" for a in node.names if f"{tgt}.{a.name}" in mods]
                if len(subs) < len(node.names) and tgt in mods and tgt != m:
                    graph[m].add(tgt)  # a name from the module (or package) itself
                graph[m].update(s for s in subs if s != m)
            elif isinstance(node, ast.Import):
                graph[m].update(a.name for a in node.names if a.name in mods)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of two or more nodes."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles_inside_kr6gen():
    graph = import_graph()
    assert len(graph) > 50 and sum(len(e) for e in graph.values()) > 100  # the parse found edges
    assert cycles(graph) == []


def test_with_the_late_imports_only_the_known_cycles_remain():
    found = cycles(import_graph(late=True))
    assert sorted(found) == KNOWN, found
