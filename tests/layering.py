"""The rings of etc_cosim and the directions its imports may take, checked on a source tree.

Modules are found through the package-dir mapping of pyproject.toml (the same one setuptools
installs by), every import of every module is read with `ast` (inside functions too), and the
internal ones are followed transitively. Three kinds of violation:

- an import from one ring into a ring it may not use (`ALLOWED`);
- an external library reached, directly or through any chain of internal imports, by a ring
  that may not use it (`EXTERNAL`: core, protocol and nodes have allow-lists);
- an import cycle between packages.
"""

from __future__ import annotations

import ast
import tomllib
from fnmatch import fnmatch
from pathlib import Path

# Each ring: the module-name patterns it holds. Every module must fall in exactly one (a module
# named exactly beats a wildcard: the Pinocchio arm is in the core's folder, not its ring).
RINGS: dict[str, tuple[str, ...]] = {
    "facade": ("etc_cosim",),
    "package": ("etc_cosim.plant", "etc_cosim.observer", "etc_cosim.controller"),
    "pinocchio": ("etc_cosim.core.pinocchio_arm",),
    "core": ("etc_cosim.core", "etc_cosim.core.*", "etc_cosim.plant.dynamics",
             "etc_cosim.plant.disturbance", "etc_cosim.plant.sensor",
             "etc_cosim.plant.actuator", "etc_cosim.observer.fxo"),
    "registry": ("etc_cosim.registry",),
    "config": ("etc_cosim.config",),
    "protocol": ("etc_cosim.protocol",),
    "nodes": ("etc_cosim.plant.node", "etc_cosim.plant.trace", "etc_cosim.observer.node",
              "etc_cosim.controller.node"),
    "network": ("etc_cosim.network", "etc_cosim.network.*"),
    "wire": ("etc_cosim.wire", "etc_cosim.wire.*"),
    "security": ("etc_cosim.security", "etc_cosim.security.*"),
    "outputs": ("etc_cosim.outputs", "etc_cosim.outputs.*"),
    "shell": ("etc_cosim.shell", "etc_cosim.shell.*", "etc_cosim.__main__"),
}

# The rings each ring may import (the package inits, which import nothing, are open to all).
# Only the shell imports the nodes; nothing imports the shell.
ALLOWED: dict[str, set[str]] = {
    "facade": {"shell", "config", "registry"},   # the API, loaded on first use (PEP 562)
    "package": set(),
    "pinocchio": {"core"},   # only the shell imports it, to build a scenario's arm
    "core": {"core"},
    "registry": {"core"},    # the plugin classes it loads by name are not imports
    "config": {"core", "registry"},
    "protocol": {"core"},
    "nodes": {"core", "protocol", "nodes"},
    "network": {"core", "network"},
    "wire": {"core", "config", "protocol", "wire"},
    "security": {"protocol", "wire", "security"},
    "outputs": {"core", "config", "protocol", "wire", "outputs"},
    "shell": set(RINGS),
}

ROOT = "etc_cosim"
_PURE = {"__future__", "math", "dataclasses", "typing", "numpy", "functools", "collections",
         "itertools", "enum", "abc"}
# External top-level modules a ring may reach, through its whole import closure (None: any).
EXTERNAL: dict[str, set[str] | None] = {
    "facade": None,
    "package": set(),
    "pinocchio": _PURE | {"pinocchio", "pathlib", "sys"},
    "core": _PURE,
    "registry": _PURE | {"importlib", "inspect", "hashlib", "marshal"},
    "config": _PURE | {"tomllib", "pathlib", "json", "re", "keyword", "importlib", "inspect",
                       "hashlib", "marshal"},
    "protocol": _PURE,
    "nodes": _PURE,
    # pure: virtual time only, no clock, no I/O
    "network": _PURE | {"heapq", "bisect", "fractions", "hashlib"},
    "wire": None,
    "security": None,
    "outputs": None,
    "shell": None,
}


