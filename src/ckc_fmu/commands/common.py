"""Argument helpers shared by the verbs, and the one way they load a scenario."""
from __future__ import annotations

import math
from pathlib import Path

from ..core import bounds
from ..core.errors import InputError
from ..cosim.scenario import ALGORITHMS, Overrides, Scenario


def parse_floats(text: str, count: int | None, option: str, expected: str, lo: float = -math.inf,
                 hi: float = math.inf, unit: str = "", what: str = "a number") -> list[float]:
    """Parse 'a,b,...' into finite floats (at most core.bounds.MAX_LIST of them), each in
    [lo, hi] [unit] when a range is given; InputError naming the option otherwise."""
    parts = [s.strip() for s in text.split(",")]
    if len(parts) > bounds.MAX_LIST:
        raise InputError(f"{option}: {len(parts)} numbers; expected at most {bounds.MAX_LIST} ({expected})")
    try:
        values = [float(s) for s in parts]
    except ValueError:
        raise InputError(f"{option} {bounds.show(text)}: expected {expected}, comma-separated numbers") from None
    if count is not None and len(values) != count:
        raise InputError(f"{option} {bounds.show(text)}: expected {count} numbers ({expected}), got {len(values)}")
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{option} {bounds.show(text)}: expected finite numbers ({expected})")
    for v in values:
        bounds.finite(f"{option} {bounds.show(text)}", v, lo, hi, unit=unit, what=what)
    return values


def output_dir(path, option: str, given=None) -> Path:
    """Create the output folder ``path`` (with its parents); InputError naming ``option`` if it cannot be."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        why = (f"{path} or one of its parents is a file, not a folder"
               if isinstance(exc, (FileExistsError, NotADirectoryError)) else f"{exc.strerror or exc}")
        raise InputError(f"{option} {given or path}: cannot create the output folder ({why})") from None
    return path


def output_file(path, option: str) -> Path:
    """Check that the file ``path`` can be written (its folder is created); InputError naming ``option`` otherwise."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{option} {path}: is a folder; expected a file name")
    output_dir(path.parent, option, given=path)
    return path


def add_scenario_overrides(ap, step_help: str = "communication step [s] (overrides the file)",
                           stop_help: str = "stop time [s] (overrides the file)") -> None:
    """The scenario options shared by run, export-ssp and export-fmu: SCENARIO, --algorithm, --step, --stop, --set."""
    ap.add_argument("scenario", metavar="SCENARIO", help="scenario file (TOML or .ssp), or the name of a bundled scenario "
                    "(ckc-fmu scenarios), e.g. scenarios/line.toml or line")
    ap.add_argument("--algorithm", choices=ALGORITHMS, help="master algorithm (overrides the file)")
    ap.add_argument("--step", type=float, metavar="H", help=step_help)
    ap.add_argument("--stop", type=float, metavar="T", help=stop_help)
    ap.add_argument("--set", action="append", default=[], metavar="INST.PARAM=VALUE",
                    help="set a parameter, e.g. --set controller.kp1=2000 (repeatable)")


def scenario_overrides(args, extra_sets: tuple = ()) -> Overrides:
    """The overrides of :func:`add_scenario_overrides`' options (and ``--realtime`` where the verb
    has it); ``extra_sets`` ((inst, param, value), ...) come after the ``--set`` items."""
    return Overrides(step=args.step, stop=args.stop, algorithm=args.algorithm,
                     realtime=getattr(args, "realtime", None),
                     sets=Overrides.parse_sets(args.set) + tuple(extra_sets))


def add_fmi_option(ap) -> None:
    """--fmi VERSION of run and sweep: which builds the model names of a scenario resolve to."""
    ap.add_argument("--fmi", metavar="VERSION", default="2",
                    help="FMI version of the FMUs a scenario names by model name: 2 (default) or 3 "
                         "(the FMI 3.0 builds, needs pythonfmu3); FMUs given as files run as they are")


def fmi_version(args) -> int:
    """--fmi (:func:`add_fmi_option`): 2 or 3 (one version: the model names resolve to one build);
    InputError otherwise."""
    from ..export.build.versions import parse_one

    return parse_one(getattr(args, "fmi", "2"), "--fmi", "a run uses one FMI version for its model names")


