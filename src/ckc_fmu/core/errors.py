"""Typed errors of the pure core.

Every error names the configuration that caused it, so that a message logged by an FMU
or printed by the command line says what went wrong without a traceback.
"""
from __future__ import annotations

#: the words that start the message of a parameter value an FMU of this project refuses at
#: initialization (``fmu_glue`` logs ``"<instance>: invalid parameter: <reason>"``); the master
#: treats such a refusal as bad input (exit status 2) rather than a failed run
INVALID_PARAMETER = "invalid parameter:"


class CkcError(Exception):
    """Base class of every error this package raises on purpose."""


class ConfigurationError(CkcError, ValueError):
    """A robot configuration that kinematics or dynamics must refuse."""

    def __init__(self, message: str, l1: float | None = None, l2: float | None = None,
                 x: float | None = None, y: float | None = None) -> None:
        super().__init__(message)
        self.l1, self.l2, self.x, self.y = l1, l2, x, y


class UnreachableError(ConfigurationError):
    """The links cannot meet (triangle inequality fails) or the point lies above the platform."""


class StrokeLimitError(ConfigurationError):
    """A link length outside the actuators' stroke [l_min, l_max]."""


class SingularConfigurationError(ConfigurationError):
    """The gripper is too close to the platform line (q -> 0): the Jacobian is singular."""


class ParameterError(CkcError, ValueError):
    """An invalid parameter value (non-positive mass, unknown path kind, ...)."""


class NonFiniteError(CkcError, ArithmeticError):
    """A NaN or infinite value where a finite number is required (force, state)."""


class InputError(CkcError, ValueError):
    """Bad user input (command-line argument, scenario file): the CLI exits with status 2."""


class RunError(CkcError, RuntimeError):
    """A run that failed (an FMU reported an error, the hardware link failed): exit status 1."""


class RunFailed(RunError):
    """A run that failed once it had started: ``cause`` is the error that stopped it (this
    error's message is the cause's), ``result`` what the master recorded up to it (a
    :class:`ckc_fmu.cosim.master.Result`). An interrupted run carries its result the same
    way (:class:`ckc_fmu.cosim.interrupt.RunInterrupted`)."""

    def __init__(self, cause: BaseException, result) -> None:
        super().__init__(str(cause))
        self.cause = cause
        self.result = result
