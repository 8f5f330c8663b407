"""Command-line dispatcher: parses arguments and returns an exit code.

Every command is a module in :mod:`orchestrator.cli.commands` with ``NAME``,
``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``. User errors
(``ValueError`` subclasses raised for bad input, ``FileNotFoundError``) are
printed as one line on stderr with exit code 2; no traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import pkgutil
import sys

import orchestrator.cli.commands as _commands


def _discover():
    mods = []
    for info in sorted(pkgutil.iter_modules(_commands.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"orchestrator.cli.commands.{info.name}")
        if hasattr(mod, "NAME") and hasattr(mod, "run"):
            mods.append(mod)
    order = getattr(_commands, "ORDER", [])
    mods.sort(key=lambda m: (order.index(m.NAME) if m.NAME in order else len(order), m.NAME))
    return mods


def build_parser():
    parser = argparse.ArgumentParser(
        prog="python -m orchestrator",
        description="ridecomfort: seated-passenger biodynamics, FMU co-simulation and ISO 2631-1 ride comfort",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for mod in _discover():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP))
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


@contextlib.contextmanager
def _sigterm_as_interrupt(terminated: list):
    """While a command runs, SIGTERM is handled as Ctrl-C is (during a
    co-simulation the master's deferred interrupt, else Python's
    KeyboardInterrupt; also where SIGINT is ignored, as in a script's
    background job), so that temporary folders, locks and FMU instances are
    released on the way out and a run keeps its partial results;
    ``terminated`` gets the signal number. Only in the main thread."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "SIGTERM"):
        yield
        return

    def handler(signum, frame):
        from orchestrator.engine.master import RUNNING_INTERRUPT_FLAGS, defer_interrupt

        terminated.append(signum)
        if RUNNING_INTERRUPT_FLAGS:  # a co-simulation runs: it stops after its step, as on Ctrl-C
            defer_interrupt(RUNNING_INTERRUPT_FLAGS[-1], signum)
        else:
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


#: a line the CLI writes to stderr longer than this [characters] is cut: its head kept and the rest counted
MAX_MESSAGE_LINE = 2000


def clip_line(line: str, limit: int = MAX_MESSAGE_LINE) -> str:
    """``line`` if it has at most ``limit`` characters, else its first
    ``limit`` and how many were cut (an 80 kB value quoted in a message made
    one 80 kB line)."""
    if len(line) <= limit:
        return line
    return f"{line[:limit]} ... [{len(line) - limit} more characters cut]"


class _ClippedLines:
    """A text stream that writes each line through :func:`clip_line` (every
    message, warning and FMU log line the command writes to stderr)."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        if len(text) > MAX_MESSAGE_LINE:
            text = "".join(
                clip_line(part[:-1]) + "\n" if part.endswith("\n") else clip_line(part)
                for part in text.splitlines(keepends=True)
            )
        return self._stream.write(text)

    def __getattr__(self, name):  # flush, fileno, isatty, encoding ... of the stream
        return getattr(self._stream, name)


@contextlib.contextmanager
def _clipped_stderr():
    saved = sys.stderr
    sys.stderr = _ClippedLines(saved)
    try:
        yield
    finally:
        sys.stderr = saved


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    with _clipped_stderr():  # one bound for every line the command writes to stderr
        return _run_command(args)


def _run_command(args) -> int:
    import warnings

    def show(message, category, *_args, **_kw):  # a library's warning, as one line like every message here
        print(f"warning: {message}", file=sys.stderr)

    terminated = []
    try:
        with warnings.catch_warnings(), _sigterm_as_interrupt(terminated):
            warnings.showwarning = show
            code = int(args._run(args) or 0)
        return 143 if terminated and code == 130 else code
    except KeyboardInterrupt:
        print("terminated" if terminated else "interrupted", file=sys.stderr)
        return 143 if terminated else 130
    except (ValueError, FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a path that cannot be written or read for another reason (disk full, ...)
        print(f"error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # an FMU that cannot be built or exported: its reasons, not a traceback
        from orchestrator.fmubuild.builder import BuildError

        if not isinstance(exc, BuildError):
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2
