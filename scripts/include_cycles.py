#!/usr/bin/env python3
"""Prints the include cycles of the project's own headers and sources; exit 1 if any.

Parses the `#include "..."` lines of every .hpp/.cpp under core/ grids/ outputs/
analyzer/ (or the folders given as arguments) and checks two graphs:

* files: a.hpp -> b.hpp when a.hpp includes b.hpp;
* modules: a header and its source are one module (core/solvers/ik.hpp + core/solvers/ik.cpp =
  core/solvers/ik), and so are its private headers M_internal.hpp and M_impl.hpp (the
  parts of one component split over several files), with an edge when any file of one includes a file of the other. A cycle here means two
  components need each other (e.g. ik.cpp includes cc_ik.hpp, which includes ik.hpp),
  even when no header includes itself.

Usage: scripts/include_cycles.py [--root DIR] [FOLDER ...]
"""
import argparse
import os
import re
import sys

INCLUDE = re.compile(r'^\s*#\s*include\s*"([^"]+)"')
DEFAULT_FOLDERS = ["core", "grids", "outputs", "analyzer"]


def scan(root, folders):
    """{file: [included project files]} for the files under `folders` (paths from root)."""
    files = {}
    for folder in folders:
        for d, _, names in os.walk(os.path.join(root, folder)):
            for n in sorted(names):
                if n.endswith((".hpp", ".cpp", ".h", ".hpp.in")):
                    path = os.path.relpath(os.path.join(d, n), root)
                    files[path] = []
    for path in files:
        with open(os.path.join(root, path), encoding="utf-8", errors="replace") as f:
            for line in f:
                m = INCLUDE.match(line)
                if m and m.group(1) in files:
                    files[path].append(m.group(1))
    return files


PRIVATE_SUFFIXES = ("_internal", "_impl")  # M_internal.hpp, M_impl.hpp belong to module M


def module_of(path):
    stem = path
    for ext in (".hpp.in", ".hpp", ".cpp", ".h"):
        if path.endswith(ext):
            stem = path[: -len(ext)]
            break
    for suffix in PRIVATE_SUFFIXES:
        if stem.endswith(suffix):
            return stem[: -len(suffix)]
    return stem


def cycles(graph):
    """Elementary cycles, each reported once (Tarjan SCCs, then one cycle per SCC edge
    path found by DFS inside the component; small graphs, so simple is enough)."""
    index, low, on, stack, sccs, counter = {}, {}, set(), [], [], [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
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
            if len(comp) > 1 or v in graph.get(v, ()):
                sccs.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(graph):
        if v not in index:
            strong(v)
    found = []
    for comp in sccs:
        members = set(comp)
        start = comp[0]
        # shortest cycle through `start` inside the component (BFS)
        prev, frontier, seen = {}, [start], {start}
        cyc = None
        while frontier and cyc is None:
            nxt = []
            for v in frontier:
                for w in sorted(graph.get(v, ())):
                    if w not in members:
                        continue
                    if w == start:
                        path = [v]
                        while path[-1] != start:
                            path.append(prev[path[-1]])
                        cyc = list(reversed(path)) + [start]
                        break
                    if w not in seen:
                        seen.add(w)
                        prev[w] = v
                        nxt.append(w)
                if cyc:
                    break
            frontier = nxt
        found.append((comp, cyc))
    return found


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--root", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    ap.add_argument("folders", nargs="*", default=DEFAULT_FOLDERS)
    a = ap.parse_args()
    files = scan(a.root, a.folders)
    file_graph = {f: sorted(set(inc)) for f, inc in files.items()}
    mod_graph = {}
    for f, inc in files.items():
        m = module_of(f)
        mod_graph.setdefault(m, set())
        for g in inc:
            if module_of(g) != m:
                mod_graph[m].add(module_of(g))
    mod_graph = {m: sorted(s) for m, s in mod_graph.items()}
    bad = 0
    for name, graph in (("file", file_graph), ("module", mod_graph)):
        for comp, cyc in cycles(graph):
            bad += 1
            print(f"{name} cycle: {' -> '.join(cyc) if cyc else ', '.join(comp)}")
    print(f"{len(files)} files in {', '.join(a.folders)}: "
          f"{bad} include cycle{'s' if bad != 1 else ''}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
