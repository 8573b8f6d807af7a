"""Exception hierarchy of the project (shared by ``tde_control`` and ``sim_plant``).

Every error raised on purpose derives from :class:`TdeControlError` and from the matching
built-in, so callers may catch either ``ConfigError`` or ``ValueError``.
"""

__all__ = [
    "ConfigError",
    "PlantDivergedError",
    "RunInterrupted",
    "SimulationError",
    "TdeControlError",
]


class TdeControlError(Exception):
    """Base class of every error this project raises deliberately."""


class ConfigError(TdeControlError, ValueError):
    """A parameter, gain or name is invalid; the message names it and its allowed values."""


class SimulationError(TdeControlError, RuntimeError):
    """A simulation could not continue."""


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) cut a run short: how far it got, ``t`` of ``duration`` s of simulated
    time. A KeyboardInterrupt, so code that stops on one stops on this too; the ``tde``
    commands print its one line and exit 130."""

    def __init__(self, t: float, duration: float, detail: str = "") -> None:
        super().__init__(t, duration, detail)
        self.t, self.duration, self.detail = t, duration, detail

    def __str__(self) -> str:
        return f"interrupted at t = {self.t:.3f} s of {self.duration:g} s" + (
            f"; {self.detail}" if self.detail else ""
        )


class PlantDivergedError(SimulationError):
    """The plant state became non-finite; carries the time at which it happened."""

    def __init__(self, message: str, t: float) -> None:
        super().__init__(message)
        self.t = t
