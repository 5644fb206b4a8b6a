"""Sweep files: many runs of one scenario as data, validated before any run starts.

A sweep file (TOML, format in ``sweeps/README.md``) names a base scenario, optional
experiment overrides, and the parameters to vary::

    scenario = "../scenarios/line.toml"   # relative to this file, or a bundled name
    name = "rate_vs_gain"                 # optional (default: the file's stem)
    [experiment]                          # optional: stop, step, algorithm
    stop = 5.0
    [sweep]
    mode = "grid"                         # grid | random | lhs
    samples = 200                         # random / lhs
    seed = 1                              # random / lhs
    [sweep.parameters]
    "controller.kp1" = [1200.0, 2400.0, 4800.0]               # grid: the values
    "plant.m" = { uniform = [4.0, 6.0] }                      # random / lhs: a distribution

:func:`load` returns a frozen :class:`Sweep` whose :attr:`Sweep.runs` are the runs in a
fixed order (run id = position), each a tuple of (parameter, value). Every value of every
run is checked against the base scenario's model descriptions exactly as a ``--set`` of
``ckc-fmu run`` would be; every problem is an :class:`~ckc_fmu.core.errors.InputError`
naming the sweep file and key (the scenario's :class:`~ckc_fmu.cosim.scenario.Checker`). The
distributions of random and lhs axes are one table, :data:`DISTRIBUTIONS`. Every size the file sets is bounded before anything is
built: the runs (a grid is counted, the product of its axes' lengths, before its runs are
made; ``samples``) at :data:`MAX_RUNS` (core.bounds; a run's steps and memory are bounded by the scenario and the master), the file
itself at :data:`MAX_FILE_BYTES`; numbers out of a double's (an FMI 2.0 Integer's) range
are refused, and ``name`` must be one plain folder name.
"""
from __future__ import annotations

import itertools
import math
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Union

from ..core import bounds
from ..core.errors import InputError
from ..cosim import scenario as scen
from ..cosim.scenario import Checker
from ..cosim.results import sha256_of
from . import identity

MODES = ("grid", "random", "lhs")
_TOP_KEYS = {"scenario", "name", "description", "experiment", "sweep"}
_SWEEP_KEYS = {"mode", "samples", "seed", "parameters"}
_EXPERIMENT_KEYS = {"stop", "step", "algorithm"}

Value = Union[float, int, bool, str]

#: at most this many runs in one sweep (a grid's product of axis lengths, or ``samples``)
MAX_RUNS = bounds.MAX_RUNS
#: a sweep file larger than this is not read [bytes]
MAX_FILE_BYTES = 16 * 1024 * 1024
#: the range of an FMI 2.0 Integer (fmi2Integer is a C int)
INT_RANGE = bounds.INT32


@dataclass(frozen=True)
class Axis:
    """One swept parameter: ``instance.parameter`` and either grid ``values`` or a
    distribution (``kind`` a key of :data:`DISTRIBUTIONS`, ``args`` its checked numbers or choices)."""

    key: str
    values: tuple[Value, ...] = ()
    kind: str = ""
    args: tuple[Value, ...] = ()

    @property
    def instance(self) -> str:
        return self.key.split(".", 1)[0]

    @property
    def parameter(self) -> str:
        return self.key.split(".", 1)[1]


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: the base scenario file, experiment overrides, the axes, and the
    runs (run id = index) as tuples of (``instance.parameter``, value) in axis order."""

    name: str
    file: Path
    scenario_file: Path
    overrides: scen.Overrides
    mode: str
    seed: int
    axes: tuple[Axis, ...]
    runs: tuple[tuple[tuple[str, Value], ...], ...]
    samples: int = 0
    #: the experiment every run has (identity.EXPERIMENT: stop, step [s], algorithm, FMI version)
    experiment: tuple[tuple[str, Any], ...] = ()
    #: identity.base_digest of the base scenario after the overrides, and each FMU's sha256
    base: str = ""
    fmus: tuple[tuple[str, str], ...] = ()

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(a.key for a in self.axes)

    def digest(self, run: int) -> str:
        """The row digest of run ``run`` (see :mod:`.identity`)."""
        return identity.run_digest(self.base, self.runs[run], dict(self.experiment))

    def definition(self) -> dict:
        """What sweep.json records: the definition ``--resume`` compares, and the base's digests."""
        from .. import __version__

        axes = [{"key": a.key, "values": list(a.values)} if a.values else
                {"key": a.key, "kind": a.kind, "args": list(a.args)} for a in self.axes]
        return {"format": identity.FORMAT, "name": self.name, "sweep_file": str(self.file),
                "scenario": str(self.scenario_file), "mode": self.mode, "seed": self.seed,
                "samples": self.samples, "runs": len(self.runs), "axes": axes,
                "experiment": dict(self.experiment), "base": self.base, "fmus": dict(self.fmus),
                "ckc_fmu": __version__}

    def run_overrides(self, run: int) -> scen.Overrides:
        """The base overrides plus this run's parameter values as ``--set`` overrides."""
        sets = tuple((k.split(".", 1)[0], k.split(".", 1)[1], v) for k, v in self.runs[run])
        return scen.Overrides(step=self.overrides.step, stop=self.overrides.stop,
                              algorithm=self.overrides.algorithm, sets=self.overrides.sets + sets)


