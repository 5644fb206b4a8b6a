"""Opt-in real-time scheduling of this process: SCHED_FIFO priority, locked memory, CPU affinity.

    warnings = apply_rt_priority(50, cpus={1})
    for w in warnings: print(w, file=sys.stderr)   # the run goes on either way

``apply_rt_priority`` asks the OS for ``SCHED_FIFO`` at ``priority`` (1..99, Linux) with
``os.sched_setscheduler``, locks the process's memory with ``mlockall`` (through ctypes;
``MCL_FUTURE`` too when the memory-lock limit is unlimited, else only the pages mapped now,
so that later allocations cannot fail on the limit) and pins the process to ``cpus`` with
``os.sched_setaffinity``. What the OS refuses (no privilege, no such call on this platform)
is collected into one warning per request; nothing raises for a refusal. Bad arguments
(priority out of range, an empty CPU set) raise ValueError.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
from typing import Iterable, Optional

MCL_CURRENT = 1
MCL_FUTURE = 2


def parse_cpus(text: str) -> set[int]:
    """CPU numbers from a list such as ``'1'``, ``'0,2'`` or ``'0-3'`` (ValueError if malformed)."""
    cpus: set[int] = set()
    for part in (p.strip() for p in str(text).split(",")):
        lo, sep, hi = part.partition("-")
        try:
            a = int(lo)
            b = int(hi) if sep else a
        except ValueError:
            raise ValueError(f"CPU list {text!r}: {part!r} is not a number or a range a-b") from None
        if a < 0 or b < a:
            raise ValueError(f"CPU list {text!r}: {part!r} is not a valid range")
        cpus.update(range(a, b + 1))
    return cpus


def check_priority(priority: int) -> int:
    """``priority`` if it is a valid SCHED_FIFO priority (0 = off); ValueError otherwise."""
    top = os.sched_get_priority_max(os.SCHED_FIFO) if hasattr(os, "SCHED_FIFO") else 99
    if not (isinstance(priority, int) and 0 <= priority <= top):
        raise ValueError(f"real-time priority must be an integer in 1..{top} (0: off), got {priority!r}")
    return priority


def apply_rt_priority(priority: int, cpus: Optional[Iterable[int]] = None) -> list[str]:
    """Ask for SCHED_FIFO ``priority`` and locked memory (priority > 0) and the CPU set ``cpus``.

    Returns the warnings (one per refused request, each saying the run goes on without it)."""
    check_priority(priority)
    warnings = []
    if cpus is not None:
        cpus = set(cpus)
        if not cpus:
            raise ValueError("CPU affinity needs at least one CPU")
        try:
            os.sched_setaffinity(0, cpus)
        except (OSError, AttributeError, ValueError) as exc:
            warnings.append(f"CPU affinity {sorted(cpus)} refused by the OS ({_reason(exc)}); running on any CPU")
    if priority:
        refused = []
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (OSError, AttributeError) as exc:
            refused.append(f"SCHED_FIFO priority {priority}: {_reason(exc)}")
        err = _lock_memory()
        if err:
            refused.append(f"mlockall: {err}")
        if refused:
            warnings.append(f"real-time scheduling refused by the OS ({'; '.join(refused)}); the run goes on "
                            f"without it (root or CAP_SYS_NICE / CAP_IPC_LOCK may use it)")
    return warnings


def _lock_memory() -> str:
    """Lock the process's pages; '' on success, the reason otherwise."""
    try:
        import resource
        unlimited = resource.getrlimit(resource.RLIMIT_MEMLOCK)[0] == resource.RLIM_INFINITY
    except (ImportError, AttributeError, OSError):
        unlimited = False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        rc = libc.mlockall(MCL_CURRENT | (MCL_FUTURE if unlimited else 0))
    except (OSError, AttributeError) as exc:
        return f"not available ({exc})"
    if rc != 0:
        return os.strerror(ctypes.get_errno())
    return ""


def current_policy() -> str:
    """'fifo N', 'other' ... : this process's scheduling policy and priority (for reports)."""
    try:
        policy = os.sched_getscheduler(0)
        prio = os.sched_getparam(0).sched_priority
    except (OSError, AttributeError):
        return "unknown"
    names = {getattr(os, n): n[6:].lower() for n in ("SCHED_OTHER", "SCHED_FIFO", "SCHED_RR", "SCHED_BATCH",
                                                      "SCHED_IDLE") if hasattr(os, n)}
    return f"{names.get(policy, str(policy))} {prio}"


def _reason(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
