#!/usr/bin/env python3
"""Checks the workspace's architecture rules (docs/ARCHITECTURE.md) and prints one line per
violation; exit status 1 if there is any.

- Crate dependencies, from `cargo metadata`: each sadp crate depends only on the sadp crates its
  row of the crate table allows (normal dependencies; dev-dependencies may add test doubles).
- Pure rendering: sadp-panes and the sadp crates it depends on reach no plotting crate (plotters,
  image, fonts, rerun).
- No file in app/src over 600 lines.
- No test runs cargo: the Rust and Python tests take the built binaries from `SADP_TEST_BINS`
  (`make test` builds the workspace once).
- One robot factory: outside `#[cfg(test)]` code, app/src opens a backend (`SimRobot::new`,
  `KinematicRobot::new`, `Ur5eRobot::connect`, the UR5e wiring's `connect_with`, `robots::sim()`)
  and wraps one in `Limited::new` only in app/src/robots.rs, where every robot a command drives
  goes behind the safety limits.
- No cycle between the modules of a crate. The module graph is read from the sources: a module
  `a` depends on module `b` when `a` names `crate::b…`, `super::…` or `self::…` paths (in `use`
  items or inline) that resolve to `b`; names re-exported by a parent (`pub use child::X`) resolve
  to the child that defines them. Ownership (`mod b;`) and `#[cfg(test)]` modules are not edges.

    python3 scripts/check_architecture.py [--verbose]
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# crate -> the sadp crates it may depend on (normal dependencies).
ALLOWED: dict[str, set[str]] = {
    "sadp-core": set(),
    "sadp-schemas": set(),
    "sadp-robot": {"sadp-core"},
    "sadp-sim": {"sadp-core", "sadp-robot"},
    "sadp-ur5e": {"sadp-core", "sadp-robot"},
    "sadp-ursim": {"sadp-core", "sadp-robot", "sadp-ur5e", "sadp-sim"},
    "sadp-perception": {"sadp-core", "sadp-robot", "sadp-schemas"},
    "sadp-executor": {"sadp-core", "sadp-robot"},
    "sadp-planner": {"sadp-core"},
    "sadp-policy": {"sadp-core"},
    "sadp-sessions": {"sadp-core", "sadp-schemas"},
    "sadp-labels": {"sadp-core"},
    "sadp-annotate": {"sadp-core"},
    "sadp-panes": {"sadp-core", "sadp-labels"},
    "sadp-tui": None,  # the binary: anything
    "sadp-e2e": None,
}
MAX_APP_LINES = 600
# Pure rendering: these crates and every sadp crate they depend on reach no plotting or image crate.
PURE: set[str] = {"sadp-panes"}
PLOTTING: set[str] = {"plotters", "plotters-bitmap", "image", "ab_glyph", "font-kit", "rerun"}


def pure_rendering(metadata: dict) -> list[str]:
    by_name = {p["name"]: p for p in metadata["packages"]}
    problems = []
    for top in sorted(PURE):
        seen, todo = set(), [top]
        while todo:
            name = todo.pop()
            if name in seen or name not in by_name:
                continue
            seen.add(name)
            for dep in by_name[name]["dependencies"]:
                if dep["kind"] is not None:
                    continue
                if dep["name"] in PLOTTING:
                    via = "" if name == top else f" (through {name})"
                    problems.append(f"{top} depends on {dep['name']}{via}: panes are pure rendering, no plotting crate")
                elif dep["name"] in by_name:
                    todo.append(dep["name"])
    return problems


def crate_rules(metadata: dict) -> list[str]:
    problems = []
    names = {p["name"] for p in metadata["packages"]}
    for pkg in metadata["packages"]:
        name = pkg["name"]
        if name not in ALLOWED:
            problems.append(f"{name}: not in the crate table of scripts/check_architecture.py")
            continue
        allowed = ALLOWED[name]
        if allowed is None:
            continue
        for dep in pkg["dependencies"]:
            if dep["name"] in names and dep["kind"] is None and dep["name"] not in allowed:
                problems.append(f"{name} depends on {dep['name']}, which its row does not allow")
    robot_crates = [p["name"] for p in metadata["packages"]
                    if Path(p["manifest_path"]).resolve().is_relative_to(ROOT / "robot")]
    if len(robot_crates) < 4:
        problems.append(f"only {len(robot_crates)} crates under robot/: {robot_crates}")
    return problems


def app_sizes() -> list[str]:
    out = []
    for f in sorted((ROOT / "app" / "src").rglob("*.rs")):
        n = len(f.read_text().splitlines())
        if n > MAX_APP_LINES:
            out.append(f"{f.relative_to(ROOT)}: {n} lines (over {MAX_APP_LINES})")
    return out


# Backend constructors and the files of app/src (outside test code) allowed to call them.
FACTORY_CALLS: dict[str, set[str]] = {
    r"\bSimRobot::new\(": {"app/src/robots.rs"},
    r"\bKinematicRobot::new\(": {"app/src/robots.rs"},
    r"\bUr5eRobot::connect\(": {"app/src/wiring/ur5e.rs"},
    r"\bur5e::connect_with\(": {"app/src/robots.rs"},
    r"\brobots::sim\(\)": set(),
    r"\bLimited::new\(": {"app/src/robots.rs"},
}


CARGO_CALL = re.compile(r'(?:Command::new\(\s*"cargo"|which\(\s*"cargo"|env::var\(\s*"CARGO"\)|'
                        r'\[\s*"cargo"|\bcargo\b\s*,\s*\*)')


def no_cargo_in_tests(root: Path = ROOT) -> list[str]:
    out = []
    files = [*root.glob("*/tests/**/*.rs"), *root.glob("*/*/tests/**/*.rs"), *root.glob("tests/src/*.rs"),
             *root.glob("tests/python/*.py"), *root.glob("train/tests/*.py")]
    for f in sorted(set(files)):
        # This checker's own test holds a cargo call as its fixture.
        if "target" in f.parts or ".venv" in f.parts or f.name == "test_architecture.py":
            continue
        if CARGO_CALL.search(strip_comments(f.read_text()) if f.suffix == ".rs" else f.read_text()):
            out.append(f"{f.relative_to(root).as_posix()}: runs cargo (tests take the built binaries "
                       "from SADP_TEST_BINS)")
    return out


def without_test_modules(text: str) -> str:
    """The text before the first `#[cfg(test)]` module (test modules close the app's files)."""
    m = re.search(r"#\[cfg\(test\)\]\s*(?:pub(?:\([^)]*\))?\s+)?mod\s", text)
    return text[: m.start()] if m else text


def robot_factory(root: Path = ROOT) -> list[str]:
    out = []
    for f in sorted((root / "app" / "src").rglob("*.rs")):
        rel = f.relative_to(root).as_posix()
        code = strip_comments(without_test_modules(f.read_text()))
        for pattern, allowed in FACTORY_CALLS.items():
            if rel in allowed or (rel == "app/src/robots.rs" and "robots::" in pattern):
                continue
            if re.search(pattern, code):
                call = pattern.replace("\\b", "").replace("\\", "")
                out.append(f"{rel}: calls {call} outside the one robot factory (app/src/robots.rs)")
    return out


# ---- module graph ----------------------------------------------------------------------------

MOD_RE = re.compile(r"^\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+([a-z_][a-z0-9_]*)\s*;", re.M)
CFG_TEST_MOD_RE = re.compile(r"#\[cfg\(test\)\]\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+([a-z_][a-z0-9_]*)")
INLINE_MOD_RE = re.compile(r"^\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+([a-z_][a-z0-9_]*)\s*\{", re.M)
USE_RE = re.compile(r"\buse\s+([^;]+);", re.S)
PATH_RE = re.compile(r"\b((?:crate|super|self)(?:::[A-Za-z_][A-Za-z0-9_]*)+)")
COMMENT_RE = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)


