"""The one exception family for problems a user can fix.

The CLI prints ``str(error)`` as a single line and exits non-zero; anything that is not a
:class:`DemOrchError` is a bug and keeps its traceback.
"""


class DemOrchError(Exception):
    """Base of every user-facing error. The message names the problem and the fix."""

    exit_code = 2


class InputError(DemOrchError):
    """A mix, scene, fidelity or option outside its allowed range."""


class EngineNotFound(DemOrchError):
    """No usable engine executable on this machine."""

    exit_code = 3


class EngineError(DemOrchError):
    """The engine ran and failed; the message quotes the engine's own ERROR line."""

    exit_code = 4
    output = ""     # the engine's screen output, when it ran


class RunUnstable(EngineError):
    """The run finished but its result cannot be trusted (lost grains, NaN, runaway energy)."""


class RunIncomplete(EngineError):
    """The run reached its simulated-time cap before the stage's end criterion."""