def load(path: Union[str, Path], resolve_model: scen.ResolveModel) -> Sweep:
    """Read and validate a sweep file (InputError naming file and key otherwise);
    ``resolve_model`` turns the base scenario's model names into built FMUs (see
    :func:`ckc_fmu.cosim.scenario.load`)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: sweep file not found")
    if path.stat().st_size > MAX_FILE_BYTES:
        raise InputError(f"{path}: is {path.stat().st_size} bytes; expected a sweep file of at most "
                         f"{MAX_FILE_BYTES} bytes")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, ValueError) as exc:  # ValueError: a 4300+ digit integer
        raise InputError(f"{path}: not a valid TOML file: {exc}") from None
    return from_dict(data, path, resolve_model)


def from_dict(data: dict, file: Path, resolve_model: scen.ResolveModel) -> Sweep:
    """Validate a parsed sweep file (see :func:`load`); the base scenario is loaded once."""
    ck = Checker(file)
    ck.keys(data, _TOP_KEYS, "")
    name = _name(ck, data.get("name", file.stem))
    scenario_file = _scenario_file(ck, data, file)
    overrides = _experiment(ck, data.get("experiment", {}))
    sw = data.get("sweep")
    if not isinstance(sw, dict):
        raise ck.fail("sweep", "missing or not a table", "a [sweep] table with mode and parameters")
    ck.keys(sw, _SWEEP_KEYS, "sweep")
    mode = ck.choice("sweep.mode", sw.get("mode", "grid"), MODES)
    samples, seed = _sampling(ck, sw, mode)
    base = _base(ck, scenario_file, overrides, resolve_model)
    axes = _axes(ck, sw.get("parameters"), mode, base)
    if mode == "grid":
        _count(ck, axes)
        runs = grid(axes)
    else:
        runs = sample(axes, mode, samples, seed)
        _finite_draws(ck, axes, runs)
    fmus = tuple((c.name, sha256_of(Path(c.fmu))) for c in base.components)
    return Sweep(name, file, scenario_file, overrides, mode, seed, axes, tuple(runs), samples,
                 _experiment_of(base), identity.base_digest(base, dict(fmus)), fmus)


def _name(ck: Checker, name: Any) -> str:
    """The sweep's name: one plain folder name (it makes the default output results/<name>)."""
    if (not isinstance(name, str) or name in ("", ".", "..") or any(c in name for c in "/\\")
            or not name.isprintable() or Path(name).name != name):
        raise ck.fail("name", f"is {name!r}", "a single plain folder name (no '/', not '.' or '..'; the "
                      "default output is results/<name>; to write elsewhere use --out DIR)")
    return name


def _base(ck: Checker, scenario_file: Path, overrides: scen.Overrides, resolve_model) -> scen.Scenario:
    """The base scenario with the experiment overrides; the scenario's own checks bound its
    times and steps (core.bounds), the master's what one run preallocates."""
    from ..cosim.master import check_run

    base = scen.load(scenario_file, overrides, resolve_model=resolve_model)
    check_run(base)
    return base


