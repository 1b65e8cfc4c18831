#!/usr/bin/env python3
"""Lists the cycles of `use` imports between the Rust files of each crate of the workspace, and exits 1
if there is any.

A file imports another when it names an item of it in a `use` path (`crate::`, `super::`, `self::` or a
child module) or in a `crate::a::b` path in its code. A `pub use` (or `pub(crate) use`) is a re-export,
a facade's list of names: it is followed to the file that defines the name, and is not an import. A
glob import (`use super::*`) names nothing and is not read. Test modules (`#[cfg(test)] mod ...` to the end of a file) and `tests/` are not read. Written
by hand: the cargo tools that draw module graphs need rust-analyzer, a long build for one check.
Usage: python3 .ci/import_cycles.py [WORKSPACE_DIR]
"""
import re
import sys
from pathlib import Path

root = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
crates = [p.parent for p in sorted(root.glob("crates/*/Cargo.toml"))] + [root]


def module_files(src):
    """Module path (tuple) -> file, for every .rs file under src (lib.rs/main.rs is the root)."""
    mods = {}
    for f in src.rglob("*.rs"):
        rel = f.relative_to(src).with_suffix("").parts
        if rel[-1] in ("lib", "main", "mod"):
            rel = rel[:-1]
        mods[tuple(rel)] = f
    return mods


def code_of(f):
    text = f.read_text()
    cut = re.search(r"#\[cfg\(test\)\]\s*(pub(\(crate\))?\s+)?mod\s+\w+\s*\{", text)
    text = text[: cut.start()] if cut else text
    text = re.sub(r"//[^\n]*", "", text)
    return text


USE = re.compile(r"(\bpub(?:\([^)]*\))?\s+)?\buse\s+([^;]+);")


def use_paths(text):
    """Every path this file imports (not its re-exports), expanded: `use a::{b, c::d}` gives a::b and
    a::c::d."""
    out = []
    for m in USE.finditer(text):
        if not m.group(1):
            out.extend(p for p in expand(m.group(2).replace("\n", " ")) if not p.endswith("*"))
    for m in re.finditer(r"\bcrate(::\w+)+", USE.sub("", text)):
        out.append(m.group(0))
    return out


def reexport_paths(text):
    """Every path of this file's `pub use` re-exports."""
    return [p for m in USE.finditer(text) if m.group(1) for p in expand(m.group(2).replace("\n", " "))]


def expand(tree):
    tree = tree.strip()
    i = tree.find("{")
    if i < 0:
        return [re.sub(r"\s+as\s+\w+$", "", tree).strip()]
    prefix, inner = tree[:i], tree[i + 1 : tree.rfind("}")]
    parts, depth, cur = [], 0, ""
    for ch in inner:
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
            continue
        depth += ch == "{"
        depth -= ch == "}"
        cur += ch
    parts.append(cur)
    return [p for part in parts if part.strip() for p in expand(prefix + part.strip())]


def resolve(mods, reexports, here, path, seen=0):
    """The file that defines the item `path` names, seen from module `here`; None outside the crate."""
    segs = [s for s in path.split("::") if s]
    if not segs:
        return None
    if segs[0] == "crate":
        base, segs = (), segs[1:]
    elif segs[0] == "super":
        base = here
        while segs and segs[0] == "super":
            base, segs = base[:-1], segs[1:]
    elif segs[0] == "self":
        base, segs = here, segs[1:]
    elif here + (segs[0],) in mods:
        base = here
    else:
        return None
    mod = base
    while segs and mod + (segs[0],) in mods:
        mod, segs = mod + (segs[0],), segs[1:]
    if segs and segs[0] != "self" and seen < 8:
        target = reexports.get(mod, {}).get(segs[0])
        if target:
            return resolve(mods, reexports, mod, target, seen + 1) or mods.get(mod)
    return mods.get(mod)


def cycles_of(crate):
    src = crate / "src"
    if not src.is_dir():
        return []
    mods = module_files(src)
    texts = {m: code_of(f) for m, f in mods.items()}
    reexports = {}
    for m, text in texts.items():
        for p in reexport_paths(text) + use_paths(text):
            name = p.split("::")[-1]
            reexports.setdefault(m, {}).setdefault(name, p)
    edges = {f: set() for f in mods.values()}
    names = {}
    for m, text in texts.items():
        for p in use_paths(text):
            target = resolve(mods, reexports, m, p)
            if target and target != mods[m]:
                edges[mods[m]].add(target)
                names.setdefault((mods[m], target), set()).add(p.split("::")[-1])
    # Tarjan's strongly connected components.
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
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
                ties = [
                    f"    {a.relative_to(root)} -> {b.relative_to(root)}: {', '.join(sorted(names[(a, b)]))}"
                    for a in sorted(comp)
                    for b in sorted(edges[a])
                    if b in comp
                ]
                out.append((sorted(comp), ties))

    sys.setrecursionlimit(10000)
    for v in edges:
        if v not in index:
            visit(v)
    return out


found = [c for crate in crates for c in cycles_of(crate)]
for files, ties in found:
    print("cycle: " + " <-> ".join(str(f.relative_to(root)) for f in files))
    print("\n".join(ties))
print(f"{len(found)} import cycles between files in {len(crates)} crates")
sys.exit(1 if found else 0)
