"""FMU status values and log messages, shared by every FMI version.

The status values 0..4 (OK, Warning, Discard, Error, Fatal) are fmi2Status and fmi3Status
alike (:data:`ckc_fmu.core.fmitypes.STATUS` names them). Every FMU log message, whatever its
version's callback, reaches :func:`route` with the instance name and goes to the
:class:`LogSink` that instance was registered with (:data:`ROUTES`).
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field

from ...core.errors import INVALID_PARAMETER
from ...core.fmitypes import STATUS

#: the status values of FMI 2.0 and FMI 3.0 (fmi2Status / fmi3Status share them)
OK, WARNING, DISCARD, ERROR, FATAL = range(5)


def status_name(status: int) -> str:
    return STATUS[status] if 0 <= status < len(STATUS) else f"status {status}"


def failed(status: int) -> bool:
    """A call that did not do its job: Discard or worse (OK and Warning succeed)."""
    return status > WARNING


@dataclass
class LogSink:
    """Collects FMU log messages; prints those at or above ``level`` (a status value) to ``stream``
    as ``[instance] Status: message``. Keeps the latest messages per instance for error reports."""

    level: int = WARNING
    stream: object = None
    keep: int = 20
    messages: list = field(default_factory=list)

    errors: int = 0

    def __call__(self, instance: str, status: int, category: str, message: str) -> None:
        self.messages.append((instance, status, category, message))
        if status >= ERROR:
            self.errors += 1
        if len(self.messages) > 10 * self.keep:
            del self.messages[: len(self.messages) - self.keep * 5]
        if status >= self.level and not (status >= ERROR and INVALID_PARAMETER in message):
            # (a refused parameter value is not echoed: the master reports it as bad input, one line)
            print(f"[{instance}] {status_name(status)}: {message}", file=self.stream or sys.stderr)

    def last(self, instance: str, min_status: int = DISCARD, n: int = 3) -> list[str]:
        """The latest n messages of ``instance`` with status >= min_status (oldest first)."""
        out = [m for (i, s, _c, m) in self.messages if i == instance and s >= min_status]
        return out[-n:]


#: instance name -> where its log messages go (set by a slave's instantiate and reset)
ROUTES: dict = {}


def route(env, instance_name, status, category, message) -> None:
    """A log message of an FMU (the C strings as bytes) to its instance's sink, else stderr."""
    try:
        name = (instance_name or b"?").decode("utf-8", "replace")
        sink = ROUTES.get(name)
        text = (message or b"").decode("utf-8", "replace")
        cat = (category or b"").decode("utf-8", "replace")
        if sink is not None:
            sink(name, int(status), cat, text)
        else:
            print(f"[{name}] {status_name(int(status))}: {text}", file=sys.stderr)
    except Exception:  # never let a Python error escape into C
        pass
