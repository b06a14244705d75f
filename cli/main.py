"""The `shadeline` click group: picks the kernel cache folder, then maps errors to exit codes.

Library errors (`ShadelineError`) become one `error:` line and their exit code (2 for bad
input, 1 for a failure that is not the input's fault); usage errors exit 2; anything else is
an internal error, exit 1; Ctrl-C exits 130 without a word. `--debug` (before or after
the command name) adds the traceback and changes nothing else.
"""
import os
import signal
import sys
import threading
import traceback

import click


from renderer.cache import choose_numba_cache  # noqa: E402  (imports no numba)

choose_numba_cache()

from renderer.errors import ShadelineError  # noqa: E402  (after the cache folder is chosen)

from . import cost as cost_command  # noqa: E402
from . import explain as explain_command  # noqa: E402
from . import render as render_command  # noqa: E402
from . import selftest as selftest_command  # noqa: E402
from . import study as study_command  # noqa: E402
from . import validate as validate_command  # noqa: E402


class Group(click.Group):
    """The group whose `main` maps every error to one `error:` line and an exit status, so
    the console script, `python -m cli` and click's CliRunner all behave alike."""

    def main(self, args=None, prog_name=None, standalone_mode=True, **extra):
        args, debug = debug_flag(sys.argv[1:] if args is None else list(args))
        prog_name = "shadeline"              # the console script, `python -m cli` and tests alike
        if not args:
            sys.exit(_usage_help(self, prog_name))
        if debug:
            args = ["--debug"] + args
        sys.exit(_run(lambda: super(Group, self).main(args, prog_name, standalone_mode=False,
                                                      **extra),
                      debug=debug))


def debug_flag(args):
    """(args without any `--debug` before a `--`, whether there was one): `--debug` is
    accepted before or after the command name."""
    end = args.index("--") if "--" in args else len(args)
    kept = [a for a in args[:end] if a != "--debug"] + args[end:]
    return kept, len(kept) < len(args)


def _usage_help(group, prog_name):
    """Bare `shadeline`: the help on stderr and exit 2 (a usage error: no command), whatever
    click's version does."""
    with group.make_context(prog_name, [], resilient_parsing=True) as ctx:
        click.echo(ctx.get_help(), err=True)
    return 2


def one_line(message):
    """Escape what would break the one `error:` line (a newline in a file name, say)."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in message)


class _CtrlC:
    """SIGINT as KeyboardInterrupt, delivered again every 0.1 s until it lands: one raised
    while Python runs inside a C callback (Numba's compiler calls back into Python through
    ctypes) is printed and dropped there, and the command would run on to its end."""

    def __init__(self):
        self.pending = False         # an interrupt raised that the command has not caught
        self.resent = False

    def __call__(self, signum, frame):
        if self.resent and not self.pending:
            return                   # a resend that crossed the catch: it has landed
        self.pending, self.resent = True, False
        again = threading.Timer(0.1, self._again)
        again.daemon = True
        again.start()
        raise KeyboardInterrupt

    def _again(self):
        if self.pending:
            self.resent = True
            os.kill(os.getpid(), signal.SIGINT)

    def landed(self):
        self.pending = False

    def _unraisable(self, info):
        # The interrupt dropped in a callback is delivered again: no "Exception ignored" line.
        if not issubclass(info.exc_type, KeyboardInterrupt):
            self.hook(info)

    def __enter__(self):
        # Only the main thread sets handlers, and only over Python's own (not a caller's).
        self.previous = None
        if threading.current_thread() is threading.main_thread() and \
                signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self.previous = signal.signal(signal.SIGINT, self)
            self.hook, sys.unraisablehook = sys.unraisablehook, self._unraisable
        return self

    def __exit__(self, *exc):
        self.pending = False
        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)
            sys.unraisablehook = self.hook
        return False


def _run(call, debug):
    """Call `call`; return the exit status, printing one `error:` line for any failure (after
    its traceback with `debug`: the status is the same either way)."""
    with _CtrlC() as ctrl_c:
        return _run_once(call, debug, ctrl_c)


def _run_once(call, debug, ctrl_c):
    def fail(message, status):
        if debug:
            traceback.print_exc()
        if message is not None:
            click.echo(f"error: {one_line(message)}", err=True)
        return status

    try:
        status = call()           # with standalone_mode=False click returns Exit's code
    except click.exceptions.Exit as e:
        return e.exit_code
    except click.exceptions.Abort as e:
        # click turns Ctrl-C into Abort: exit 130 without a word (the shell shows ^C).
        if isinstance(e.__cause__, KeyboardInterrupt):
            ctrl_c.landed()
            return fail(None, 130)
        return fail("aborted", 1)
    except KeyboardInterrupt:
        ctrl_c.landed()
        return fail(None, 130)
    except click.ClickException as e:
        return fail(e.format_message(), 2)
    except ShadelineError as e:
        return fail(str(e), e.exit_code)
    except Exception as e:  # a bug: say so in one line, exit 1
        return fail(f"internal error: {type(e).__name__}: {e}"
                    + ("" if debug else " (run with --debug for a traceback)"), 1)
    return status if isinstance(status, int) else 0


@click.group(cls=Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="shadeline", prog_name="shadeline")
@click.option("--debug", is_flag=True, help="Show a traceback for every error (also accepted after the command name).")
@click.pass_context
def cli(ctx, debug):
    """shadeline: render scene files with the classic illumination and shading model."""
    ctx.obj = {"debug": debug}


cli.add_command(render_command.render)
cli.add_command(validate_command.validate)
cli.add_command(selftest_command.selftest)
cli.add_command(explain_command.explain)
cli.add_command(cost_command.cost)
cli.add_command(study_command.study)


def main(argv=None):
    """Run the command line `argv` (default sys.argv[1:]); raises SystemExit with its status.
    The console script and `python -m cli` call it through `console`."""
    cli.main(args=argv, prog_name="shadeline")


def console():
    """The console script and `python -m cli`: `main`, then the end of the process without
    the interpreter's teardown. Clearing the modules of a process that loaded numba runs the
    garbage collector over its million objects: 0.3 s of CPU, a third of a warm render.
    Exit handlers still run and the streams are flushed; a thread still running gets the
    ordinary exit, which waits for it."""
    import atexit
    import os
    import threading

    from renderer.cache import pause_collection, resume_collection
    pause_collection()
    try:
        main()
        status = 0
    except SystemExit as e:
        status = e.code
    resume_collection()
    # The kernels' idle worker threads end here; any other thread still running gets the
    # ordinary exit.
    jit = sys.modules.get("renderer.jit")
    if jit is not None:
        jit.stop_workers()
    if threading.active_count() > 1:
        import gc
        gc.unfreeze()                # (renderer.cache.resume_collection froze what was made)
        sys.exit(status)
    atexit._run_exitfuncs()
    # The exit status as the interpreter would make it: None 0, a message printed and 1
    if status is None:
        status = 0
    elif not isinstance(status, int):
        print(status, file=sys.stderr)
        status = 1
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError):       # a closed pipe: the interpreter's status 120
            status = status or 120
    os._exit(status)
