"""Exceptions with messages that say what was wrong and how to fix it.

Every error mjosc raises for bad input derives from :class:`MjoscError` (and
from :class:`ValueError`, so ordinary ``except ValueError`` code keeps
working).  The command line turns these into one line on stderr and exit
code 2.
"""

import re


class MjoscError(ValueError):
    """Bad input or an unsolvable request; the message names the value and the fix.

    ``parameters``: the names of the inputs the message names (e.g. ``("eps",)``), so that a
    caller that knows them by other names can say them its way (:meth:`renamed`; the command
    line names its flags).
    """

    def __init__(self, message: str = "", *, parameters: tuple[str, ...] = ()):
        super().__init__(message)
        self.parameters = tuple(parameters)

    def renamed(self, names) -> "MjoscError":
        """The same error with each of its parameters that ``names`` maps (e.g. {"eps": "--eps"}) said that way."""
        message = str(self)
        for parameter in self.parameters:
            if parameter in names:
                message = re.sub(rf"(?<![\w-]){re.escape(parameter)}(?![\w-])", names[parameter], message)
        return MjoscError(message, parameters=tuple(names.get(p, p) for p in self.parameters))


class RankConditionError(MjoscError):
    """The fields and their first-order brackets do not span R^n (eq. ``rank``)."""

    def __init__(self, message: str, *, rank: int, n: int):
        super().__init__(message)
        self.rank = rank
        self.n = n

    def __reduce__(self):
        # keyword-only fields: the default (cls, args) pickling would drop them and
        # fail on unpickling, e.g. when the error crosses a process pool
        return _rebuild, (type(self), str(self), {"rank": self.rank, "n": self.n})


class GainsError(MjoscError):
    """Eq. ``Sigma1`` has no solution found at this state and eps."""

    def __init__(self, message: str, *, x, eps: float, residual: float):
        super().__init__(message)
        self.x = x
        self.eps = eps
        self.residual = residual

    def __reduce__(self):
        return _rebuild, (type(self), str(self), {"x": self.x, "eps": self.eps, "residual": self.residual})


class MjoscWarning(UserWarning):
    """A request mjosc carries out but that will likely not do what you want (the message gives the number).

    The ``mjosc`` command treats these as errors (one line, exit code 2).
    """


class DivergenceWarning(MjoscWarning):
    """A sampled design whose ideal interval map does not contract (gamma eps >= 2)."""


class ConditioningWarning(MjoscWarning):
    """A(x) = (fields, brackets) is nearly singular at x: the gains are huge and unreliable."""


class Terminated(KeyboardInterrupt):
    """SIGTERM in the ``mjosc`` command, raised in the main process like Ctrl-C.

    A :class:`KeyboardInterrupt`, so every cleanup written for Ctrl-C (ending
    worker processes, removing partial files) runs for ``kill`` and ``timeout``
    too; the command then exits with 143 instead of 130.
    """


def _rebuild(cls, message, fields):
    return cls(message, **fields)


class RenderBackendError(MjoscError):
    """No OpenGL backend could make a context."""
