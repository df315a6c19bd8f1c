"""env-core's modules import one way: no module imports one that imports it back.

The dependency picture is read from the source: every ``use`` tree (groups expanded) and every
qualified path (``crate::…``, ``super::…``, ``self::…``) of ``env-core/src/**/*.rs`` outside
comments and strings, resolved to the module that defines the name, re-exports (``pub use``,
also ``pub use x::*``) followed to their source. An arrow A → B means code in A names an item of
B. The checked units are the top-level modules (``params``, ``body``, ``sim``, ``metrics``,
``analysis``, ``env``, ``optimize``, ...) and, inside ``optimize`` and ``env``, their
submodules. Unit tests inside a module count as that module's code. A cycle fails the test with
the arrows that close it, each with the file, line and path that makes it. ARCHITECTURE.md draws
the picture.
"""

from __future__ import annotations

import re
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import pytest

from e2e_support import ROOT

SRC = ROOT / "env-core" / "src"
# Packages whose submodules must not import each other in a cycle either.
CHECKED_WITHIN = ("optimize", "env")

Module = tuple[str, ...]


@dataclass(frozen=True)
class Arrow:
    """Code in module ``source`` names ``path``, which resolves into module ``target``."""

    source: Module
    target: Module
    file: str
    line: int
    path: str


RAW_STRING = re.compile(r'b?r(#*)"')
CHAR = re.compile(r"'(?:\\[^']{1,10}|[^'\\\n])'")


def blank_comments_and_strings(code: str) -> str:
    """``code`` with comments, string and char literals replaced by spaces (newlines kept, so
    line numbers stay)."""
    out: list[str] = []
    i, n = 0, len(code)

    def blank(text: str) -> None:
        out.append("".join("\n" if c == "\n" else " " for c in text))

    while i < n:
        c = code[i]
        if code.startswith("//", i):
            j = code.find("\n", i)
            j = n if j < 0 else j
            blank(code[i:j])
            i = j
        elif code.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if code.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif code.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            blank(code[i:j])
            i = j
        elif raw := RAW_STRING.match(code, i):
            if i and (code[i - 1].isalnum() or code[i - 1] == "_"):
                out.append(c)
                i += 1
                continue
            end = code.find('"' + raw.group(1), raw.end())
            j = n if end < 0 else end + 1 + len(raw.group(1))
            blank(code[i:j])
            i = j
        elif c == '"':
            j = i + 1
            while j < n and code[j] != '"':
                j += 2 if code[j] == "\\" else 1
            blank(code[i:j + 1])
            i = j + 1
        elif ch := CHAR.match(code, i):
            blank(ch.group(0))
            i = ch.end()
        else:
            out.append(c)
            i += 1
    return "".join(out)


def module_of(path: Path, src: Path) -> Module:
    parts = path.relative_to(src).with_suffix("").parts
    if parts[-1] in ("lib", "mod"):
        parts = parts[:-1]
    return tuple(parts)


def expand_use_tree(tree: str) -> list[tuple[list[str], str]]:
    """The paths of a ``use`` tree (``a::{b, c::{d as e, self}, *}``) as (segments, the name
    it binds); ``self`` in a group names the group's prefix; a glob binds ``*``."""
    tree = re.sub(r"\s+", "", re.sub(r"\s+as\s+", "@", tree))
    results: list[tuple[list[str], str]] = []

    def walk(prefix: list[str], text: str) -> None:
        depth, start, parts = 0, 0, []
        for k, c in enumerate(text):
            if c == "{":
                depth += 1
            elif c == "}":
                depth -= 1
            elif c == "," and depth == 0:
                parts.append(text[start:k])
                start = k + 1
        parts.append(text[start:])
        for part in filter(None, parts):
            brace = part.find("{")
            if brace >= 0:
                head = [s for s in part[:brace].split("::") if s]
                walk(prefix + head, part[brace + 1:part.rindex("}")])
                continue
            path, _, alias = part.partition("@")
            segs = [s for s in path.split("::") if s]
            if segs and segs[-1] == "self":
                segs = segs[:-1]
            full = prefix + segs
            results.append((full, alias or (full[-1] if full else "")))

    walk([], tree)
    return results


USE = re.compile(r"\b(pub(?:\([^)]*\))?\s+)?use\s+([^;]+);")
QUALIFIED = re.compile(r"(?<![\w$])(?:\$?crate|super|self)(?:::(?:super|\w+))+")
INLINE_MOD = re.compile(r"\bmod\s+(\w+)\s*\{")
DEFINITION = re.compile(
    r"^\s*pub(?:\([^)]*\))?\s+(?:const\s+fn|unsafe\s+fn|async\s+fn|fn|struct|enum|const|static|"
    r"type|trait|mod|union|use)\s+(\w+)", re.MULTILINE)