def load_scenario(text: str, overrides: Overrides = Overrides(), fmi: int = 2, fmus=None,
                  announce: bool = True) -> Scenario:
    """The validated scenario a SCENARIO argument names: a TOML file, an SSP archive (.ssp) or
    a bundled scenario's name (``line``); model names are built on demand, as FMI ``fmi`` (2 or
    3) FMUs (``announce``: saying so on a terminal, see :func:`announcing`), or taken from the
    folder ``fmus`` (``run --fmus DIR``, see :func:`from_folder`); an SSP archive's embedded
    FMUs are used as they are. InputError on bad input."""
    import functools

    from ..cosim.scenario import find_scenario, load
    from ..export.build.versions import resolve_model

    from ..cosim.master import check_run

    if str(text).lower().endswith(".ssp"):  # ssp.schema.is_ssp, without importing the SSP modules for TOML runs
        from ..export.ssp.read import load_ssp

        scenario = load_ssp(text, overrides)
    else:
        resolve = (functools.partial(resolve_model, fmi=fmi) if fmus is None
                   else functools.partial(from_folder, Path(fmus), fmi=fmi))
        if fmus is None and announce:
            resolve = announcing(resolve, fmi)
        scenario = load(find_scenario(text), overrides, resolve_model=resolve)
    check_run(scenario)  # no algebraic loop, and the run's recorder fits in memory
    return scenario


def announcing(resolve, fmi: int = 2, stream=None):
    """``resolve`` (a resolve_model) that first says on ``stream`` (default stderr), when it is a
    terminal, which FMU it is about to build: the few seconds of a first run are not silent."""
    import sys

    from ..export.build.versions import stale_build

    def resolve_and_say(name: str, where: str) -> Path:
        out = stream if stream is not None else sys.stderr
        target = stale_build(name, fmi) if isatty(out) else None  # (off a terminal: no second up-to-date check)
        if target is not None:
            out.write(f"ckc-fmu: building {target.name} into {target.parent} (once: later runs reuse it "
                      "until its sources change)\n")
            out.flush()
        return resolve(name, where)

    return resolve_and_say


def isatty(stream) -> bool:
    """Whether ``stream`` is a terminal (False for anything that cannot say)."""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


def from_folder(folder: Path, name: str, where: str, fmi: int = 2) -> Path:
    """``run --fmus DIR``'s resolve_model: the build of model ``name`` in ``folder`` (in its
    ``fmi3/`` for FMI 3, as ``ckc-fmu build --out DIR`` writes them), never built here;
    InputError naming --fmus when it is not there or is not the build of the installed
    sources (stale)."""
    from ..export.build.versions import build_command, builder

    b = builder(fmi)
    tables = b.tables()
    if name not in tables:
        raise InputError(f"{where}: unknown FMU model {name!r}; expected a built model name "
                         f"({', '.join(sorted(tables))}) or a path ending in .fmu")
    path = b.folder(folder) / f"{name}.fmu"
    again = build_command(fmi, folder)
    if not path.is_file():
        raise InputError(f"--fmus {folder}: no {path.relative_to(folder)} there ({where} names model {name}); "
                         f"build it with '{again}'")
    if not b.is_up_to_date(tables[name], path):
        raise InputError(f"--fmus {folder}: {path} is not the build of this ckc-fmu's sources (an older "
                         f"build?); rebuild it with '{again}'")
    return path


def warn_long_run(scenario: Scenario, verb: str = "run") -> None:
    """One line on stderr before a run of more than core.bounds.LONG_RUN_STEPS communication
    steps: how many, and roughly how long they will take."""
    import sys

    ex = scenario.experiment
    if ex.steps <= bounds.LONG_RUN_STEPS:
        return
    estimate = bounds.run_time_estimate(ex.steps, len(scenario.components))
    span = ex.stop - ex.start
    if ex.realtime:
        when = (f"need roughly {bounds.duration(estimate)} of computing for {bounds.duration(span)} paced to "
                f"the wall clock{' (deadlines will be missed)' if estimate > span else ''}")
    else:
        when = f"will take roughly {bounds.duration(estimate)}"
    print(f"ckc-fmu {verb}: warning: {ex.steps:,} communication steps of {ex.step:g} s {when} "
          "(a longer --step or experiment.step is faster)", file=sys.stderr, flush=True)
