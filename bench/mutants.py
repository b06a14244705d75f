"""Mutation check of the test suite: `make mutants` (issue 14).

Applies each small wrong change of bench/mutants.toml, one at a time, to a scratch copy of the
repository and runs the suite against it:

1. the mutant's aimed tests (`tests` in the list) with -x: a failure is "killed by aimed";
2. if they pass, the whole suite (tests/, then ../shared/contract when it exists), -x: a
   failure is "killed by other" (a test not aimed at what the mutant breaks), none is
   "SURVIVED".

Before any mutant, the unmutated scratch copy must pass every aimed test (else the baseline
is broken and nothing is reported), and the renderer it imports (in-process and in a
subprocess) must be the scratch copy's. Prints a table (id, what it breaks, status, the
killing test, seconds) and writes a JSON report. Exit status: 0 when every mutant is killed
by an aimed test; 1 when one survives, is killed only by another test, or times out; 2 when
the list or the baseline is broken.

The scratch copy is made once with shutil.copy2 (modification times kept, so Numba's on-disk
cache of the unchanged kernel modules stays valid) and each mutated file is restored after
its run. Numba checks a cached kernel against the time stamp of its own file only, and a
kernel that calls another (resolve.py's bands call raster.py's `raster_band`, every image
kernel inlines vmath.py) carries the callee's code in its cache entry: so a mutant inside a
kernel, or at module level (a constant a kernel reads), first removes the cache entries of
its module and of every module of the package that imports it, directly or not, and they
are put back after its run. (The shading variants need none of this: their names hash the
sources they are built from, variants.kernel_sources(), so a mutant of any of those gets
variants of its own, removed after its run.) Tests run with the venv's python from the
scratch folder, CI=true, PYTHONPATH set to it (so `python -m cli` and the `shadeline`
console script of subprocesses import it too, not the editable install) and
SHADELINE_CACHE_DIR and NUMBA_CACHE_DIR pointing into the scratch area.

    python bench/mutants.py                 # every mutant
    python bench/mutants.py rot_order fog_exp2_as_exp
    python bench/mutants.py --list
"""
import argparse
import ast
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LIST = Path(__file__).resolve().parent / "mutants.toml"
REPORT = ROOT / "out" / "mutants.json"
CONTRACT = ROOT.parent / "shared" / "contract"
# What the scratch copy leaves out (never the kernel caches in __pycache__: they are reused).
EXCLUDE = (".venv", ".git", ".hypothesis", ".pytest_cache", "out", "demo.png", "*.egg-info",
           "build")
FIELDS = {"id", "file", "find", "replace", "breaks", "tests", "pending"}
REQUIRED = FIELDS - {"pending"}
OUTPUT_KEPT = 4000      # characters of pytest's output the report keeps for a bad result
KILLED_AIMED, KILLED_OTHER, SURVIVED, TIMEOUT = (
    "killed by aimed", "killed by other", "SURVIVED", "TIMEOUT")


class MutantError(Exception):
    """The mutant list does not fit the code (exit 2)."""


@dataclass(frozen=True)
class Mutant:
    id: str
    file: str
    find: str
    replace: str
    breaks: str
    tests: tuple = ()
    pending: str = ""


@dataclass
class Result:
    id: str
    breaks: str
    status: str
    killer: str = ""
    seconds: float = 0.0
    aimed: list = field(default_factory=list)
    pending: str = ""
    detail: str = ""
    output: str = ""        # the end of pytest's output where no aimed test killed it


# ---- the list ------------------------------------------------------------------------------

