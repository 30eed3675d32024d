"""The ``arsmc`` command line: parse, call the library, print.

Each sub-command lives in a module of this package with a ``register(subparsers)``
function that adds its parser and sets ``func``. ``register`` only builds the parser: a
command imports the library (numpy, Pinocchio, numba, SciPy, matplotlib) inside its
``func``, so that ``arsmc --help`` and a bad command line answer at once
(tests/test_startup.py). :func:`main` is the one place where the policy of
docs/errors.md is enforced for every command:

* every error is one line on stderr, ``arsmc CMD: error: FILE: KEY: reason``, and exit
  status 2, whatever raised it (a bug too: the line says so); ``--debug`` or
  ``ARSMC_DEBUG=1`` adds the traceback;
* every warning is one line, ``arsmc: warning: ...``, without Python's file, line and
  source, printed once per command however many runs raise it; ``--quiet`` silences
  them (they are still saved with each run);
* SIGTERM ends a command as Ctrl-C does: the ``finally`` blocks run (child processes
  stopped, locks released, temporaries removed), then exit status 128 + the signal;
* SIGUSR1 prints every thread's stack to stderr and changes nothing else (a command
  that seems stuck says where it is: ``kill -USR1 PID``).

A run that diverged is a result, not an error: ``simulate`` saves it and exits 1.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import os
import signal
import sys
import traceback
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from ..core.errors import ArsmcError, ConfigError, SimulationDivergedError, UsageError, origin

__all__ = ["COMMANDS", "Interrupted", "build_parser", "console", "main"]

COMMANDS = (
    "robots",
    "simulate",
    "view",
    "sweep",
    "compare",
    "reproduce",
    "show",
    "gains",
    "identify",
)
"""The subcommands, in the order ``arsmc --help`` lists them."""


class Interrupted(KeyboardInterrupt):
    """SIGTERM (or SIGINT) received: unwinds like Ctrl-C so that cleanup runs.

    Attributes:
        signum: The signal.
    """

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


class _Parser(argparse.ArgumentParser):
    """argparse, but a bad command line raises instead of printing usage and exiting.

    A description that quotes a value of the library can be given as a function,
    ``describe``, called when the help is shown: building the parser loads no library.
    """

    def __init__(self, *args: Any, describe: Callable[[], str] | None = None, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self._describe = describe

    def format_help(self) -> str:
        if self._describe is not None:
            self.description, self._describe = self._describe(), None
        return super().format_help()

    def error(self, message: str):  # type: ignore[override]
        if message.startswith("argument "):  # "argument --out: ..." -> "--out: ..."
            message = message[len("argument ") :]
        raise UsageError(f"{message} (see {self.prog} --help)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command registered."""
    parser = _Parser(
        prog="arsmc",
        description="Adaptive robust sliding-mode control for any URDF robot arm.",
    )
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show the traceback of an error (also ARSMC_DEBUG=1)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f".{name}", __name__).register(sub)
    return parser


def _command(argv: Sequence[str]) -> str:
    """The sub-command named on a command line, for the error line of a bad one."""
    return next((a for a in argv if a in COMMANDS), "")


MESSAGE_LIMIT = 2000
"""The most characters of an error or warning line: a message that quotes a huge value
(a 20 MB string in a scenario) is cut, saying how much was left out."""


def one_line(text: object) -> str:
    """``text`` on one line: line breaks become '; ', runs of blanks one blank; cut to
    :data:`MESSAGE_LIMIT` characters."""
    full = str(text)
    # Not worth folding what will be cut: only the head of a huge message.
    lines = [" ".join(part.split()) for part in full[: 4 * MESSAGE_LIMIT].splitlines()]
    line = "; ".join(line for line in lines if line)
    if len(line) > MESSAGE_LIMIT:
        line = f"{line[:MESSAGE_LIMIT]}... (cut: {len(full) - MESSAGE_LIMIT:,} more characters)"
    return line


def error_line(exc: BaseException) -> str:
    """What follows ``arsmc CMD: error:`` on the line of an exception: its file, key and
    reason."""
    if isinstance(exc, ArsmcError):
        return one_line(exc)
    if isinstance(exc, MemoryError):
        return "out of memory" + (f" ({one_line(exc)})" if str(exc) else "")
    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if exc.filename else ""
        return one_line(f"{where}{exc.strerror or exc}")
    return one_line(
        f"internal error, {type(exc).__name__}: {exc} (a bug in arsmc; "
        "--debug shows where, please report it)"
    )


def _show_warning(quiet: bool):
    printed: set[str] = set()  # once per command: each run of a comparison loads the arm

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        text = one_line(message)
        if not quiet and text not in printed:
            printed.add(text)
            print(f"arsmc: warning: {text}", file=sys.stderr, flush=True)

    return show


