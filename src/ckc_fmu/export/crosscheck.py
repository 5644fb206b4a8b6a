"""The FMUs in the fmi-cross-check layout, with reference results from our own runs.

The FMI community's convention for showing that an exported FMU runs in other tools
(https://github.com/modelica/fmi-cross-check) is one folder per FMU::

    fmus/<fmi version>/<cs|me>/<platform>/ckc-fmu/<version>/<Model>/
        <Model>.fmu        the FMU
        <Model>_in.csv     its inputs over time (models with inputs)
        <Model>_ref.csv    the reference result: its outputs over time
        <Model>_ref.opt    StartTime, StopTime, StepSize, RelTol of the reference run
        ReadMe.md          what the model is, how the reference was made

which ``python -m fmpy.cross_check.validate_vendor_repo DIR`` checks (FMU readable and of its
folder's FMI version and kind, CSV variables in the FMU, time increasing, options complete,
files small enough). The platform folder is ``linux64`` for FMI 2.0 and the FMI 3.0 platform
tuple ``x86_64-linux`` for FMI 3.0.

The inputs are the line study's recorded signals at the model's input ports (what the
scenario connects to them, sampled every :data:`SAMPLE` s), so the plant is driven by the
controller's forces of a closed-loop run and the controller by the path and plant signals.
The reference is fmpy's ``simulate_fmu`` of the FMU under those inputs with the options of
``_ref.opt`` (co-simulation: the step; model exchange: CVode at RelTol), outputs every
:data:`SAMPLE` s. HardwarePlant is left out: it needs a robot I/O server to talk to.
"""
from __future__ import annotations

import platform
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from .. import __version__
from ..core.errors import InputError
from .standalone import is_standalone

TOOL = "ckc-fmu"
#: sampling interval of the inputs and the reference results [s]
SAMPLE = 1e-2
#: relative tolerance of the model-exchange reference runs (CVode)
REL_TOL = 1e-8
#: FMI version -> platform folder name
PLATFORMS = {"2.0": "linux64", "3.0": "x86_64-linux"}
#: models without a standalone run (a robot I/O server is needed)
LEFT_OUT = {"HardwarePlant": "needs a robot I/O server (ckc-fmu robot-server) to run"}
#: model-exchange model -> the co-simulation model whose scenario inputs it takes
INPUTS_OF = {"CkcPlantME": "CkcPlant"}


@dataclass(frozen=True)
class Entry:
    """One FMU to lay out: model name, FMI version ("2.0" | "3.0"), kind ("cs" | "me"), file, and
    the FMI library that built it ("pythonfmu" | "pythonfmu3")."""

    model: str
    fmi: str
    kind: str
    fmu: Path
    library: str

    def folder(self, root: Path) -> Path:
        return Path(root) / "fmus" / self.fmi / self.kind / PLATFORMS[self.fmi] / TOOL / __version__ / self.model


def recorded_inputs(scenario, result) -> dict[str, dict[str, np.ndarray]]:
    """model -> {input name: recorded signal} from a run of ``scenario``: for every component
    (one per model), the recorded column of what each input's connection feeds it; plus the
    time as ``"time"``. Sampled every :data:`SAMPLE` s."""
    t = result.time
    every = max(1, int(round(SAMPLE / (t[1] - t[0])))) if len(t) > 1 else 1
    out = {}
    for c in scenario.components:
        series = {"time": t[::every]}
        for conn in scenario.connections:
            if conn.target[0] == c.name:
                series[conn.target[1]] = result[f"{conn.source[0]}.{conn.source[1]}"][::every]
        out[c.model] = series
    return out


def write_csv(path: Path, series: Mapping[str, np.ndarray]) -> None:
    """A cross-check CSV (time first) in the results.csv format (:func:`ckc_fmu.cosim.results.write_csv`)."""
    from ..cosim.results import write_csv as write_results

    names = list(series)
    write_results(path, names, np.column_stack([np.asarray(series[n], dtype=float) for n in names]))


