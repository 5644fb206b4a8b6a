"""The errors a run reports, each naming the instance, the call or time, and the FMU's own words."""
from __future__ import annotations

import re

from ...core.errors import INVALID_PARAMETER, InputError, RunError
from ..fmi import LogSink, Slave
from ..fmi.log import ERROR, WARNING, status_name
from ..scenario import Scenario
from .plan import Group


def fail_call(g: Group, t: float, log: LogSink):
    """RunError of a get or set call that failed at ``t``: the FMU's error message if it logged one."""
    errors = log.last(g.who, ERROR, 1)
    if errors:  # the FMU said why (e.g. an output it could not compute): its message is the report
        raise RunError(f"{g.who}: FMU error at t = {t:.6g} s: {errors[0]}")
    msgs = log.last(g.who)
    raise RunError(f"{g.who}: {g.what} failed at t = {t:.6g} s" + (f": {' / '.join(msgs)}" if msgs else ""))


def fail_step(s: Slave, status: int, t: float, h: float, log: LogSink):
    """RunError of a doStep from ``t`` that returned ``status``, with the FMU's latest messages."""
    msgs = log.last(s.name)
    raise RunError(f"{s.name}: {s.calls.do_step} from t = {t:.6g} s (step {h:g} s) returned {status_name(status)}"
                   + (f": {' / '.join(msgs)}" if msgs else ""))


def fail_logged(log: LogSink, since: int, when: str):
    """RunError of the first error an FMU logged since the ``since``-th (its call did not fail)."""
    errs = [(i, m) for (i, st, _c, m) in log.messages if st >= ERROR]
    new = errs[-(log.errors - since):] if log.errors > since else errs[-1:]
    inst, msg = new[0] if new else ("?", "an FMU reported an error")
    raise RunError(f"{inst}: FMU error at {when}: {msg}")


def refuse_parameters(scenario: Scenario, log: LogSink) -> None:
    """An FMU of this project that refused a parameter value at initialization (its message
    starts with INVALID_PARAMETER) is bad input, not a failed run: InputError (exit 2)."""
    for inst, status, _cat, msg in log.messages:
        if status >= ERROR and INVALID_PARAMETER in msg:
            text = msg[len(inst) + 2:] if msg.startswith(f"{inst}: ") else msg
            raise InputError(f"{_refused_key(scenario, inst, text)}: {text}")


def _refused_key(scenario: Scenario, inst: str, text: str) -> str:
    """Where the refused value of ``inst`` was given: ``--set inst.p`` when every parameter the
    FMU's message names came from the command line, the file's key when none did, both otherwise."""
    comp = next((c for c in scenario.components if c.name == inst), None)
    in_file = f"{scenario.file}: components.{inst}.parameters"
    if comp is None or not comp.from_set:
        return in_file
    named = [n for n, _ in comp.parameters if re.search(rf"(?<!\w){re.escape(n)}(?!\w)", text)]
    given = [n for n in named if n in comp.from_set]
    on_line = ", ".join(f"--set {inst}.{n}" for n in (given or sorted(comp.from_set)))
    if named and len(given) == len(named):
        return on_line
    return in_file if named and not given else f"{in_file} or {on_line}"


def shutdown_warning(log: LogSink, s: Slave, what: str, exc: BaseException) -> None:
    """A warning in ``log`` that ``what`` (terminate, free) failed while the run shut down."""
    try:
        log(s.name, WARNING, "master", f"{what} failed during shutdown: {exc or type(exc).__name__}")
    except BaseException:
        pass
