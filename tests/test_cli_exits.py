"""Exit statuses the same way for every command: an unwritable output (exit 2, one `error:`
line naming it, nothing written), `--debug` in either place changing nothing but adding a
traceback, bare `shadeline` printing the help, and Ctrl-C exiting 130 quietly with no
partial file."""
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import time

import pytest
from click.testing import CliRunner

from cli.main import cli
from renderer import study as study_lib
from renderer import study_report
from renderer.errors import OutputError, RenderError

SCENE = """
[render]
width = 24
height = 18
[camera]
position = [0.0, 0.0, 4.0]
[[lights]]
type = "directional"
direction = [0, -1, -1]
[[objects]]
primitive = "icosphere"
subdivisions = 1
"""


@pytest.fixture
def scene(tmp_path):
    p = tmp_path / "scene.toml"
    p.write_text(SCENE)
    return p


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def error_line(result):
    """The one line on stderr, which must be an `error:` line."""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), result.stderr
    return lines[0]


def _refuses_root(folder):
    """Whether making a folder in `folder` fails even for this user (root too)."""
    try:
        os.rmdir(tempfile.mkdtemp(dir=folder))
    except OSError:
        return True
    return False


# ---- an output that cannot be written: exit 2, whoever runs it --------------------------------

def _unwritable_targets(tmp_path):
    """Folders no user can write in, root included: a path under a regular file, and /proc
    (which root's permission bits would allow)."""
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    targets = [blocker / "out"]
    if os.path.isdir("/proc") and _refuses_root("/proc"):
        targets.append("/proc")
    return targets


@pytest.mark.parametrize("command", ["render", "study"])
def test_an_unwritable_output_is_exit_2_naming_it(scene, tmp_path, command):
    for target in _unwritable_targets(tmp_path):
        if command == "render":
            args = ["render", scene, "-q", "-o", f"{target}/x.png"]
            named = f"{target}/x.png"
        else:
            args = ["study", scene, "--vary", "render.samples=1,4", "--repeat", "1", "-q",
                    "-o", f"{target}/study"]
            named = f"{target}/study"
        r = invoke(*args)
        assert r.exit_code == 2, (target, r.output)
        assert named in error_line(r) and "internal error" not in r.stderr
        assert not os.path.exists(named)
    assert sorted(os.listdir(tmp_path)) == ["a-file", "scene.toml"]


def test_study_checks_its_folder_before_rendering(scene, tmp_path, monkeypatch):
    def no_render(*args, **kwargs):
        raise AssertionError("rendered before checking the output folder")
    monkeypatch.setattr(study_lib, "run_study", no_render)
    (tmp_path / "f").write_text("")
    assert invoke("study", scene, "--vary", "render.samples=1", "-o",
                  tmp_path / "f" / "deeper" / "study").exit_code == 2
    assert invoke("study", scene, "--vary", "render.samples=1", "-o",
                  tmp_path / "f").exit_code == 2                       # a file, not a folder


def test_a_failed_study_file_write_is_an_output_error_and_leaves_nothing(tmp_path,
                                                                         monkeypatch):
    target = tmp_path / "study.csv"
    target.write_text("precious")

    def fail(src, dst):
        raise PermissionError(13, "Permission denied", dst)
    monkeypatch.setattr(study_report.os, "replace", fail)
    with pytest.raises(OutputError) as raised:
        with study_report._atomic(str(target)) as temp:
            with open(temp, "w") as f:
                f.write("half")
    assert str(target) in str(raised.value) and "Permission denied" in str(raised.value)
    assert os.listdir(tmp_path) == ["study.csv"] and target.read_text() == "precious"


# ---- --debug adds a traceback and changes nothing else ----------------------------------------

def _bug(*args, **kwargs):
    raise ZeroDivisionError("a bug")


def _render_failure(*args, **kwargs):
    raise RenderError("the render failed")


@pytest.mark.parametrize("extra, patch, status, needle", [
    (["--set", "render.width=0"], None, 2, "render.width"),          # bad input
    (["--bogus"], None, 2, "--bogus"),                                # bad usage
    ([], _bug, 1, "internal error: ZeroDivisionError: a bug"),        # a bug
    ([], _render_failure, 1, "the render failed"),                    # not the input's fault
])
def test_debug_before_or_after_the_command_keeps_the_exit_status(scene, tmp_path, monkeypatch,
                                                                  extra, patch, status, needle):
    from renderer import pipeline
    if patch is not None:
        monkeypatch.setattr(pipeline, "render", patch)
    args = ["render", scene, "-q", "-o", tmp_path / "x.png"] + extra
    plain = CliRunner().invoke(cli, [str(a) for a in args])
    assert plain.exit_code == status, plain.output
    assert needle in error_line(plain) and "Traceback" not in plain.stderr
    for debug_args in (["--debug"] + args, args + ["--debug"],
                       args[:1] + ["--debug"] + args[1:]):
        r = CliRunner().invoke(cli, [str(a) for a in debug_args])
        assert r.exit_code == status, (debug_args, r.output)
        assert isinstance(r.exception, SystemExit) or r.exception is None
        assert "Traceback (most recent call last)" in r.stderr, debug_args
        # The same line after the traceback (less the hint to run with --debug).
        last = r.stderr.strip().splitlines()[-1]
        assert last == error_line(plain).replace(" (run with --debug for a traceback)", "")
    assert not (tmp_path / "x.png").exists()