def reference(entry: Entry, inputs: Optional[Mapping[str, np.ndarray]], stop: float, step: float) -> dict:
    """fmpy's simulation of the FMU under ``inputs`` (None: no inputs): name -> signal."""
    from fmpy import read_model_description, simulate_fmu

    md = read_model_description(str(entry.fmu))
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    signal = None
    if inputs:
        names = [n for n in inputs if n != "time"]
        signal = np.array(list(zip(*(inputs[n] for n in ["time", *names]))),
                          dtype=[("time", float)] + [(n, float) for n in names])
    # fmpy's communication step of a co-simulation FMU is its output interval, and it sets a
    # model-exchange FMU's inputs at the output points: both at the step, then thinned out
    kw = dict(solver="CVode", relative_tolerance=REL_TOL) if entry.kind == "me" else {}
    r = simulate_fmu(str(entry.fmu), start_time=0.0, stop_time=stop, input=signal, output=outputs,
                     output_interval=step, **kw)
    every = max(1, int(round(SAMPLE / step)))
    return {"time": r["time"][::every], **{n: r[n][::every] for n in outputs}}


def _readme(entry: Entry, inputs: Optional[Mapping], stop: float, step: float, scenario_name: str) -> str:
    how = (f"CVode at relative tolerance {REL_TOL:g}" if entry.kind == "me"
           else f"communication step {step:g} s")
    fed = (f"the inputs {', '.join(n for n in inputs if n != 'time')} recorded in the {scenario_name!r} "
           f"study (ckc-fmu run), sampled every {SAMPLE:g} s" if inputs else "no inputs")
    return (f"# {entry.model} (FMI {entry.fmi}, {'model exchange' if entry.kind == 'me' else 'co-simulation'})\n\n"
            f"Exported by ckc-fmu {__version__} ({entry.library}) on "
            f"{platform.system()} {platform.machine()}, Python {platform.python_version()}. "
            + ("The FMU is standalone: it carries the Python runtime its code needs, the importing Linux "
               "machine needs no Python (see the FMU's documentation/standalone.txt).\n\n"
               if is_standalone(entry.fmu) else
               "The FMU runs Python code: the importing machine needs Python with numpy (see the FMU's "
               "documentation/ folder).\n\n") +
            f"Reference: fmpy's simulate_fmu from 0 to {stop:g} s, {how}, outputs every {SAMPLE:g} s, "
            f"under {fed}.\n")


def write_entry(root: Path, entry: Entry, inputs: Optional[Mapping[str, np.ndarray]], stop: float, step: float,
                scenario_name: str) -> Path:
    """The folder of one FMU with its files; returns the folder."""
    folder = entry.folder(root)
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(entry.fmu, folder / f"{entry.model}.fmu")
    if inputs:
        write_csv(folder / f"{entry.model}_in.csv", inputs)
    write_csv(folder / f"{entry.model}_ref.csv", reference(entry, inputs, stop, step))
    rel_tol = REL_TOL if entry.kind == "me" else 1e-6
    (folder / f"{entry.model}_ref.opt").write_text(
        f"StartTime,0.0\nStopTime,{stop!r}\nStepSize,{step!r}\nRelTol,{rel_tol!r}\n")
    (folder / "ReadMe.md").write_text(_readme(entry, inputs, stop, step, scenario_name))
    return folder


def export(root: Path, entries: Sequence[Entry], scenario, result) -> list[Path]:
    """Every entry's folder under ``root`` (inputs from ``result``, a run of ``scenario``)."""
    if not entries:
        raise InputError("export-crosscheck: no FMU to export")
    inputs = recorded_inputs(scenario, result)
    stop, step = float(scenario.experiment.stop), float(scenario.experiment.step)
    out = []
    for e in entries:
        fed = inputs.get(INPUTS_OF.get(e.model, e.model))
        out.append(write_entry(root, e, fed if fed and len(fed) > 1 else None, stop, step, scenario.name))
    return out