@dataclass
class Source:
    module: Module
    file: str
    code: str  # comments and strings blanked
    # (start offset, end offset, inline module path) of every inline `mod x { ... }`
    scopes: list[tuple[int, int, Module]]

    def module_at(self, offset: int) -> Module:
        inner = self.module
        for start, end, mod in self.scopes:
            if start <= offset < end and len(mod) > len(inner):
                inner = mod
        return inner


def inline_scopes(code: str, module: Module) -> list[tuple[int, int, Module]]:
    """Where each inline ``mod name { ... }`` of a file starts and ends, and its module path
    (the enclosing inline modules' names, then its own)."""
    spans: list[tuple[int, int, str]] = []
    for m in INLINE_MOD.finditer(code):
        depth, j = 1, m.end()
        while j < len(code) and depth:
            depth += {"{": 1, "}": -1}.get(code[j], 0)
            j += 1
        spans.append((m.start(), j, m.group(1)))
    return [(start, end, module + tuple(name for s, e, name in spans if s <= start and end <= e))
            for start, end, _ in spans]


class Tree:
    """The modules of a crate's ``src`` with their re-exports and definitions."""

    def __init__(self, src: Path, skip: tuple[str, ...] = ("bin",)):
        self.src = src
        self.sources: list[Source] = []
        for path in sorted(src.rglob("*.rs")):
            rel = path.relative_to(src)
            if rel.parts[0] in skip:
                continue
            code = blank_comments_and_strings(path.read_text())
            module = module_of(path, src)
            self.sources.append(Source(module, str(rel), code, inline_scopes(code, module)))
        self.modules: set[Module] = {s.module for s in self.sources}
        for s in self.sources:
            self.modules.update(mod for _, _, mod in s.scopes)
        self.reexports: dict[Module, dict[str, list[str]]] = defaultdict(dict)
        self.globs: dict[Module, list[list[str]]] = defaultdict(list)
        self.defined: dict[Module, set[str]] = defaultdict(set)
        for s in self.sources:
            self.defined[s.module].update(DEFINITION.findall(s.code))
            for m in USE.finditer(s.code):
                if not m.group(1):
                    continue
                here = s.module_at(m.start())
                for segs, name in expand_use_tree(m.group(2)):
                    if name == "*":
                        self.globs[here].append(segs[:-1])
                    else:
                        self.reexports[here][name] = segs

    def resolve(self, here: Module, segs: list[str], seen: frozenset = frozenset()) -> Module | None:
        """The module that defines what ``segs`` names from module ``here`` (None: another
        crate, a local name or a macro)."""
        if not segs:
            return None
        base: Module
        if segs[0] in ("crate", "$crate"):
            base, rest = (), segs[1:]
        elif segs[0] in ("super", "self"):
            base, rest = here, list(segs)
            while rest and rest[0] in ("super", "self"):
                base = base[:-1] if rest[0] == "super" else base
                rest = rest[1:]
        elif here + (segs[0],) in self.modules:
            base, rest = here, segs  # a child module, named without `self::` (2018 paths)
        else:
            return None
        while rest and base + (rest[0],) in self.modules:
            base, rest = base + (rest[0],), rest[1:]
        if not rest or rest == ["*"]:
            return base
        return self.resolve_name(base, rest[0], seen)

    def resolve_name(self, module: Module, name: str, seen: frozenset) -> Module:
        if (module, name) in seen:
            return module
        seen = seen | {(module, name)}
        target = self.reexports.get(module, {}).get(name)
        if target is not None:
            found = self.resolve(module, target, seen)
            return module if found is None else found
        if name not in self.defined.get(module, set()):
            for glob in self.globs.get(module, []):
                source = self.resolve(module, glob + ["*"], seen)
                if source is not None and source != module and (
                        name in self.defined.get(source, set())
                        or name in self.reexports.get(source, {})):
                    return self.resolve_name(source, name, seen)
        return module

    def arrows(self) -> list[Arrow]:
        found: list[Arrow] = []
        for s in self.sources:
            spans = []
            for m in USE.finditer(s.code):
                here = s.module_at(m.start())
                line = s.code.count("\n", 0, m.start()) + 1
                spans.append((m.start(), m.end()))
                for segs, _ in expand_use_tree(m.group(2)):
                    target = self.resolve(here, segs)
                    if target is not None:
                        found.append(Arrow(here, target, s.file, line, "::".join(segs)))
            for m in QUALIFIED.finditer(s.code):
                if any(a <= m.start() < b for a, b in spans):
                    continue
                here = s.module_at(m.start())
                target = self.resolve(here, m.group(0).split("::"))
                if target is not None:
                    line = s.code.count("\n", 0, m.start()) + 1
                    found.append(Arrow(here, target, s.file, line, m.group(0)))
        return found