def parse_list(text, where="mutants.toml"):
    """The mutants of a TOML document; MutantError for a malformed entry or a repeated id."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise MutantError(f"{where}: {e}") from None
    entries = data.get("mutant", [])
    if set(data) - {"mutant"} or not isinstance(entries, list):
        raise MutantError(f"{where}: expected only [[mutant]] tables")
    mutants, seen = [], set()
    for i, entry in enumerate(entries):
        name = f"{where}: mutant[{i}]" + (f" ({entry['id']})" if "id" in entry else "")
        missing, unknown = REQUIRED - set(entry), set(entry) - FIELDS
        if missing or unknown:
            raise MutantError(f"{name}: missing {sorted(missing)}, unknown {sorted(unknown)}")
        for key in FIELDS - {"tests"}:
            if key in entry and not isinstance(entry[key], str):
                raise MutantError(f"{name}: {key} must be a string")
        if not (isinstance(entry["tests"], list)
                and all(isinstance(t, str) and t for t in entry["tests"])):
            raise MutantError(f"{name}: tests must be a list of pytest node ids")
        if not re.fullmatch(r"[a-z0-9_]+", entry["id"]):
            raise MutantError(f"{name}: id must be lower-case letters, digits and _")
        if entry["id"] in seen:
            raise MutantError(f"{name}: id used twice")
        if not entry["find"] or entry["find"] == entry["replace"]:
            raise MutantError(f"{name}: find must be non-empty and differ from replace")
        if not entry["tests"] and not entry.get("pending"):
            raise MutantError(f"{name}: no aimed tests (name them, or say which item is pending)")
        seen.add(entry["id"])
        mutants.append(Mutant(**{**entry, "tests": tuple(entry["tests"])}))
    return mutants


def load_list(path=LIST):
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise MutantError(f"{path}: {e.strerror}") from None
    return parse_list(text, Path(path).name)


def apply(source, mutant):
    """`source` with the mutant's snippet replaced; MutantError unless it occurs exactly once."""
    count = source.count(mutant.find)
    if count != 1:
        what = "not found" if count == 0 else f"found {count} times (ambiguous)"
        raise MutantError(f"mutant {mutant.id}: its snippet is {what} in {mutant.file}")
    return source.replace(mutant.find, mutant.replace)


def mutated_source(root, mutant):
    """The mutated text of the mutant's file under `root`, checked to still compile."""
    path = Path(root) / mutant.file
    if not path.is_file():
        raise MutantError(f"mutant {mutant.id}: no file {mutant.file}")
    text = apply(path.read_text(), mutant)
    if path.suffix == ".py":
        try:
            compile(text, str(path), "exec")
        except SyntaxError as e:
            raise MutantError(f"mutant {mutant.id}: the mutated {mutant.file} does not compile: "
                              f"{e}") from None
    return text


def check_list(root, mutants):
    """Every problem of the list against the tree at `root` (empty when it fits)."""
    problems = []
    for m in mutants:
        try:
            mutated_source(root, m)
        except MutantError as e:
            problems.append(str(e))
    return problems


def select(mutants, ids):
    """The mutants named in `ids` (each may be a comma list), in list order; all for none."""
    wanted = [i for arg in ids for i in arg.split(",") if i]
    unknown = sorted(set(wanted) - {m.id for m in mutants})
    if unknown:
        raise MutantError(f"unknown mutant ids {unknown}; `--list` shows them")
    return [m for m in mutants if not wanted or m.id in wanted]


# ---- pytest's output -----------------------------------------------------------------------

_SUMMARY = re.compile(r"^(FAILED|ERROR) (.+?)(?: - .*)?$")


def failures(output):
    """Node ids of the failed tests in pytest's short summary (-rfE); an error (in a
    fixture, or collecting a file) as 'ERROR <node id>'."""
    out = []
    for line in output.splitlines():
        m = _SUMMARY.match(line.strip())
        if m:
            out.append(m.group(2) if m.group(1) == "FAILED" else f"ERROR {m.group(2)}")
    return out


def is_aimed(node, aimed):
    """Whether a failing node id is one of (or a case or a test of) the aimed ids."""
    node = node.removeprefix("ERROR ")
    for a in aimed:
        a = a.rstrip("/")
        if node == a or node.startswith(a + "[") or node.startswith(a + "::"):
            return True
    return False


# ---- the scratch copy ----------------------------------------------------------------------

