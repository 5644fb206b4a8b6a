"""Bounds on every number a file or an argument sets: the ranges, the counts and the sizes, in one place.

A number that reaches a run, a design or an animation from a scenario file, a ``--set`` /
``--stop`` / ``--step`` override or a command-line option passes :func:`finite` (a finite
number in a range) or :func:`count` (an integer in a range); a size made of several of them
(the steps of a run, the bytes it preallocates, the frames of an animation) passes
:func:`check_count` or :func:`check_memory` *before* anything is allocated. Each refusal is
an :class:`~ckc_fmu.core.errors.InputError` (exit status 2), one line naming the key (a
scenario key after its file, ``file: experiment.stop``, or an option, ``--stop``), the value
and what was expected, limits included. No numpy here: huge integers, NaN and infinities are
judged without converting them first (a 400-digit integer does not overflow on the way in).

Units: times [s], rates [Hz], frequencies [rad/s], memory [bytes].
"""
from __future__ import annotations

import math
import os
from typing import Any, Optional

from .errors import InputError

#: [s] largest |time| of an experiment (start, stop, step, output interval, settling time): ~31.7 years
TIME_LIMIT = 1e9
#: the most communication steps one run may take; the environment variable overrides it
MAX_STEPS = 10 ** 8
MAX_STEPS_ENV = "CKC_FMU_MAX_STEPS"
#: a run of more communication steps than this gets a one-line warning with its estimated time
LONG_RUN_STEPS = 10 ** 6
#: [s] rough wall time of one communication step per component (the bundled line scenario,
#: three Python FMUs: ~50 us per step on one core of the development machine)
STEP_COST_PER_COMPONENT = 17e-6
#: the share of the available memory one run may preallocate (its recorder, its pacing statistics)
MEMORY_SHARE = 0.5
#: the FMI 2.0 fmi2Integer range (a C int): an Integer parameter outside it would wrap around silently
INT32 = (-2 ** 31, 2 ** 31 - 1)
#: the longest String parameter value [characters]
MAX_STRING = 65536
#: the most numbers in one comma-separated option (``--rates 3,10,...``)
MAX_LIST = 1000

# ``ckc-fmu design``: the ranges in which its numerics stay finite and meaningful (checked
# over the corners, warnings as errors), far wider than any gain this robot can use
#: [Hz] sample rates of ``--rates``
RATE_RANGE = (1e-3, 1e6)
#: [N/m, N s/m] largest P and D gain of ``--gains``
GAIN_MAX = 1e9
#: [rad/s] natural frequencies of ``--wn``
WN_RANGE = (1e-3, 1e5)
#: [1] damping ratios of ``--zeta``
ZETA_RANGE = (1e-3, 100.0)
#: [1/s] magnitudes of the poles of ``--poles``
POLE_RANGE = (1e-6, 1e7)
#: configurations per path of ``--path-points``
PATH_POINTS = (2, 10_000)

# ``ckc-fmu animate``
#: the most frames of one animation (33 minutes at 25 frames per second)
MAX_FRAMES = 50_000
#: [1/s] frames per second of playback (a GIF's frame delay is a 16-bit count of centiseconds)
FPS_RANGE = (0.01, 1000.0)

# ``ckc-fmu sweep``
#: the most runs of one sweep (``sweep.samples``, a grid's product of axis sizes)
MAX_RUNS = 10 ** 6


def show(v: Any) -> str:
    """A value as a message shows it: a huge integer by its first digits and its length."""
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) >= 10 ** 21:
        digits = str(abs(v))
        return f"{'-' if v < 0 else ''}{digits[:6]}... ({len(digits)} digits)"
    text = repr(v)
    return text if len(text) <= 80 else text[:77] + "..."


def _fail(key: str, problem: str, expected: str) -> InputError:
    return InputError(f"{key}: {problem}; expected {expected}")


def _span(lo: float, hi: float, lo_open: bool, unit: str) -> str:
    """The range as text: 'in (0, 1e+09] s', '>= 0 s', '<= 5', '' (no bounds)."""
    u = f" {unit}" if unit else ""
    if lo == -math.inf and hi == math.inf:
        return f"in {unit}" if unit else ""
    if hi == math.inf:
        return f"{'>' if lo_open else '>='} {lo:g}{u}"
    if lo == -math.inf:
        return f"<= {hi:g}{u}"
    return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}]{u}"