class _LogAsWarning(logging.Handler):
    """A library's log record of level WARNING and up, as a warning of the run: one line
    ``arsmc: warning: LOGGER: message``, silenced by --quiet, saved with the run."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            message = record.getMessage()
        except Exception:  # a record whose arguments do not fit its format
            message = str(record.msg)
        warnings.warn(f"{record.name}: {message}", UserWarning, stacklevel=2)


@contextmanager
def _policy(quiet: bool) -> Iterator[None]:
    """Warnings printed as one line (or not at all), SIGTERM raised as :class:`Interrupted`."""
    received: list[int] = []

    def terminate(signum, frame) -> None:
        if not received:  # the first signal unwinds; more during cleanup are ignored
            received.append(signum)
            raise Interrupted(signum)

    previous = {}
    for signum in (signal.SIGTERM, signal.SIGINT):
        with contextlib.suppress(ValueError):  # not the main thread: leave them alone
            previous[signum] = signal.signal(signum, terminate)
    logs = _LogAsWarning(logging.WARNING)  # else Python prints them in its own format
    root = logging.getLogger()
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        warnings.filterwarnings("ignore", category=PendingDeprecationWarning)
        warnings.showwarning = _show_warning(quiet)
        root.addHandler(logs)
        try:
            yield
        finally:
            root.removeHandler(logs)
            for signum, handler in previous.items():
                signal.signal(signum, handler)


def _locate(exc: ConfigError, args: argparse.Namespace) -> None:
    """Name the input file of an error raised after the file was read (range checks)."""
    if exc.source is not None:
        return
    files = [getattr(args, name, None) for name in ("scenario", "study")]
    files += list(getattr(args, "scenarios", None) or [])
    files = [str(f) for f in files if f]
    exc.source = origin(
        exc.key, files[0] if len(files) == 1 else None, getattr(args, "overrides", None) or ()
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``arsmc`` console script; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = os.environ.get("ARSMC_DEBUG", "") not in ("", "0") or "--debug" in argv
    argv = [a for a in argv if a != "--debug"]  # a global switch, before or after the command
    command = _command(argv)
    args = None
    try:
        args = build_parser().parse_args(argv)
        command = args.command or ""
        if not getattr(args, "func", None):
            raise UsageError(
                f"a command is needed, one of {', '.join(COMMANDS)} (see arsmc --help)"
            )
        if getattr(args, "plots", False) or command == "reproduce":
            _check_plotting()  # a bad MPLBACKEND fails now, not after the run
        with _policy(bool(getattr(args, "quiet", False))):
            return int(args.func(args) or 0)
    except SimulationDivergedError as exc:
        print(f"arsmc {command}: {one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        if not isinstance(exc, Interrupted) and _from_user_code(exc, command, debug):
            return 2  # raised by a law, not a signal: the handler of _policy raises Interrupted
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        print(f"arsmc {command}: interrupted ({signal.Signals(signum).name})", file=sys.stderr)
        return 128 + int(signum)
    except SystemExit as exc:  # --help, --version; or sys.exit() in user code
        if _from_user_code(exc, command, debug):
            return 2
        return exc.code if isinstance(exc.code, int) else 2
    except BrokenPipeError as exc:
        if _stdout_closed():  # the reader went away (arsmc show | head): stop, say nothing
            return 128 + int(signal.SIGPIPE)
        print(f"arsmc {command}: error: {error_line(exc)}", file=sys.stderr)
        return 2
    except BaseException as exc:
        if not isinstance(exc, ArsmcError) and _from_user_code(exc, command, debug):
            return 2
        if isinstance(exc, ConfigError) and args is not None:
            _locate(exc, args)
        if debug:
            traceback.print_exc()
        prefix = f"arsmc {command}" if command else "arsmc"
        print(f"{prefix}: error: {error_line(exc)}", file=sys.stderr)
        return 2


def _from_user_code(exc: BaseException, command: str, debug: bool) -> bool:
    """Report an exception that left the user's own code (a law, a disturbance
    function; :mod:`arsmc.core.user_code`) as that code's error, naming its file and line;
    False if it did not come from there."""
    from ..core.user_code import user_error_line, user_frame

    where = user_frame(exc)
    if where is None:
        return False
    if debug:
        traceback.print_exception(exc)
    prefix = f"arsmc {command}" if command else "arsmc"
    print(f"{prefix}: error: {one_line(user_error_line(exc, where))}", file=sys.stderr)
    return True


def _check_plotting() -> None:
    """Import matplotlib as the plots will: it refuses an ``MPLBACKEND`` it does not know
    (with ValueError, at import), though arsmc's figures are drawn on Agg and never use
    the backend. Then that is the command's error, before any work."""
    backend = os.environ.get("MPLBACKEND")
    if not backend:
        return
    try:
        import matplotlib  # noqa: F401  (its import checks MPLBACKEND)
    except ValueError:
        raise UsageError(
            f"MPLBACKEND={backend!r} is not a matplotlib backend: unset it (arsmc draws on "
            "Agg), or give --no-plots"
        ) from None


def _stdout_closed() -> bool:
    """Whether standard output is a pipe whose reader has gone (``arsmc show | head``):
    then nothing more goes to it, as for a tool that SIGPIPE ends. The pipe's end says
    so itself (POLLERR), whatever was or was not written to it yet."""
    import select

    try:
        fd = sys.__stdout__.fileno() if sys.__stdout__ is not None else 1
        poller = select.poll()
        poller.register(fd, select.POLLOUT)
        closed = any(events & select.POLLERR for _, events in poller.poll(0))
    except (OSError, ValueError, AttributeError):
        return False
    if closed:  # what is left in the buffers is dropped, without Python's message at exit
        with contextlib.suppress(OSError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, fd)
            os.close(devnull)
    return closed


def console() -> None:
    """The ``arsmc`` console script: :func:`main`, then exit.

    After a signal the interpreter is not torn down module by module (a second or more
    with Pinocchio, numba and matplotlib loaded), so that the helpers that wait for this
    process to end (multiprocessing's resource tracker) end within moments of the
    signal: every cleanup has run by then (``finally`` blocks, then the atexit hooks).
    """
    import atexit
    import faulthandler

    with contextlib.suppress(AttributeError, ValueError, OSError):  # no SIGUSR1 (Windows)
        faulthandler.register(signal.SIGUSR1, all_threads=True)
    status = main()
    if status < 128 and _stdout_closed():  # what was left in the buffer found no reader
        status = 128 + int(signal.SIGPIPE)
    if status >= 128:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        atexit._run_exitfuncs()
        os._exit(status)
    sys.exit(status)