class Scratch:
    """A copy of the repository in a temporary folder, with its own cache folder."""

    def __init__(self, root=ROOT, keep=False):
        self.root = Path(root)
        self.base = Path(tempfile.mkdtemp(prefix="shadeline-mutants-"))
        self.tree = self.base / "tree"
        self.cache = self.base / "cache"
        self.backup = self.base / "backup"
        self.keep = keep
        shutil.copytree(self.root, self.tree, symlinks=True, copy_function=shutil.copy2,
                        ignore=shutil.ignore_patterns(*EXCLUDE))
        self.cache.mkdir()

    def env(self):
        def first(folder, variable):
            return os.pathsep.join([str(folder)] + [p for p in os.environ.get(
                variable, "").split(os.pathsep) if p])
        env = dict(os.environ, CI="true", SHADELINE_CACHE_DIR=str(self.cache),
                   NUMBA_CACHE_DIR=str(self.cache / "numba"),
                   PYTHONPATH=first(self.tree, "PYTHONPATH"),
                   PATH=first(Path(sys.executable).parent, "PATH"))
        env.pop("HYPOTHESIS_PROFILE", None)
        return env

    def probe(self):
        """Raise unless python, from the scratch folder and from elsewhere, imports the
        scratch copy's renderer and cli."""
        code = "import renderer, cli; print(renderer.__file__); print(cli.__file__)"
        for cwd in (self.tree, self.base):
            r = subprocess.run([sys.executable, "-c", code], cwd=cwd, env=self.env(),
                               capture_output=True, text=True, timeout=120)
            paths = r.stdout.split()
            if r.returncode != 0 or len(paths) != 2 or not all(
                    Path(p).resolve().is_relative_to(self.tree.resolve()) for p in paths):
                raise MutantError(f"the scratch copy is not what python imports (from {cwd}): "
                                  f"{r.stdout.strip() or r.stderr.strip()}")

    def pytest(self, args, timeout):
        """Run pytest in the scratch folder; (returncode or None on timeout, output)."""
        # --assert=plain: pass or fail is all that counts here, and the rewritten asserts'
        # report of two unequal 1000-element sets (difflib) can take longer than the suite.
        cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
               "--assert=plain", "--tb=line", "-rfE", *args]
        try:
            r = subprocess.run(cmd, cwd=self.tree, env=self.env(), capture_output=True,
                               text=True, timeout=timeout)
        except subprocess.TimeoutExpired as e:
            out = e.stdout.decode(errors="replace") if isinstance(e.stdout, bytes) else (
                e.stdout or "")
            return None, out
        finally:
            shutil.rmtree(self.tree / ".hypothesis", ignore_errors=True)
        return r.returncode, r.stdout + r.stderr

    def node_args(self, nodes):
        """Node ids as pytest arguments: ../shared/contract ones as absolute paths."""
        return [str((self.root / n).resolve()) if n.startswith("../") else n for n in nodes]

    def _kernel_caches(self, stems):
        """Numba cache files (.nbi/.nbc) of the modules named by stems, anywhere in the
        scratch tree or its cache folder."""
        found = []
        for top in (self.tree, self.cache):
            for path in top.rglob("*.nb[ic]"):
                if path.name.split(".")[0] in stems:
                    found.append(path)
        return found

    def mutate(self, mutant, text):
        """Write the mutant; move the kernel caches it could make stale to the backup."""
        path = self.tree / mutant.file
        shutil.rmtree(self.backup, ignore_errors=True)
        self.backup.mkdir()
        shutil.copy2(path, self.backup / "source")
        source = path.read_text()
        self._stems = (affected_modules(self.tree, mutant.file)
                       if changes_kernels(source, source.index(mutant.find), mutant.find)
                       else {path.stem})
        for cached in self._kernel_caches(self._stems):
            target = self.backup / "kernels" / cached.relative_to(self.base)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(cached, target)
        self._variants = set((self.cache / "variants").glob("shade_*.py"))
        before = path.stat().st_mtime_ns
        path.write_text(text)
        if path.stat().st_mtime_ns == before:        # Numba keys its cache on the time stamp
            os.utime(path, ns=(before + 10**9, before + 10**9))

    def restore(self, mutant):
        """Put the file, its kernel caches and the cache folder back as they were."""
        path = self.tree / mutant.file
        shutil.copy2(self.backup / "source", path)
        for cached in self._kernel_caches(self._stems):        # what the mutant compiled
            cached.unlink()
        kernels = self.backup / "kernels"
        if kernels.is_dir():
            for saved in kernels.rglob("*"):
                if saved.is_file():
                    target = self.base / saved.relative_to(kernels)
                    target.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(saved, target)
        # Variants the mutant generated, their kernels, and meshes it may have cached.
        for variant in set((self.cache / "variants").glob("shade_*.py")) - self._variants:
            variant.unlink()
            for cached in self._kernel_caches({variant.stem}):
                cached.unlink()
        shutil.rmtree(self.cache / "primitives", ignore_errors=True)

    def close(self):
        if not self.keep:
            shutil.rmtree(self.base, ignore_errors=True)