def finite(key: str, value: Any, lo: float = -math.inf, hi: float = math.inf, *, lo_open: bool = False,
           unit: str = "", what: str = "a number") -> float:
    """``value`` as a float if it is a finite number in [lo, hi] (lo excluded with ``lo_open``);
    InputError naming ``key`` otherwise, ``what`` and the range as the expectation. A bool or
    a string is not a number; an integer too large for a float is out of range (no OverflowError)."""
    expected = f"{what} {_span(lo, hi, lo_open, unit)}".rstrip()
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = {bool: "a boolean", str: "a string"}.get(type(value), f"a {type(value).__name__}")
        raise _fail(key, f"is {kind} ({show(value)})", expected)
    try:
        v = float(value)
    except OverflowError:  # an int beyond +-1.8e308
        raise _fail(key, f"is {show(value)}, too large for a number", expected) from None
    if not math.isfinite(v):
        raise _fail(key, f"is {show(value)}, not a finite number", expected)
    if v > hi or v < lo or (lo_open and v <= lo):
        raise _fail(key, f"is {show(value)}{' ' + unit if unit else ''}", expected)
    return v


def count(key: str, value: Any, lo: int, hi: int, what: str = "an integer") -> int:
    """``value`` as an int if it is an integer in [lo, hi]; InputError naming ``key`` otherwise
    (a float with an integer value, 1e3, is not an integer: say what you mean)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise _fail(key, f"is {show(value)}", f"{what} in [{lo}, {hi}]")
    if not lo <= value <= hi:
        raise _fail(key, f"is {show(value)}", f"{what} in [{lo}, {hi}]")
    return value


def parse_count(key: str, text: str, lo: int, hi: int, what: str = "an integer") -> int:
    """A command-line integer (``--path-points 60``) checked by :func:`count`."""
    try:
        value = int(str(text).strip(), 10)
    except ValueError:
        raise _fail(key, f"{text!r} is not an integer", f"{what} in [{lo}, {hi}]") from None
    return count(key, value, lo, hi, what)


def max_steps() -> int:
    """The step limit of one run: :data:`MAX_STEPS`, or the environment's ``CKC_FMU_MAX_STEPS``."""
    text = os.environ.get(MAX_STEPS_ENV)
    if text is None:
        return MAX_STEPS
    return parse_count(f"environment variable {MAX_STEPS_ENV}", text, 1, 10 ** 15, "a number of steps")


def check_count(key: str, n: float, limit: int, what: str, hint: str) -> int:
    """A size computed from other values (``n``, possibly a huge float, inf or NaN) as an int if
    it is at most ``limit``; InputError naming ``key`` otherwise: ``what`` = n, the limit, and
    ``hint`` (how to get under it). Checked before anything of that size exists."""
    if not n <= limit:  # also NaN
        size = f"{n:,.0f}" if n < 1e15 else f"{n:.3g}"  # (NaN: 'nan')
        raise _fail(key, f"{what} = {size}, more than the limit of {limit:,}", hint)
    return int(round(n))


def available_memory() -> Optional[int]:
    """[bytes] of memory available to a new allocation (Linux: MemAvailable; else free physical
    pages); None when the system does not say."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def memory_limit() -> Optional[int]:
    """[bytes] one run may preallocate: :data:`MEMORY_SHARE` of :func:`available_memory` (None: unknown)."""
    avail = available_memory()
    return None if avail is None else int(avail * MEMORY_SHARE)


def check_memory(key: str, nbytes: float, what: str, hint: str) -> None:
    """InputError naming ``key`` when ``nbytes`` (what ``what`` would preallocate) exceeds
    :func:`memory_limit`; ``hint`` says how to need less."""
    limit = memory_limit()
    if limit is not None and not nbytes <= limit:
        raise _fail(key, f"{what} would need {_bytes(nbytes)}, more than the limit of {_bytes(limit)} "
                    f"({MEMORY_SHARE:.0%} of the {_bytes(limit / MEMORY_SHARE)} of memory available)", hint)


def _bytes(n: float) -> str:
    for unit, size in (("TiB", 2 ** 40), ("GiB", 2 ** 30), ("MiB", 2 ** 20), ("KiB", 2 ** 10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} bytes"


def run_time_estimate(steps: int, components: int) -> float:
    """[s] rough wall time of ``steps`` communication steps of ``components`` in-process FMUs."""
    return steps * max(1, components) * STEP_COST_PER_COMPONENT


def duration(seconds: float) -> str:
    """A rough duration as text: '40 s', '12 min', '3.2 h', '5.1 days'."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"
