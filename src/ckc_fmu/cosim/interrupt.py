"""SIGINT (Ctrl-C) and SIGTERM stop a run the same way: at the next communication point.

A KeyboardInterrupt raised inside an FMU's Python code would turn into an FMI fatal error
of that FMU, and one raised while the outputs are written would tear them; so while a run
steps and writes, both signals only set a flag (:func:`defer_signals`), which the master's
loop checks between FMI calls (it raises :class:`Interrupted`) and ``ckc-fmu run`` checks
once the outputs are written. Deferrals nest: an inner one (the master's) shares the outer
one's flag, so a signal caught before the loop started still stops it at its first point.

Outside a deferral ``ckc-fmu run`` makes SIGTERM raise :class:`Interrupted`, as Python's
default SIGINT raises KeyboardInterrupt (:func:`sigterm_raises`). Signal handlers exist
only in the main thread: elsewhere (a sweep's worker threads) these are no-ops.
"""
from __future__ import annotations

import os
import signal
import threading
from contextlib import contextmanager
from typing import Iterator

#: the signals that interrupt a run
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """A run stopped by SIGINT or SIGTERM (``signum``); str(): "interrupted (Ctrl-C)" / "interrupted (SIGTERM)"."""

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__(describe(signum))
        self.signum = signum


class RunInterrupted(Interrupted):
    """A run the master stopped for SIGINT, SIGTERM or a KeyboardInterrupt, with ``result``: what it
    recorded up to the communication point reached (as :class:`ckc_fmu.core.errors.RunFailed`)."""

    def __init__(self, signum: int, result) -> None:
        super().__init__(signum)
        self.result = result


class Reported(KeyboardInterrupt):
    """An interrupt whose command has already said what it kept (the run's rows, the sweep's
    runs and --resume): the CLI adds only the exit status 130, no second "interrupted" line."""


def describe(signum: int) -> str:
    """"interrupted (Ctrl-C)" for SIGINT, "interrupted (SIGTERM)" for SIGTERM."""
    return "interrupted (Ctrl-C)" if signum == signal.SIGINT else f"interrupted ({signal.Signals(signum).name})"


def message(exc: BaseException) -> str:
    """The record of an interrupt (a bare KeyboardInterrupt is a Ctrl-C) or of another failure."""
    if isinstance(exc, Interrupted):
        return str(exc)
    return describe(signal.SIGINT) if isinstance(exc, KeyboardInterrupt) else str(exc)


_flag = [0]          # the first signal caught while deferred (0: none)
_depth = [0]         # nesting depth of defer_signals in the main thread
_previous: dict = {}  # the handlers the outermost deferral replaced


def _set_flag(signum, frame) -> None:
    if not _flag[0]:
        _flag[0] = signum


def defer_signals() -> tuple[list, object]:
    """Route SIGINT and SIGTERM to a flag; returns (flag, token): ``flag[0]`` is the signal
    number caught (0: none), ``token`` for :func:`restore_signals`. The outermost deferral
    clears the flag; nested ones share it."""
    if threading.current_thread() is not threading.main_thread():
        return [0], None
    if _depth[0] == 0:
        _flag[0] = 0
        for s in SIGNALS:
            _previous[s] = signal.signal(s, _set_flag)
    _depth[0] += 1
    return _flag, True


def restore_signals(token: object) -> None:
    """End a deferral; the outermost one puts the earlier handlers back (the flag keeps its value)."""
    if token is None:
        return
    _depth[0] -= 1
    if _depth[0] == 0:
        for s in SIGNALS:
            previous = _previous.pop(s, None)
            signal.signal(s, signal.SIG_DFL if previous is None else previous)


@contextmanager
def sigterm_raises() -> Iterator[None]:
    """For the block, SIGTERM raises :class:`Interrupted` in this process (main thread only),
    as SIGINT raises KeyboardInterrupt; a process forked from it (a plot worker) keeps
    SIGTERM's default action. The earlier handler is put back after the block."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    owner = os.getpid()

    def handler(signum, frame):
        if os.getpid() != owner:
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        raise Interrupted(signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)
