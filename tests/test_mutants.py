"""bench/mutants.py, the `make mutants` tool: its list, snippet matching and bookkeeping (no
suite runs here), and that every mutant of bench/mutants.toml still fits the code."""
import os
import textwrap
from pathlib import Path

import pytest

from bench import mutants
from bench.mutants import Mutant, MutantError

ROOT = Path(__file__).resolve().parent.parent


def mutant(**fields):
    base = dict(id="m", file="a.py", find="x = 1", replace="x = 2", breaks="x", tests=("t",))
    return Mutant(**{**base, **fields})


ENTRY = """
[[mutant]]
id = "{id}"
file = "renderer/shade.py"
find = 'a'
replace = 'b'
breaks = "what"
tests = ["tests/test_shade.py"]
"""


# ---- the committed list ------------------------------------------------------------------------

def test_every_mutant_of_the_list_matches_exactly_once_in_the_tree():
    listed = mutants.load_list()
    assert len(listed) >= 20
    assert mutants.check_list(ROOT, listed) == []


def test_every_aimed_test_of_the_list_exists():
    # An aimed node id names a test function (or one of its cases) defined in its file.
    for m in mutants.load_list():
        assert m.tests or m.pending, m.id
        for node in m.tests:
            path, _, name = node.partition("::")
            assert (ROOT / path).is_file(), (m.id, node)
            function = name.split("[")[0].split("::")[-1]
            if function:
                assert f"def {function}(" in (ROOT / path).read_text(), (m.id, node)


# ---- snippets ----------------------------------------------------------------------------------

def test_apply_replaces_the_one_occurrence():
    assert mutants.apply("a = 0\nx = 1\n", mutant()) == "a = 0\nx = 2\n"


def test_a_missing_snippet_is_an_error():
    with pytest.raises(MutantError, match=r"mutant m: its snippet is not found in a\.py"):
        mutants.apply("x = 3\n", mutant())


def test_an_ambiguous_snippet_is_an_error():
    with pytest.raises(MutantError, match="found 2 times"):
        mutants.apply("x = 1\nx = 1\n", mutant())


def test_whitespace_is_part_of_the_snippet():
    with pytest.raises(MutantError, match="not found"):
        mutants.apply("x  = 1\n", mutant())


