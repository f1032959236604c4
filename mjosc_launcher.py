"""The ``mjosc`` console script.

It lives outside the package so that a Ctrl-C (SIGINT) or a SIGTERM that arrives
while ``mjosc`` itself is still importing (numpy, gymnasium: the first fraction of
a second) still ends with one line and exit code 130 or 143, as the commands do,
instead of Python's traceback.  Once :func:`mjosc.cli.main` runs, its own
handlers take over.
"""

import signal
import sys

_STOPPED: list[int] = []


def _stop(signum, frame):
    _STOPPED.append(signum)
    raise KeyboardInterrupt


def main() -> int:
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _stop)  # mjosc.cli.main installs its own handlers as it starts
    try:
        from mjosc.cli import main as cli_main
    except (KeyboardInterrupt, ImportError):
        # an extension may turn the interrupt into "ImportError: initialization failed"
        if not _STOPPED:
            raise
        terminated = _STOPPED[0] == signal.SIGTERM
        # a half-built object (the interrupt landed in its constructor) may fail in __del__ as the
        # traceback is freed: the process ends on the one line below, so say nothing of it
        sys.unraisablehook = lambda unraisable: None
        print(f"mjosc: {'terminated' if terminated else 'interrupted'}", file=sys.stderr)
        return 143 if terminated else 130
    return cli_main()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