def _experiment_of(base: scen.Scenario) -> tuple[tuple[str, Any], ...]:
    """(stop, step, algorithm, fmi) of the base scenario after the overrides: what every row ran."""
    versions = sorted({c.fmi_version for c in base.components})
    ex = base.experiment
    return (("stop", float(ex.stop)), ("step", float(ex.step)), ("algorithm", ex.algorithm),
            ("fmi", ",".join(versions)))


def _count(ck: Checker, axes: tuple[Axis, ...]) -> None:
    """Refuse a grid of more than MAX_RUNS runs, counted before it is built."""
    n = math.prod(len(a.values) for a in axes)
    if n > MAX_RUNS:
        sizes = " x ".join(str(len(a.values)) for a in axes)
        raise ck.fail("sweep.parameters", f"the grid is {n} runs ({sizes} values)", f"at most {MAX_RUNS} runs")


def _finite_draws(ck: Checker, axes: tuple[Axis, ...], runs) -> None:
    """Refuse a distribution whose draws overflow a double (a normal's tail, say); a choice's
    values were each checked finite."""
    for j, a in enumerate(axes):
        if any(isinstance(r[j][1], float) and not math.isfinite(r[j][1]) for r in runs):
            raise ck.fail(f"sweep.parameters.\"{a.key}\".{a.kind}", f"{list(a.args)!r} draws values beyond a "
                          "double's range", "a distribution of finite values")


def _real(x: Any) -> bool:
    """A number (not a boolean) that is a finite double, an integer within a double's range included."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    return abs(x) <= sys.float_info.max if isinstance(x, int) else math.isfinite(x)


def _scenario_file(ck: Checker, data: dict, file: Path) -> Path:
    text = data.get("scenario")
    if not isinstance(text, str) or not text:
        raise ck.fail("scenario", "missing" if text is None else f"is {text!r}",
                      "a scenario file relative to the sweep file, or a bundled scenario name")
    candidate = (file.parent / text).resolve()
    if candidate.is_file():
        return candidate
    try:
        return scen.find_scenario(text)
    except InputError as exc:
        raise ck.fail("scenario", f"{text!r} is neither a file next to the sweep file nor a bundled "
                      f"scenario ({exc})") from None


def _experiment(ck: Checker, ex: Any) -> scen.Overrides:
    ck.keys(ck.table(ex, "experiment"), _EXPERIMENT_KEYS, "experiment")
    for k in ("stop", "step"):
        if k in ex and (not _real(ex[k]) or ex[k] <= 0):
            raise ck.fail(f"experiment.{k}", f"is {bounds.show(ex[k])}", "a positive finite time in s")
    if "algorithm" in ex:
        ck.choice("experiment.algorithm", ex["algorithm"], scen.ALGORITHMS)
    return scen.Overrides(step=None if "step" not in ex else float(ex["step"]),
                          stop=None if "stop" not in ex else float(ex["stop"]), algorithm=ex.get("algorithm"),
                          origin=f"{ck.file}: experiment")


def _sampling(ck: Checker, sw: dict, mode: str) -> tuple[int, int]:
    if mode == "grid":
        for k in ("samples", "seed"):
            if k in sw:
                raise ck.fail(f"sweep.{k}", "is given in grid mode", "samples and seed only with random or lhs")
        return 0, 0
    samples, seed = sw.get("samples"), sw.get("seed", 0)
    if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= MAX_RUNS:
        raise ck.fail("sweep.samples", "missing" if samples is None else f"is {bounds.show(samples)}",
                      f"a whole number >= 1 and <= {MAX_RUNS} of runs for mode {mode!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 64:
        raise ck.fail("sweep.seed", f"is {bounds.show(seed)}", "a non-negative integer below 2**64")
    return samples, seed


def _axes(ck: Checker, params: Any, mode: str, base: scen.Scenario) -> tuple[Axis, ...]:
    if not isinstance(params, dict) or not params:
        raise ck.fail("sweep.parameters", "missing or empty", "a table of \"<instance>.<parameter>\" = values")
    axes = []
    for key, spec in params.items():
        where = f"sweep.parameters.\"{key}\""
        var = _variable(ck, where, key, base)
        model = base.component(key.split(".", 1)[0]).model
        if isinstance(spec, dict):
            axes.append(_distribution(ck, where, key, spec, mode, var, model))
        elif isinstance(spec, list):
            if mode != "grid":
                raise ck.fail(where, f"is a list of values in {mode!r} mode",
                              "a distribution " + " | ".join(d.form for d in DISTRIBUTIONS.values()))
            if not spec:
                raise ck.fail(where, "is an empty list", "at least one value")
            axes.append(Axis(key, tuple(_value(ck, where, v, var, model) for v in spec)))
        else:
            raise ck.fail(where, f"is {spec!r}", "a list of values (grid) or a distribution table (random, lhs)")
    return tuple(axes)


def _variable(ck: Checker, where: str, key: str, base: scen.Scenario) -> scen.VariableInfo:
    """The parameter an axis sweeps: ``instance.parameter``, a parameter (not a constant, not an
    input) of one of the base scenario's components."""
    ref = scen.split_ref(key)
    if ref is None:
        raise ck.fail(where, f"{key!r} is not a parameter reference", "\"<instance>.<parameter>\"")
    inst, name = ref
    names = [c.name for c in base.components]
    if inst not in names:
        raise ck.fail(where, f"unknown instance {inst!r}", "one of " + ", ".join(names))
    comp = base.component(inst)
    var = comp.variables.get(name)
    if var is None or var.causality != "parameter" or var.variability == "constant":
        settable = scen.settable_names(comp.variables, inputs=False)
        raise ck.fail(where, f"{comp.model} ({inst}) has no parameter {name!r}{scen.did_you_mean(name, settable)}",
                      "one of " + ", ".join(settable))
    return var