def test_check_list_reports_every_problem(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\ny = 1\ny = 1\n")
    listed = [mutant(id="ok"), mutant(id="gone", find="z = 1"), mutant(id="twice", find="y = 1"),
              mutant(id="broken", replace="x = (("), mutant(id="nofile", file="b.py")]
    problems = mutants.check_list(tmp_path, listed)
    assert len(problems) == 4
    for word, problem in zip(("gone: its snippet is not found", "twice: its snippet is found 2",
                              "broken: the mutated a.py does not compile", "nofile: no file b.py"),
                             problems):
        assert word in problem, problem


# ---- the list's format -------------------------------------------------------------------------

def test_parse_list_reads_literal_snippets():
    text = textwrap.dedent("""
        [[mutant]]
        id = "one"
        file = "renderer/x.py"
        find = '''    if a:
                return "b\\\\n"
        '''
        replace = 'pass'
        breaks = "it"
        tests = ["tests/test_x.py::test_y[1]"]
        pending = "item 1"
        """)
    [m] = mutants.parse_list(text)
    assert m.find == '    if a:\n        return "b\\\\n"\n'
    assert m.tests == ("tests/test_x.py::test_y[1]",) and m.pending == "item 1"


@pytest.mark.parametrize("text, message", [
    (ENTRY.format(id="a") + ENTRY.format(id="a"), "id used twice"),
    (ENTRY.format(id="Bad-Id"), "id must be"),
    (ENTRY.format(id="a").replace('breaks = "what"\n', ""), "missing ['breaks']"),
    (ENTRY.format(id="a") + "colour = 'red'\n", "unknown ['colour']"),
    (ENTRY.format(id="a").replace("replace = 'b'", "replace = 'a'"), "differ from replace"),
    (ENTRY.format(id="a").replace('["tests/test_shade.py"]', "[]"), "no aimed tests"),
    (ENTRY.format(id="a").replace('["tests/test_shade.py"]', '"tests/test_shade.py"'),
     "tests must be a list"),
    ("[mutants]\n", "only [[mutant]] tables"),
    ("[[mutant]\n", "mutants.toml"),
])
def test_parse_list_refuses_a_malformed_entry(text, message):
    with pytest.raises(MutantError) as info:
        mutants.parse_list(text)
    assert message in str(info.value)


def test_a_missing_list_is_an_error(tmp_path):
    with pytest.raises(MutantError, match="no.toml"):
        mutants.load_list(tmp_path / "no.toml")


def test_a_pending_mutant_may_have_no_aimed_test_yet():
    text = ENTRY.format(id="a").replace('["tests/test_shade.py"]', "[]") + 'pending = "item 1"\n'
    [m] = mutants.parse_list(text)
    assert m.tests == () and m.pending == "item 1"


def test_select_keeps_list_order_and_refuses_unknown_ids():
    listed = [mutant(id=i) for i in ("a", "b", "c")]
    assert [m.id for m in mutants.select(listed, [])] == ["a", "b", "c"]
    assert [m.id for m in mutants.select(listed, ["c,a"])] == ["a", "c"]
    assert [m.id for m in mutants.select(listed, ["c", "b"])] == ["b", "c"]
    with pytest.raises(MutantError, match=r"\['x'\]"):
        mutants.select(listed, ["a,x"])


# ---- pytest's output ---------------------------------------------------------------------------

def test_failures_are_read_from_the_short_summary():
    output = textwrap.dedent("""\
        ....F
        /tmp/x/tests/test_a.py:12: AssertionError
        =========================== short test summary info ============================
        FAILED tests/test_a.py::test_b[0.5-linear] - assert 1 == 2
        ERROR tests/test_c.py - ImportError: nope
        FAILED tests/test_a.py::test_d
        !!!!!!!!!!!!!!!!!!!!!!!!!! stopping after 1 failures !!!!!!!!!!!!!!!!!!!!!!!!!!!
        1 failed, 4 passed in 1.00s
        """)
    assert mutants.failures(output) == ["tests/test_a.py::test_b[0.5-linear]",
                                        "ERROR tests/test_c.py", "tests/test_a.py::test_d"]
    assert mutants.failures("5 passed in 1.0s\n") == []


@pytest.mark.parametrize("node, aimed, want", [
    ("tests/test_a.py::test_b", ["tests/test_a.py::test_b"], True),
    ("tests/test_a.py::test_b[3]", ["tests/test_a.py::test_b"], True),
    ("tests/test_a.py::test_b", ["tests/test_a.py"], True),
    ("tests/test_a.py::test_bc", ["tests/test_a.py::test_b"], False),
    ("tests/test_a.py::test_b[2]", ["tests/test_a.py::test_b[3]"], False),
    ("ERROR tests/test_a.py::test_b", ["tests/test_a.py::test_b"], True),
    ("tests/test_x.py::test_b", [], False),
])
def test_is_aimed(node, aimed, want):
    assert mutants.is_aimed(node, aimed) is want


def test_contract_node_ids_are_named_as_the_list_names_them():
    assert (mutants.contract_node("test_contract.py::test_x[1]")
            == "../shared/contract/test_contract.py::test_x[1]")
    assert (mutants.contract_node("../../work/shared/contract/test_contract.py::test_x")
            == "../shared/contract/test_contract.py::test_x")
    assert mutants.split_roots(["tests/a.py", "../shared/contract/b.py", "tests/c.py"]) == [
        ["tests/a.py", "tests/c.py"], ["../shared/contract/b.py"]]


# ---- the scratch copy --------------------------------------------------------------------------

def test_affected_modules_are_the_file_and_its_importers(tmp_path):
    pkg = tmp_path / "renderer"
    pkg.mkdir()
    (pkg / "pack.py").write_text("A = 1\n")
    (pkg / "shade.py").write_text("from renderer.pack import (\n    A)\n")
    (pkg / "raster.py").write_text("from .jit import kernel\n")
    (pkg / "pipeline.py").write_text("from . import clip, pack, raster\n")
    (pkg / "other.py").write_text("import renderer.package\npacked = 1\n")
    assert mutants.affected_modules(tmp_path, "renderer/pack.py") == {"pack", "shade",
                                                                     "pipeline"}
    assert mutants.affected_modules(tmp_path, "renderer/raster.py") == {"raster", "pipeline"}


def test_affected_modules_follow_importers_of_importers(tmp_path):
    # resolve's kernels call raster's, which inline clip's: a change in clip.py makes the
    # cached kernels of all three stale.
    pkg = tmp_path / "renderer"
    pkg.mkdir()
    (pkg / "clip.py").write_text("X = 1\n")
    (pkg / "raster.py").write_text("from . import clip\n")
    (pkg / "resolve.py").write_text("from .raster import raster_band\n")
    (pkg / "srgb.py").write_text("from .jit import kernel\n")
    assert mutants.affected_modules(tmp_path, "renderer/clip.py") == {"clip", "raster",
                                                                     "resolve"}


SOURCE = textwrap.dedent("""\
    import numpy as np
    from .jit import inline_kernel, kernel

    LIMIT = 3


    @kernel
    def twice(x):
        def inner(y):
            return y + 1
        return 2 * x


    @inline_kernel
    def thrice(x):
        return 3 * x


    @functools.lru_cache()
    def table():
        return np.arange(LIMIT)


    class Error(Exception):
        code = 2
    """)


@pytest.mark.parametrize("snippet, compiled", [
    ("LIMIT = 3", True),                 # module level: a kernel may read it
    ("return 2 * x", True),              # in a @kernel
    ("return y + 1", True),              # nested in one
    ("return 3 * x", True),              # in an @inline_kernel
    ("return np.arange(LIMIT)", False),  # plain Python, whatever decorates it
    ("code = 2", False),                 # a class body
    ("def table():\n    return", False),
])
def test_changes_kernels_tells_compiled_code_from_plain_python(snippet, compiled):
    assert mutants.changes_kernels(SOURCE, SOURCE.index(snippet), snippet) is compiled


def test_the_committed_mutants_of_plain_python_leave_other_modules_caches_alone():
    # pack.py's mutants change what pack_lights computes, not a kernel: no other module's
    # compiled kernels can depend on them. raster.py's change a kernel resolve.py calls.
    listed = {m.id: m for m in mutants.load_list()}
    for name, compiled in (("area_sample_weight", False), ("fog_start_end", False),
                           ("top_left_inverted", True), ("zero_pow_zero", True)):
        m = listed[name]
        source = (ROOT / m.file).read_text()
        assert mutants.changes_kernels(source, source.index(m.find), m.find) is compiled, name


def test_scratch_mutates_and_restores_the_file_and_its_kernel_caches(tmp_path):
    # A fake repository: a kernel module with a cached kernel, and one that imports it.
    root = tmp_path / "repo"
    (root / "renderer").mkdir(parents=True)
    (root / ".venv").mkdir()
    (root / ".venv" / "big").write_text("not copied")
    source = root / "renderer" / "pack.py"
    source.write_text("A = 1\n")
    os.utime(source, ns=(1_000_000_000_000, 1_000_000_000_000))
    (root / "renderer" / "shade.py").write_text("from renderer.pack import A\n")
    scratch = mutants.Scratch(root)
    try:
        assert not (scratch.tree / ".venv").exists()
        tree_file = scratch.tree / "renderer" / "pack.py"
        assert tree_file.stat().st_mtime_ns == 1_000_000_000_000        # copied with its time
        kernels = scratch.cache / "numba" / "renderer_0123"
        kernels.mkdir(parents=True)
        for name in ("pack.f-1.py311.nbi", "shade.g-2.py311.nbi", "raster.h-3.py311.nbi"):
            (kernels / name).write_bytes(b"original " + name.encode())
        m = mutant(file="renderer/pack.py", find="A = 1", replace="A = 2")
        scratch.mutate(m, mutants.mutated_source(scratch.tree, m))
        assert tree_file.read_text() == "A = 2\n"
        assert tree_file.stat().st_mtime_ns != 1_000_000_000_000        # Numba sees a change
        # The mutant's run cannot load the kernels it may have made stale: pack's, and
        # shade's, which import it (a module-level change); raster's stay.
        assert sorted(p.name for p in kernels.iterdir()) == ["raster.h-3.py311.nbi"]
        # The mutant's run recompiles pack's and shade's kernels and adds a variant.
        for name in ("pack.f-1.py311.nbi", "shade.g-2.py311.nbi", "shade.g-3.py311.nbi",
                     "raster.h-3.py311.nbi"):
            (kernels / name).write_bytes(b"mutant")
        (scratch.cache / "variants").mkdir()
        (scratch.cache / "variants" / "shade_abc.py").write_text("mutant variant")
        (kernels / "shade_abc.k-1.py311.nbi").write_bytes(b"mutant")
        scratch.restore(m)
        assert tree_file.read_text() == "A = 1\n"
        assert tree_file.stat().st_mtime_ns == 1_000_000_000_000
        assert sorted(p.name for p in kernels.iterdir()) == [
            "pack.f-1.py311.nbi", "raster.h-3.py311.nbi", "shade.g-2.py311.nbi"]
        assert (kernels / "pack.f-1.py311.nbi").read_bytes() == b"original pack.f-1.py311.nbi"
        assert (kernels / "shade.g-2.py311.nbi").read_bytes() == b"original shade.g-2.py311.nbi"
        assert (kernels / "raster.h-3.py311.nbi").read_bytes() == b"mutant"   # not affected
        assert list((scratch.cache / "variants").iterdir()) == []
        env = scratch.env()
        assert env["PYTHONPATH"].split(os.pathsep)[0] == str(scratch.tree)
        assert env["CI"] == "true" and env["SHADELINE_CACHE_DIR"] == str(scratch.cache)
        assert env["NUMBA_CACHE_DIR"] == str(scratch.cache / "numba")
    finally:
        scratch.close()
    assert not scratch.base.exists()


class FakeScratch:
    """What run_mutant needs of a Scratch: a tree, and pytest runs answered from a script
    (kind of run -> (exit status, output))."""

    def __init__(self, tree, answers):
        self.tree, self.answers, self.runs = tree, answers, []

    def mutate(self, mutant, text):
        (self.tree / mutant.file).write_text(text)

    def restore(self, mutant):
        (self.tree / mutant.file).write_text(mutant.find)

    def node_args(self, nodes):
        return list(nodes)

    def pytest(self, args, timeout):
        kind = "aimed" if args[0].startswith("tests/test_a.py") else (
            "suite" if args[0] == "tests" else "contract")
        self.runs.append(kind)
        return self.answers.get(kind, (0, "1 passed"))


FAILED_OTHER = "F\n=== short test summary info ===\nFAILED tests/test_b.py::test_c - boom\n"


@pytest.mark.parametrize("answers, status, killer, kept", [
    ({"aimed": (1, "FAILED tests/test_a.py::test_x - no\n")}, mutants.KILLED_AIMED,
     "tests/test_a.py::test_x", False),
    ({"suite": (1, FAILED_OTHER)}, mutants.KILLED_OTHER, "tests/test_b.py::test_c", True),
    ({"suite": (-11, "Fatal Python error: Segmentation fault")}, mutants.KILLED_OTHER,
     "the suite run crashed (signal 11)", True),
    ({"aimed": (-6, "Fatal Python error: Aborted")}, mutants.KILLED_AIMED,
     "the aimed run crashed (signal 6)", True),
    ({"suite": (None, "...")}, mutants.TIMEOUT, "", True),
    ({}, mutants.SURVIVED, "", False),
])
def test_run_mutant_reports_who_killed_it(tmp_path, answers, status, killer, kept):
    (tmp_path / "a.py").write_text("x = 1")
    scratch = FakeScratch(tmp_path, answers)
    result = mutants.run_mutant(scratch, mutant(tests=("tests/test_a.py::test_x",)), 60)
    assert (result.status, result.killer) == (status, killer)
    assert bool(result.output) is kept
    assert (tmp_path / "a.py").read_text() == "x = 1"              # restored
    assert scratch.runs[0] == "aimed"