def package_dirs(root: Path) -> dict[str, Path]:
    """The package-dir mapping of pyproject.toml: package name -> folder."""
    with open(root / "pyproject.toml", "rb") as fh:
        mapping = tomllib.load(fh)["tool"]["setuptools"]["package-dir"]
    return {name: root / folder for name, folder in mapping.items()}


def modules(root: Path) -> dict[str, Path]:
    """Every module of the installed package, by dotted name."""
    dirs = package_dirs(root)
    mapped = set(dirs.values())
    out: dict[str, Path] = {}
    for name, folder in dirs.items():
        for path in sorted(folder.rglob("*.py")):
            if any(p in mapped and p != folder for p in path.parents):
                continue   # a folder mapped to a package of its own
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join([name, *parts])] = path
    return out


def ring_of(module: str) -> str | None:
    found = [ring for ring, pats in RINGS.items() if any(fnmatch(module, p) for p in pats)]
    exact = [ring for ring in found if module in RINGS[ring]]
    if len(found) > 1 and len(exact) == 1:   # a module named on its own beats a wildcard
        return exact[0]
    return found[0] if len(found) == 1 else None


def _imported(module: str, path: Path, known: dict[str, Path]) -> set[str]:
    """Names imported by `module`: internal ones as module names, external ones as given."""
    names: set[str] = set()
    is_pkg = path.name == "__init__.py"
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base[:len(base) - node.level + (1 if is_pkg else 0)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names.add(mod)
            names |= {f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in known}
    return names


def _internal(name: str, known: dict[str, Path]) -> list[str]:
    """The internal modules an import of `name` runs: it and every parent package but the root,
    whose API loads only when used (a test checks that importing a ring loads no shell)."""
    parts = name.split(".")
    found = [m for m in (".".join(parts[:i]) for i in range(1, len(parts) + 1)) if m in known]
    return [m for m in found if m != ROOT]


def graph(root: Path) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """(internal imports, external top-level names) of every module."""
    known = modules(root)
    internal: dict[str, set[str]] = {}
    external: dict[str, set[str]] = {}
    for mod, path in known.items():
        names = _imported(mod, path, known)
        internal[mod] = {m for n in names for m in _internal(n, known)} - {mod}
        external[mod] = {n.split(".")[0] for n in names if not _internal(n, known)
                         and n.split(".")[0] != "etc_cosim"}
    return internal, external


def closure(start: str, internal: dict[str, set[str]]) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for m in internal[todo.pop()]:
            if m not in seen:
                seen.add(m)
                todo.append(m)
    return seen


def _package(module: str, known: set[str]) -> str:
    """The sub-package a module belongs to (a package's own __init__ belongs to it); a top-level
    module of etc_cosim is its own."""
    if module.count(".") <= 1 or any(k.startswith(module + ".") for k in known):
        return module
    return module.rsplit(".", 1)[0] if module.rsplit(".", 1)[0] in known else module


def violations(root: Path) -> list[str]:
    internal, external = graph(root)
    out: list[str] = []
    for mod in sorted(internal):
        ring = ring_of(mod)
        if ring is None:
            out.append(f"{mod}: in no ring (or in several): add it to RINGS")
            continue
        for dep in sorted(internal[mod]):
            dep_ring = ring_of(dep)
            if dep_ring not in (None, "package") and dep_ring not in ALLOWED[ring]:
                out.append(f"{mod} ({ring}) imports {dep} ({dep_ring})")
        allowed = EXTERNAL[ring]
        if allowed is not None:
            for m in sorted({mod} | closure(mod, internal)):
                for ext in sorted(external[m] - allowed):
                    via = "" if m == mod else f" through {m}"
                    out.append(f"{mod} ({ring}) reaches {ext}{via}")
    out += [f"import cycle between packages: {' -> '.join(c)}" for c in _cycles(internal)]
    return out


def _cycles(internal: dict[str, set[str]]) -> list[list[str]]:
    """One cycle per strongly connected group of packages (Tarjan)."""
    known = set(internal)
    edges: dict[str, set[str]] = {}
    for mod, deps in internal.items():
        p = _package(mod, known)
        edges.setdefault(p, set())
        edges[p] |= {_package(d, known) for d in deps} - {p}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found