def unit(module: Module, package: Module) -> Module | None:
    """The checked unit of ``module`` inside ``package`` (``()`` = the crate's top level):
    the package's child that contains it, or None outside the package or at its root."""
    if module[:len(package)] != package or len(module) <= len(package):
        return None
    return module[:len(package) + 1]


def graph(arrows: list[Arrow], package: Module = ()) -> dict[Module, dict[Module, Arrow]]:
    g: dict[Module, dict[Module, Arrow]] = defaultdict(dict)
    for a in arrows:
        s, t = unit(a.source, package), unit(a.target, package)
        if s is not None and t is not None and s != t:
            g[s].setdefault(t, a)
    return g


def cycles(g: dict[Module, dict[Module, Arrow]]) -> list[list[Arrow]]:
    """One cycle (as its arrows) per strongly connected component of more than one unit."""
    index: dict[Module, int] = {}
    low: dict[Module, int] = {}
    stack: list[Module] = []
    on: set[Module] = set()
    comps: list[list[Module]] = []

    def visit(v: Module) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in g.get(v, {}):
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
                comps.append(comp)

    for v in sorted(set(g) | {w for ws in g.values() for w in ws}):
        if v not in index:
            visit(v)
    found = []
    for comp in comps:
        start, members = min(comp), set(comp)
        # Shortest way from `start` back to itself inside the component.
        paths = {w: [g[start][w]] for w in g[start] if w in members}
        frontier = list(paths)
        while start not in paths:
            nxt = []
            for v in frontier:
                for w, arrow in g.get(v, {}).items():
                    if w in members and w not in paths:
                        paths[w] = paths[v] + [arrow]
                        nxt.append(w)
            frontier = nxt
        found.append(paths[start])
    return found


def describe(cycle: list[Arrow], package: Module) -> str:
    def name(m: Module) -> str:
        return "::".join(unit(m, package) or m)

    return "  " + name(cycle[0].source) + "".join(
        f"\n    -> {name(a.target)}   ({a.file}:{a.line} `{a.path}`)" for a in cycle)


def check_acyclic(src: Path, package: Module) -> None:
    found = cycles(graph(Tree(src).arrows(), package))
    if found:
        where = "::".join(package) or "env-core"
        pytest.fail(f"{len(found)} import cycle(s) between the modules of {where}:\n"
                    + "\n".join(describe(c, package) for c in found))


def test_the_reader_sees_the_arrows_every_layering_has() -> None:
    """Guards the reader itself: a parser that found no arrows would pass every cycle test."""
    arrows = Tree(SRC).arrows()
    top = graph(arrows)
    for source, target in [("sim", "body"), ("sim", "params"), ("env", "sim"),
                           ("optimize", "params"), ("analysis", "sim")]:
        assert (target,) in top.get((source,), {}), f"no arrow {source} -> {target}"
    optimize = graph(arrows, ("optimize",))
    assert ("optimize", "cmaes") in optimize[("optimize", "run")]
    env = graph(arrows, ("env",))
    assert ("env", "single") in env[("env", "batch")]


def test_no_cycle_between_the_top_level_modules() -> None:
    check_acyclic(SRC, ())


@pytest.mark.parametrize("package", CHECKED_WITHIN)
def test_no_cycle_between_the_submodules_of(package: str) -> None:
    check_acyclic(SRC, (package,))


def test_a_cycle_is_reported_with_the_arrows_that_close_it(tmp_path: Path) -> None:
    """Every way of naming a module makes an arrow: grouped imports, `super::`, a re-export
    followed to its source, a fully qualified path in code."""
    files = {
        "lib.rs": "pub mod a;\npub mod b;\npub mod c;\npub use c::Gamma;\n",
        "a.rs": "use crate::b::{self, Beta as B};\n// use crate::c::Gamma;\n",
        "b/mod.rs": "mod inner;\npub use inner::Beta;\n",
        "b/inner.rs": "use super::super::Gamma;\npub struct Beta;\n",
        "c.rs": "pub struct Gamma;\nfn f() -> u8 { let _s = \"crate::b::x\"; crate::a::g() }\n",
    }
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    arrows = Tree(tmp_path).arrows()
    top = graph(arrows)
    assert set(top) == {("a",), ("b",), ("c",)}
    assert set(top[("a",)]) == {("b",)}, "the commented import is not an arrow"
    assert set(top[("b",)]) == {("c",)}, "super::super::Gamma is c's, through lib.rs"
    assert set(top[("c",)]) == {("a",)}, "the string is not an arrow, the path in code is"
    found = cycles(top)
    assert len(found) == 1 and len(found[0]) == 3
    text = describe(found[0], ())
    assert "a\n    -> b" in text and "-> c" in text and "c.rs:2 `crate::a::g`" in text, text
    with pytest.raises(pytest.fail.Exception, match="import cycle"):
        check_acyclic(tmp_path, ())