def _importers(folder, package, stem):
    """Stems of the modules in `folder` (the package `package`) that import module `stem`."""
    pattern = re.compile(rf"from\s+(\.|{package}\.){stem}\s+import|"
                         rf"from\s+(\.|{package})\s+import\s+[^\n]*\b{stem}\b|"
                         rf"import\s+{package}\.{stem}\b")
    return {other.stem for other in folder.glob("*.py")
            if other.stem != stem and pattern.search(other.read_text())}


def affected_modules(tree, file):
    """Stems of the modules whose compiled kernels a change to `file` can change: the file's
    own, and those of the modules of its package that import it, directly or through
    others (Numba's cache does not notice a change in a module a kernel takes constants or
    functions from)."""
    path = Path(tree) / file
    stems, todo = set(), [path.stem]
    while todo:
        stem = todo.pop()
        if stem not in stems:
            stems.add(stem)
            todo.extend(_importers(path.parent, path.parent.name, stem))
    return stems


#: decorators that compile a function (renderer/jit.py's, and Numba's own)
JIT_DECORATORS = {"kernel", "inline_kernel", "linked_inline_kernel", "parallel_kernel",
                  "shading_entry", "njit", "jit",
                  "cfunc", "vectorize", "guvectorize", "intrinsic", "overload"}


def _decorator_name(node):
    while isinstance(node, ast.Call):
        node = node.func
    return node.attr if isinstance(node, ast.Attribute) else getattr(node, "id", "")


def changes_kernels(source, offset, snippet):
    """Whether the text source[offset:offset + len(snippet)] lies where compiled code can
    see it: inside a function a JIT decorator compiles (or a function nested in one), or at
    module level (a constant a kernel reads, a decorator's arguments). A change inside a
    plain Python function or a class body changes no compiled code."""
    first = source.count("\n", 0, offset) + 1
    last = first + snippet.count("\n", 0, len(snippet.rstrip("\n")))
    around = [node for node in ast.walk(ast.parse(source))
              if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))
              and node.lineno <= first and last <= node.end_lineno]
    functions = [node for node in around if not isinstance(node, ast.ClassDef)]
    if not functions:
        return not around
    return any(_decorator_name(d) in JIT_DECORATORS for f in functions for d in f.decorator_list)


# ---- running -------------------------------------------------------------------------------

def split_roots(nodes):
    """Node ids in the repository, and those of ../shared/contract: one pytest run each
    (they have different root folders)."""
    local = [n for n in nodes if not n.startswith("../")]
    outside = [n for n in nodes if n.startswith("../")]
    return [group for group in (local, outside) if group]


def contract_node(node):
    """A node id pytest printed for a ../shared/contract test, as the list names it."""
    prefix = "ERROR " if node.startswith("ERROR ") else ""
    node = node.removeprefix("ERROR ")
    return prefix + "../shared/contract/" + node.split("contract/")[-1]


def run_mutant(scratch, mutant, timeout):
    text = mutated_source(scratch.tree, mutant)
    started = time.perf_counter()
    result = Result(mutant.id, mutant.breaks, SURVIVED, aimed=list(mutant.tests),
                    pending=mutant.pending)
    scratch.mutate(mutant, text)
    try:
        runs = [("aimed", scratch.node_args(group)) for group in split_roots(mutant.tests)]
        runs.append(("suite", ["tests", "--ignore=tests/test_mutants.py"]))  # it checks the list
        if CONTRACT.is_dir():
            runs.append(("contract", [str(CONTRACT)]))
        for kind, args in runs:
            code, output = scratch.pytest(args, timeout)
            if code is None:
                result.status, result.detail = TIMEOUT, f"{kind} run past {timeout} s"
                result.output = output[-OUTPUT_KEPT:]
                break
            if code == 0:
                continue
            if code < 0:
                # Killed by a signal (a segfault in a kernel): whatever test ran then.
                result.status = KILLED_AIMED if kind == "aimed" else KILLED_OTHER
                result.killer = f"the {kind} run crashed (signal {-code})"
                result.output = output[-OUTPUT_KEPT:]
                break
            failed = failures(output)
            if not failed:
                # No failing test named: pytest itself failed (a usage or collection error).
                raise MutantError(f"mutant {mutant.id}: pytest exited {code} in the {kind} run "
                                  f"without a failing test:\n{output[-3000:]}")
            killer = failed[0]
            if kind == "contract" or (kind == "aimed" and args[0].startswith("/")):
                killer = contract_node(killer)
            aimed = kind == "aimed" or is_aimed(killer, mutant.tests)
            result.status = KILLED_AIMED if aimed else KILLED_OTHER
            result.killer = killer
            if not aimed:
                result.output = output[-OUTPUT_KEPT:]
            break
    finally:
        scratch.restore(mutant)
        result.seconds = round(time.perf_counter() - started, 1)
    return result