def _value(ck: Checker, where: str, value: Any, var: scen.VariableInfo, model: str) -> Value:
    """A value checked the way the scenario checks a parameter value, and within the range of
    its type (a double; an FMI 2.0 Integer: a C int)."""
    if isinstance(value, int) and not isinstance(value, bool):
        if var.type in ("Integer", "Enumeration") and not INT_RANGE[0] <= value <= INT_RANGE[1]:
            raise ck.fail(where, f"is {bounds.show(value)}", f"an integer in [{INT_RANGE[0]}, {INT_RANGE[1]}] "
                          f"({var.type} of {model})")
        if var.type == "Real" and not _real(value):
            raise ck.fail(where, f"is {bounds.show(value)}", f"a finite number within a double's range (Real of {model})")
    return scen.check_value(f"{ck.file}: {where}", model, {var.name: var}, var.name, value)


def _distribution(ck: Checker, where: str, key: str, spec: dict, mode: str, var: scen.VariableInfo,
                  model: str) -> Axis:
    """An axis of a random or lhs sweep: ``{ <kind> = [args] }``, its args checked by the kind's :class:`Dist`."""
    if mode == "grid":
        raise ck.fail(where, "is a distribution in grid mode", "a list of values (or mode = \"random\" / \"lhs\")")
    if len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
        raise ck.fail(where, f"is {spec!r}", "one of " + ", ".join(d.form for d in DISTRIBUTIONS.values()))
    kind, args = next(iter(spec.items()))
    if not isinstance(args, list) or not args:
        raise ck.fail(f"{where}.{kind}", f"is {args!r}", "a non-empty list")
    return Axis(key, kind=kind, args=DISTRIBUTIONS[kind].check(ck, where, key, args, var, model))


# ---------------------------------------------------------------------------------------------
# the distributions: one table that the parser, the checks, the sampling and the messages read

@dataclass(frozen=True)
class Dist:
    """A distribution a random or lhs axis draws from: ``form``, how a sweep file writes it (for
    messages); ``check(ck, where, key, args, var, model)``, the file's args checked against the
    parameter (InputError naming the file and key otherwise) as the axis's args; ``sample(args, u)``,
    its values at probabilities ``u`` in [0, 1) (an array)."""

    form: str
    check: Callable[[Checker, str, str, list, scen.VariableInfo, str], tuple]
    sample: Callable[[tuple, Any], list]


