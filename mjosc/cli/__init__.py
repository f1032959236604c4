"""The ``mjosc`` command.

Each subcommand lives in ``mjosc/cli/<name>.py`` and provides
``add_arguments(parser)`` and ``main(args) -> int``.  Only the chosen
subcommand's module is imported, so ``mjosc simulate`` never pays for MuJoCo.

The contract (README, "Errors and exit codes"): 0 success; 1 a run that failed
physically; 2 bad input -- :class:`mjosc.errors.MjoscError`, a
:class:`mjosc.errors.MjoscWarning` or argparse -- with one line on stderr; 130
on Ctrl-C and 143 on SIGTERM, one line, after the command's cleanup (SIGTERM is
raised in the main process as :class:`mjosc.errors.Terminated`, a
KeyboardInterrupt).  Nothing half-written is left in any case.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import os
import re
import signal
import sys
import threading
import traceback
import warnings

from mjosc.errors import MjoscError, MjoscWarning, Terminated

# name -> one-line description (the module is mjosc.cli.<name>)
COMMANDS = {
    "demo": "render the MuJoCo-vs-kinematic comparison video of the rolling disk and print its metrics",
    "simulate": "simulate the ideal kinematic model under the oscillating feedback",
    "paper": "write the paper's simulation figures and the decay table",
    "run": "run a MuJoCo robot in closed loop against its kinematic twin and print the metrics",
    "render": "render a MuJoCo run with the kinematic twin's ghost and both paths to MP4 or GIF",
    "compare": "compare controllers on the same seeded starts in a Gymnasium environment",
    "sweep": "run the closed loop over lists of parameters and starts into one resumable table with maps",
}


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit code 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def _available_commands():
    """Subcommands whose module is present (an unfinished one is not offered)."""
    return {
        name: text
        for name, text in COMMANDS.items()
        if importlib.util.find_spec(f"mjosc.cli.{name}") is not None
    }


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    parser = _OneLineParser(
        prog="mjosc",
        description="Exponential stabilization of nonholonomic systems by oscillating controls (A. Zuyev).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_OneLineParser)
    for name, text in _available_commands().items():
        p = sub.add_parser(name, help=text, description=text)
        if name == command:
            module = importlib.import_module(f"mjosc.cli.{name}")
            module.add_arguments(p)
            p.set_defaults(_main=module.main)
    return parser


# A value that starts with "-": a number ("-1,0,0", "-.5") or a non-finite one
# ("-inf", "-nan"), which the value checks then refuse with their own message.
_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)
# Commands that run MuJoCo (their warnings are routed away from MUJOCO_LOG.TXT).
MUJOCO_COMMANDS = ("demo", "run", "render", "compare")


def _attach_negative_values(argv: list[str]) -> list[str]:
    """``--start -1,0,0`` -> ``--start=-1,0,0``.

    argparse takes a token such as "-1,0,0" for an option (only plain numbers
    like "-1" pass as values), so a negative pose or state would need the
    ``=`` form; this makes both spellings work.
    """
    out: list[str] = []
    for token in argv:
        if out and _NEGATIVE_VALUE.match(token) and out[-1].startswith("--") and "=" not in out[-1]:
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


_received: list[int] = []  # signals seen by the running command


# Where an exception raised by a signal handler is swallowed with a printed traceback
# ("Exception ignored in ..."): weakref and garbage-collection callbacks, finalisers.
_FINALISER_FILES = ("weakref.py", "_weakrefset.py")


def _deferred(signum: int, frame) -> bool:
    """Re-send the signal a moment later when it landed in a finaliser; True if it was deferred.

    Python runs the handler in whatever frame the main thread is in; raising inside a
    weakref callback or ``__del__`` would be ignored (a traceback, and the command goes on).
    """
    if frame is None or not (frame.f_code.co_filename.endswith(_FINALISER_FILES) or frame.f_code.co_name == "__del__"):
        return False
    timer = threading.Timer(0.05, os.kill, (os.getpid(), signum))
    timer.daemon = True  # a command that finishes meanwhile exits normally
    timer.start()
    return True


@contextlib.contextmanager
def _signals_as_exceptions():
    """SIGTERM raises Terminated (a KeyboardInterrupt) in the main thread, as SIGINT raises
    KeyboardInterrupt, so one cleanup path (``except``/``finally``) serves both."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        _received.append(signum)
        if not _deferred(signum, frame):
            raise KeyboardInterrupt

    def terminate(signum, frame):
        _received.append(signum)
        if not _deferred(signum, frame):
            raise Terminated(f"signal {signum}")

    _received.clear()
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, interrupt)
    signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            if handler is not None:
                signal.signal(sig, handler)


