"""The import graph (grimp, every import statement: top-level, inside functions and under
``TYPE_CHECKING`` alike): no circle inside ``sim/`` or ``app/``, and the library never imports
the processes built on it (nothing in ``sim/`` imports ``server/`` or ``app/``)."""

from __future__ import annotations

import grimp
import pytest

LIBRARY = "sim"
PROCESSES = ("server", "app")
NO_CIRCLES = ("sim", "app")


@pytest.fixture(scope="module")
def graph() -> grimp.ImportGraph:
    return grimp.build_graph(LIBRARY, *PROCESSES, cache_dir=None)


def circles(graph: grimp.ImportGraph, package: str) -> list[list[str]]:
    """The strongly connected components of more than one module (or a module importing
    itself) among ``package``'s modules, each as its sorted module names (Tarjan's algorithm,
    iterative)."""

    def inside(m: str) -> bool:
        return m == package or m.startswith(package + ".")

    edges = {
        m: sorted(n for n in graph.find_modules_directly_imported_by(m) if inside(n))
        for m in graph.modules
        if inside(m)
    }
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(edges[root]))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(edges[child])))
                elif child in on_stack:
                    low[v] = min(low[v], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == v:
                        break
                if len(component) > 1 or v in edges[v]:
                    found.append(sorted(component))
    return found


def describe(graph: grimp.ImportGraph, component: list[str]) -> str:
    """One circle through the component's first module, with the lines that import."""
    first, rest = component[0], component[1:] or component
    back = min(
        (graph.find_shortest_chain(importer=m, imported=first) or () for m in rest),
        key=len,
    )
    there = graph.find_shortest_chain(importer=first, imported=back[0]) if back else ()
    chain = list(there or (first,)) + list(back[1:])
    lines = []
    for importer, imported in zip(chain, chain[1:], strict=False):
        for d in graph.get_import_details(importer=importer, imported=imported):
            lines.append(f"  {importer}:{d['line_number']}: {d['line_contents']}")
    return " -> ".join(chain) + "\n" + "\n".join(lines)


@pytest.mark.parametrize("package", NO_CIRCLES)
def test_no_import_circle(graph: grimp.ImportGraph, package: str) -> None:
    found = circles(graph, package)
    assert not found, f"import circles in {package}/:\n" + "\n".join(
        describe(graph, c) for c in found
    )


@pytest.mark.parametrize("process", PROCESSES)
def test_the_library_imports_no_process(graph: grimp.ImportGraph, process: str) -> None:
    chain = graph.find_shortest_chains(importer=LIBRARY, imported=process, as_packages=True)
    assert not chain, f"{LIBRARY}/ imports {process}/: " + "; ".join(
        " -> ".join(c) for c in sorted(chain)
    )


def test_the_checks_see_what_they_check(graph: grimp.ImportGraph) -> None:
    """The graph is the project's (not an empty or foreign one), and the circle finder finds
    a circle where there is one."""
    assert {"sim.gate", "sim.gate_kernel", "app.panel", "server.protocol"} <= graph.modules
    assert graph.direct_import_exists(importer="server.protocol", imported="sim.gate")
    looped = grimp.build_graph(LIBRARY, *PROCESSES, cache_dir=None)
    looped.add_import(importer="sim.params", imported="sim.gate")
    assert any({"sim.gate", "sim.params"} <= set(c) for c in circles(looped, "sim"))