def strip_comments(text: str) -> str:
    # Keep string contents out too: paths inside strings are not dependencies.
    text = re.sub(r'"(?:\\.|[^"\\])*"', '""', text)
    return COMMENT_RE.sub("", text)


class Crate:
    def __init__(self, name: str, root_file: Path):
        self.name = name
        self.files: dict[tuple[str, ...], Path] = {}
        self.children: dict[tuple[str, ...], set[str]] = {}
        self.test_mods: set[tuple[str, ...]] = set()
        self.reexports: dict[tuple[str, ...], dict[str, tuple[str, ...]]] = {}
        self._load((), root_file, root_file.parent)

    def _load(self, path: tuple[str, ...], file: Path, dir_: Path) -> None:
        self.files[path] = file
        text = strip_comments(file.read_text())
        tests = set(CFG_TEST_MOD_RE.findall(text))
        kids = set()
        for m in MOD_RE.findall(text):
            kid = path + (m,)
            if m in tests:
                self.test_mods.add(kid)
            for cand in (dir_ / f"{m}.rs", dir_ / m / "mod.rs"):
                if cand.exists():
                    sub_dir = cand.parent if cand.name == "mod.rs" else dir_ / m
                    self._load(kid, cand, sub_dir)
                    kids.add(m)
                    break
        self.children[path] = kids

    def resolve(self, here: tuple[str, ...], segments: list[str]) -> tuple[str, ...] | None:
        """The module a path names (its deepest module prefix, through re-exports)."""
        if not segments:
            return None
        head, rest = segments[0], segments[1:]
        if head == "crate":
            base: tuple[str, ...] = ()
        elif head == "self":
            base = here
        else:  # super, possibly repeated
            base = here
            while head == "super":
                if not base:
                    return None
                base = base[:-1]
                if not rest:
                    return base
                head, rest = rest[0], rest[1:]
            rest = [head] + rest
        for seg in rest:
            if seg in self.children.get(base, ()):
                base = base + (seg,)
                continue
            target = self.reexports.get(base, {}).get(seg)
            if target is not None:
                base = target
            break
        return base

    def collect_reexports(self) -> None:
        for path, file in self.files.items():
            text = strip_comments(file.read_text())
            table: dict[str, tuple[str, ...]] = {}
            for m in re.finditer(r"\bpub(?:\([^)]*\))?\s+use\s+([^;]+);", text, re.S):
                for full in expand_use(m.group(1)):
                    segs = full.split("::")
                    if segs[0] in self.children.get(path, ()):
                        table[segs[-1]] = path + (segs[0],)
            self.reexports[path] = table
        # A re-export of a re-export points at the child's own source.
        for _ in range(3):
            for path, table in self.reexports.items():
                for name, child in list(table.items()):
                    deeper = self.reexports.get(child, {}).get(name)
                    if deeper is not None:
                        table[name] = deeper

    def edges(self) -> dict[tuple[str, ...], set[tuple[str, ...]]]:
        self.collect_reexports()
        graph: dict[tuple[str, ...], set[tuple[str, ...]]] = {p: set() for p in self.files}
        for path, file in self.files.items():
            if any(path[:i] in self.test_mods for i in range(1, len(path) + 1)):
                continue
            text = strip_comments(file.read_text())
            # Inline `#[cfg(test)] mod tests { … }` bodies: drop from the first such item on.
            cut = re.search(r"#\[cfg\(test\)\]\s*mod\s+[a-z_]+\s*\{", text)
            if cut:
                text = text[: cut.start()]
            paths: list[str] = []
            for m in USE_RE.finditer(text):
                paths.extend(p for p in expand_use(m.group(1))
                             if p.split("::")[0] in ("crate", "super", "self"))
            paths.extend(PATH_RE.findall(USE_RE.sub("", text)))
            for p in paths:
                target = self.resolve(path, p.split("::"))
                if target is None or target == path:
                    continue
                # A module naming its own descendants or ancestors' items it owns is fine only
                # when the target is not an ancestor (child -> parent edges count).
                if target[: len(path)] == path:
                    continue  # parent -> its own child: ownership, not a use edge
                graph[path].add(target)
        return graph