def baseline(scratch, mutants, timeout):
    """Raise MutantError unless the unmutated copy passes every aimed test."""
    scratch.probe()
    for group in split_roots(sorted({t for m in mutants for t in m.tests})):
        code, output = scratch.pytest(scratch.node_args(group), timeout)
        if code != 0:
            raise MutantError("the baseline is broken: the unmutated copy fails its aimed "
                              f"tests (pytest exit {code}):\n{output[-3000:]}")


def table(results):
    rows = [("id", "breaks", "status", "killed by", "s")]
    for r in results:
        status = r.status + (f" (pending {r.pending})" if r.pending and r.status != KILLED_AIMED
                             else "")
        rows.append((r.id, r.breaks, status, r.killer or r.detail, f"{r.seconds:.0f}"))
    widths = [min(max(len(row[i]) for row in rows), cap) for i, cap in
              enumerate((32, 70, 60, 100, 6))]

    def cell(text, width):
        return text if len(text) <= width else text[:width - 1] + "…"
    lines = ["  ".join(cell(c, w).ljust(w) for c, w in zip(row, widths)).rstrip()
             for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description="Run the suite against each mutant of "
                                                 "bench/mutants.toml.")
    parser.add_argument("ids", nargs="*", help="mutant ids to run (default: all); commas allowed")
    parser.add_argument("--list", action="store_true", help="list the mutants and exit")
    parser.add_argument("--json", type=Path, default=REPORT, help=f"report (default {REPORT})")
    parser.add_argument("--timeout", type=float, default=3600.0,
                        help="seconds per pytest run (default 3600)")
    parser.add_argument("--keep", action="store_true", help="keep the scratch folder")
    args = parser.parse_args(argv)
    results = []
    try:
        mutants = select(load_list(), args.ids)
        if args.list:
            for m in mutants:
                aimed = ", ".join(m.tests) or f"(pending {m.pending})"
                print(f"{m.id:28} {m.file:24} {m.breaks}\n{'':28} aimed: {aimed}")
            return 0
        problems = check_list(ROOT, mutants)
        if problems:
            raise MutantError("the mutant list does not fit the code:\n  " + "\n  ".join(problems))
        scratch = Scratch(keep=args.keep)
        try:
            print(f"scratch copy: {scratch.tree}", flush=True)
            baseline(scratch, mutants, args.timeout)
            print(f"baseline: the unmutated copy passes the aimed tests; {len(mutants)} "
                  "mutants", flush=True)
            for m in mutants:
                r = run_mutant(scratch, m, args.timeout)
                results.append(r)
                print(f"{r.id}: {r.status} {r.killer or r.detail} ({r.seconds:.0f} s)",
                      flush=True)
        finally:
            scratch.close()
    except MutantError as e:
        if results:
            print("\n" + table(results), file=sys.stderr)
        print(f"error: {e}", file=sys.stderr)
        return 2
    print()
    print(table(results))
    bad = [r for r in results if r.status != KILLED_AIMED]
    print(f"\n{len(results) - len(bad)} of {len(results)} mutants killed by an aimed test"
          + (f"; not: {', '.join(r.id for r in bad)}" if bad else ""))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"mutants": [asdict(r) for r in results],
                                     "killed_by_aimed": len(results) - len(bad),
                                     "total": len(results)}, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