@contextlib.contextmanager
def _mujoco_warnings_routed(command: str | None):
    """Collect MuJoCo's warnings instead of letting it write MUJOCO_LOG.TXT into the working directory.

    The closed loop installs its own collector during a run (and restores this one);
    the run's metrics report the warnings.
    """
    if command not in MUJOCO_COMMANDS:
        yield
        return
    import mujoco

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: None)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


def _run(argv: list[str], command: str | None) -> int:
    parser = build_parser(command)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    with _mujoco_warnings_routed(args.command):
        return int(args._main(args) or 0)


def _ignore_unraisable(unraisable) -> None:
    """An unraisable-exception hook that prints nothing (once the console script is ending)."""


_console_script = False  # main() runs as the program (no argv), not as an in-process call


def _interrupted(name: str, *, terminated: bool) -> int:
    code = 143 if terminated else 130
    print(f"{name}: {'terminated' if terminated else 'interrupted'}", file=sys.stderr)
    return end_interrupted(code)


def end_interrupted(code: int) -> int:
    """After a Ctrl-C's or SIGTERM's one line: end the console script now, with ``code``.

    Every cleanup of the command (workers ended, partial files removed) has run by then, as the
    interrupt passed through its ``finally`` blocks.  The process skips the interpreter's
    finalization: an interrupt that landed inside an extension or a constructor (pyparsing's,
    while matplotlib imports) can make that teardown print "Exception ignored in ... __del__" or
    abort after the line.  An in-process call of :func:`main` gets ``code`` back instead.
    """
    if not _console_script:
        return code
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):  # a second Ctrl-C cannot cut the ending short
            signal.signal(sig, signal.SIG_IGN)
    sys.unraisablehook = _ignore_unraisable  # a half-built object's __del__ failing as it is freed
    in_flight = sys.exc_info()[1]
    if in_flight is not None:
        traceback.clear_frames(in_flight.__traceback__)  # let go of what the interrupted frames held
    if "multiprocessing.resource_tracker" in sys.modules:
        from mjosc.benchmark.executors import stop_resource_tracker

        stop_resource_tracker()  # after the pools are collected: no semaphore reported as leaked
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a reader that went away, a closed stream: nothing to keep
            pass
    os._exit(code)


def main(argv: list[str] | None = None) -> int:
    global _console_script
    _console_script = argv is None
    argv = _attach_negative_values(list(sys.argv[1:] if argv is None else argv))
    command = next((a for a in argv if not a.startswith("-")), None)
    name = f"mjosc {command}" if command in COMMANDS else "mjosc"
    with _signals_as_exceptions(), warnings.catch_warnings():
        # a MjoscWarning (e.g. gamma eps >= 2) is refused by the command line
        # numpy's overflow notes for huge finite inputs, scipy's clamped tolerances: the entry
        # checks and the run's own checks report problems in one line (or the metrics)
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.simplefilter("ignore", UserWarning)
        warnings.simplefilter("error", MjoscWarning)  # checked first
        try:
            return _run(argv, command)
        except SystemExit as exc:  # argparse (its one line is printed): a code for in-process callers
            return exc.code if isinstance(exc.code, int) else 2
        except (MjoscError, MjoscWarning) as exc:
            print(f"{name}: error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt as exc:
            return _interrupted(name, terminated=isinstance(exc, Terminated))
        except BrokenPipeError:
            # The reader (e.g. `| head`) went away: stop quietly, as other tools do.
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            return 1
        except Exception:
            # an extension turned the interrupt into its own error (e.g. "ImportError:
            # initialization failed" when Ctrl-C lands in its start-up)
            if _received:
                return _interrupted(name, terminated=_received[0] == signal.SIGTERM)
            raise


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