def expand_use(tree: str) -> list[str]:
    """`a::{b, c::{d, e}}` -> [a::b, a::c::d, a::c::e] (aliases and globs dropped)."""
    tree = re.sub(r"\s+as\s+[A-Za-z_][A-Za-z0-9_]*", "", tree)
    tree = re.sub(r"\s+", "", tree)

    def split_top(s: str) -> list[str]:
        out, depth, cur = [], 0, ""
        for ch in s:
            if ch == "," and depth == 0:
                out.append(cur)
                cur = ""
                continue
            depth += ch == "{"
            depth -= ch == "}"
            cur += ch
        if cur:
            out.append(cur)
        return out

    def walk(prefix: str, s: str) -> list[str]:
        if "{" in s:
            i = s.index("{")
            head = s[:i].rstrip(":")
            inner = s[i + 1: s.rindex("}")]
            base = f"{prefix}::{head}" if prefix and head else (prefix or head)
            res = []
            for part in split_top(inner):
                res.extend(walk(base, part))
            return res
        if s.endswith("*"):
            s = s[:-1].rstrip(":")
        if s in ("self", ""):
            return [prefix] if prefix else []
        return [f"{prefix}::{s}" if prefix else s]

    return walk("", tree)


def find_cycles(graph: dict) -> list[list]:
    index, low, on, stack, comps = {}, {}, set(), [], []
    counter = [0]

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
            if len(comp) > 1:
                comps.append(comp)

    sys.setrecursionlimit(10_000)
    for v in graph:
        if v not in index:
            strong(v)
    return comps


def module_cycles(metadata: dict, verbose: bool) -> list[str]:
    problems = []
    for pkg in metadata["packages"]:
        for target in pkg["targets"]:
            if not {"lib", "bin"} & set(target["kind"]):
                continue
            crate = Crate(f"{pkg['name']} ({target['name']})", Path(target["src_path"]))
            graph = crate.edges()
            if verbose:
                n_edges = sum(len(v) for v in graph.values())
                print(f"{crate.name}: {len(graph)} modules, {n_edges} use edges")
            for comp in find_cycles(graph):
                names = sorted("::".join(("crate",) + m) for m in comp)
                problems.append(f"{crate.name}: module cycle between {', '.join(names)}")
    return problems


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--verbose", action="store_true", help="print each crate's module graph size")
    args = ap.parse_args()
    out = subprocess.run(
        ["cargo", "metadata", "--no-deps", "--format-version", "1", "--offline"],
        cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        first = next((l for l in out.stderr.splitlines() if l.strip()), "no output")
        print(f"cargo metadata failed: {first}")
        return 1
    meta = json.loads(out.stdout)
    problems = (crate_rules(meta) + pure_rendering(meta) + app_sizes() + robot_factory() + no_cargo_in_tests()
                + module_cycles(meta, args.verbose))
    for p in problems:
        print(p)
    if not problems:
        print("architecture: crate dependencies, pure panes, app file sizes, the one robot factory and "
              "module graphs are as the map says")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
