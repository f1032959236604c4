"""The ``mjosc`` console script.

It lives outside the package so that a Ctrl-C (SIGINT) or a SIGTERM that arrives
while ``mjosc`` itself is still importing (numpy, gymnasium: the first fraction of
a second) still ends with one line and exit code 130 or 143, as the commands do,
instead of Python's traceback.  Once :func:`mjosc.cli.main` runs, its own
handlers take over.
"""

import os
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
        print(f"mjosc: {'terminated' if terminated else 'interrupted'}", file=sys.stderr)
        sys.stderr.flush()
        # end now, without the interpreter's finalization: an import cut short can leave half-built
        # objects and extensions whose teardown would print (or abort) after the one line
        os._exit(143 if terminated else 130)
    return cli_main()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