def test_debug_is_accepted_with_a_good_render(scene, tmp_path):
    for args in (["--debug", "render", scene], ["render", scene, "--debug"]):
        out = tmp_path / "ok.png"
        r = invoke(*args, "-q", "-o", out)
        assert r.exit_code == 0 and r.stderr == "" and out.exists(), r.output
        out.unlink()


# ---- bare shadeline ---------------------------------------------------------------------------

@pytest.mark.parametrize("args", [[], ["--debug"]])
def test_bare_shadeline_prints_the_help_and_exits_2(args):
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 2, r.output
    assert r.stdout == ""
    assert r.stderr.startswith("Usage: shadeline [OPTIONS] COMMAND [ARGS]...\n")
    assert "\nCommands:\n" in r.stderr and "  render " in r.stderr
    assert "\\n" not in r.stderr and "error:" not in r.stderr


def test_help_itself_still_exits_0():
    r = CliRunner().invoke(cli, ["--help"])
    assert r.exit_code == 0 and r.stdout.startswith("Usage: shadeline")


# ---- Ctrl-C: exit 130, no traceback, no partial file ------------------------------------------

def test_ctrl_c_during_the_render_exits_130_quietly(scene, tmp_path, monkeypatch):
    from renderer import pipeline

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(pipeline, "render", interrupted)
    r = CliRunner().invoke(cli, ["render", str(scene), "-o", str(tmp_path / "x.png")])
    assert r.exit_code == 130 and r.stderr.strip() == "" and r.stdout == "", r.output
    assert sorted(os.listdir(tmp_path)) == ["scene.toml"]


def test_ctrl_c_while_writing_leaves_no_partial_file(scene, tmp_path, monkeypatch):
    from renderer import output

    def half_written(final, temp, *args, **kwargs):
        with open(temp, "wb") as f:
            f.write(b"half an image")
        raise KeyboardInterrupt
    monkeypatch.setattr(output, "_write_one", half_written)
    (tmp_path / "keep.png").write_bytes(b"precious")
    r = CliRunner().invoke(cli, ["render", str(scene), "-q", "-o", str(tmp_path / "keep.png"),
                                 "--aov", "depth"])
    assert r.exit_code == 130 and r.stderr.strip() == "", r.output
    assert sorted(os.listdir(tmp_path)) == ["keep.png", "scene.toml"]
    assert (tmp_path / "keep.png").read_bytes() == b"precious"


def test_ctrl_c_in_a_study_exits_130_and_leaves_no_partial_file(scene, tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(study_report.json, "dump", interrupted)
    r = CliRunner().invoke(cli, ["study", str(scene), "--vary", "render.samples=1",
                                 "--repeat", "1", "--no-plots", "-q", "-o",
                                 str(tmp_path / "s")])
    assert r.exit_code == 130 and r.stderr.strip() == "", r.output
    assert os.listdir(tmp_path / "s") == ["study.csv"]         # written whole before it


SLOW = SCENE.replace("width = 24\nheight = 18", "width = 2000\nheight = 1500\nsamples = 64") \
    .replace("subdivisions = 1", "subdivisions = 6")


def test_sigint_to_a_real_render_exits_130_without_a_traceback(tmp_path):
    scene = tmp_path / "slow.toml"
    scene.write_text(SLOW)
    out = tmp_path / "slow.png"
    # Signal once the command is running (past the interpreter's start-up).
    script = textwrap.dedent(f"""
        import cli.main
        print("ready", flush=True)
        cli.main.main(["render", {str(scene)!r}, "-q", "-o", {str(out)!r}])
    """)
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline() == "ready\n"
        time.sleep(0.5)
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=300)
    finally:
        p.kill()
    assert p.returncode == 130, stderr
    assert "Traceback" not in stderr and stderr.strip() == "", stderr
    assert sorted(os.listdir(tmp_path)) == ["slow.toml"]


def test_ctrl_c_inside_a_c_callback_still_exits_130(tmp_path):
    # Numba's compiler calls back into Python through ctypes; a KeyboardInterrupt raised
    # there is dropped by ctypes ("Exception ignored ..."), and the command ran on to exit 0.
    # The interrupt must be delivered again once Python is out of the callback.
    script = textwrap.dedent("""
        import ctypes, sys, time
        from cli import main
        def inside():
            print("ready", flush=True)
            time.sleep(1.5)          # the signal arrives here, inside the C callback
        callback = ctypes.CFUNCTYPE(None)(inside)
        def command():
            callback()
            time.sleep(3.0)          # ordinary Python again: the interrupt lands here
            print("ran to the end", flush=True)
            return 0
        sys.exit(main._run(command, False))
    """)
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=os.getcwd())
    try:
        assert p.stdout.readline() == "ready\n"
        time.sleep(0.3)
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 130, (stdout, stderr)
    assert "ran to the end" not in stdout and stderr == "", stderr