def _two_reals(ck: Checker, where: str, kind: str, key: str, args: list, var: scen.VariableInfo) -> tuple[float, float]:
    """The two numbers of a distribution of a Real parameter."""
    if var.type != "Real":
        raise ck.fail(where, f"{kind} needs a Real parameter, {key} is {var.type}", DISTRIBUTIONS["choice"].form)
    if len(args) != 2 or not all(_real(a) for a in args):
        raise ck.fail(f"{where}.{kind}", f"is [{', '.join(bounds.show(a) for a in args)}]",
                      "two finite numbers within a double's range")
    return float(args[0]), float(args[1])


def _check_uniform(ck: Checker, where: str, key: str, args: list, var, model: str) -> tuple[float, float]:
    lo, hi = _two_reals(ck, where, "uniform", key, args, var)
    if not lo < hi:
        raise ck.fail(f"{where}.uniform", f"lower bound {lo!r} is not below the upper bound {hi!r}", "[lo, hi], lo < hi")
    if not math.isfinite(hi - lo):
        raise ck.fail(f"{where}.uniform", f"the width {hi!r} - ({lo!r}) is beyond a double's range",
                      "bounds less than 1.7e308 apart")
    return lo, hi


def _check_normal(ck: Checker, where: str, key: str, args: list, var, model: str) -> tuple[float, float]:
    mean, std = _two_reals(ck, where, "normal", key, args, var)
    if std < 0:
        raise ck.fail(f"{where}.normal", f"standard deviation {std!r} is negative", "[mean, std], std >= 0")
    return mean, std


def _check_choice(ck: Checker, where: str, key: str, args: list, var, model: str) -> tuple[Value, ...]:
    return tuple(_value(ck, where, v, var, model) for v in args)


def _sample_uniform(args: tuple, u) -> list[float]:
    lo, hi = args
    return [float(lo + (hi - lo) * p) for p in u]


def _sample_normal(args: tuple, u) -> list[float]:
    from scipy.stats import norm

    mean, std = args
    return [float(v) for v in norm.ppf(u, loc=mean, scale=std)] if std > 0 else [float(mean)] * len(u)


def _sample_choice(args: tuple, u) -> list[Value]:
    n = len(args)
    return [args[min(n - 1, int(p * n))] for p in u]


#: the distributions of random and lhs sweeps, by the name a sweep file gives them
DISTRIBUTIONS: dict[str, Dist] = {
    "uniform": Dist("{ uniform = [lo, hi] }", _check_uniform, _sample_uniform),
    "normal": Dist("{ normal = [mean, std] }", _check_normal, _sample_normal),
    "choice": Dist("{ choice = [..] }", _check_choice, _sample_choice),
}


# ---------------------------------------------------------------------------------------------
# the runs

def grid(axes: tuple[Axis, ...]) -> list[tuple[tuple[str, Value], ...]]:
    """The cartesian product of the axes' values, last axis fastest."""
    keys = [a.key for a in axes]
    return [tuple(zip(keys, combo)) for combo in itertools.product(*(a.values for a in axes))]


def sample(axes: tuple[Axis, ...], mode: str, samples: int, seed: int) -> list[tuple[tuple[str, Value], ...]]:
    """``samples`` runs drawn from the axes' distributions: independent (random) or one
    latin hypercube over all axes (lhs); numpy's PCG64 / scipy's LatinHypercube seeded
    with ``seed``, so the same file gives the same runs."""
    import numpy as np

    if mode == "lhs":
        from scipy.stats import qmc

        u = qmc.LatinHypercube(d=len(axes), seed=np.random.default_rng(seed)).random(samples)
    else:
        u = np.random.default_rng(seed).random((samples, len(axes)))
    columns = [DISTRIBUTIONS[a.kind].sample(a.args, u[:, j]) for j, a in enumerate(axes)]
    return [tuple((a.key, columns[j][i]) for j, a in enumerate(axes)) for i in range(samples)]


def describe(s: Sweep) -> str:
    """One line: name, mode, number of runs and axes."""
    axes = ", ".join(f"{a.key} ({len(a.values)} values)" if a.values else f"{a.key} ~ {a.kind}{list(a.args)}"
                     for a in s.axes)
    return f"{s.name}: {s.mode}, {len(s.runs)} runs over {axes}"
