"""The module import graph of fuzzy_q_ros, sim_node and msg_tools has no cycle.

Every import counts, those under ``if TYPE_CHECKING:`` and inside functions too (grimp's graph): a cycle is a pair
of modules that each need the other, whether at run time or to be read. The strongly connected components of the
graph (Tarjan's algorithm) with more than one module are its cycles.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import grimp

PACKAGES = ("fuzzy_q_ros", "sim_node", "msg_tools")


def cycles(modules: Iterable[str], imported_by: Callable[[str], Iterable[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module, each sorted, of the graph whose edges are
    ``module -> imported_by(module)``; iterative Tarjan, so a deep graph does not hit the recursion limit."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in sorted(modules):
        if root in index:
            continue
        work = [(root, iter(sorted(imported_by(root))))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, successors = work[-1]
            advanced = False
            for successor in successors:
                if successor not in index:
                    index[successor] = low[successor] = len(index)
                    stack.append(successor)
                    on_stack.add(successor)
                    work.append((successor, iter(sorted(imported_by(successor)))))
                    advanced = True
                    break
                if successor in on_stack:
                    low[node] = min(low[node], index[successor])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_cycles_finds_a_circle_and_nothing_in_a_tree():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"d"}}
    assert cycles(edges, edges.__getitem__) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}, {"a": {"b"}, "b": set()}.__getitem__) == []


def test_the_module_import_graph_has_no_cycle():
    graph = grimp.build_graph(*PACKAGES)
    internal = set(graph.modules)
    found = cycles(internal, lambda module: graph.find_modules_directly_imported_by(module) & internal)
    assert not found, "import cycles: " + "; ".join(" <-> ".join(component) for component in found)
