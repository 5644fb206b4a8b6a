"""What determines a sweep's rows: the experiment, a digest per run, and the sweep definition.

A row of ``runs.csv`` carries the experiment it ran (``stop`` [s], ``step`` [s],
``algorithm``, ``fmi``, the FMI version of the FMUs) and ``digest``, the first 16 hex
digits of the sha256 of (the base scenario's content after the sweep's experiment
overrides, with each FMU named by the sha256 of its file, and the ckc-fmu version; the
run's swept values; the experiment). Two rows with the same digest ran the same co-simulation.

The sweep definition (mode, seed, samples, axes, number of runs, experiment) is written
as ``sweep.json`` beside runs.csv; ``--resume`` compares it with the sweep file's
exactly (:func:`differences`) and refuses another one.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from typing import Any, Iterable

#: the experiment columns of a row, in order
EXPERIMENT = ("stop", "step", "algorithm", "fmi")
#: sweep.json's format version
FORMAT = 1


def canonical(obj: Any) -> str:
    """JSON with sorted keys and no spaces (floats as their shortest repr): equal text, equal content."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _sha(obj: Any) -> str:
    return hashlib.sha256(canonical(obj).encode("utf-8")).hexdigest()


def scenario_content(scenario, fmu_hashes: dict[str, str]) -> dict:
    """The parts of a validated :class:`~ckc_fmu.cosim.scenario.Scenario` that decide its
    results, with each component's FMU as the sha256 of its file (``fmu_hashes``: instance
    -> hex) instead of its path, and the version of ckc-fmu (its master steps them); name,
    description and file paths are left out."""
    from .. import __version__

    return {
        "ckc_fmu": __version__,  # the master that steps them
        "experiment": asdict(scenario.experiment),
        "components": [{"name": c.name, "model": c.model, "guid": c.guid, "fmu_sha256": fmu_hashes[c.name],
                        "parameters": [[n, v] for n, v in c.parameters]} for c in scenario.components],
        "connections": [[list(c.source), list(c.target)] for c in scenario.connections],
        "record": [list(r) for r in scenario.record],
        "metrics": asdict(scenario.metrics),
        "guard": asdict(scenario.guard),
    }


def base_digest(scenario, fmu_hashes: dict[str, str]) -> str:
    """sha256 (hex) of :func:`scenario_content`."""
    return _sha(scenario_content(scenario, fmu_hashes))


def run_digest(base: str, values: Iterable[tuple[str, Any]], experiment: dict) -> str:
    """A row's digest: 16 hex digits of the sha256 of the base digest, the run's
    (parameter, value) pairs in axis order and the experiment."""
    return _sha({"base": base, "values": [[k, v] for k, v in values], "experiment": experiment})[:16]


def differences(here: dict, there: dict, where: str) -> list[str]:
    """What differs between two sweep definitions (this sweep file's, and the one recorded
    in ``where``), one phrase each: ``"stop 8.0 here, 4.0 in <where>"``."""
    out = []
    ex_b = there.get("experiment") if isinstance(there.get("experiment"), dict) else {}
    axes_there = there.get("axes") if isinstance(there.get("axes"), list) else []
    for key in ("mode", "seed", "samples", "runs"):
        if here.get(key) != there.get(key):
            out.append(f"{key} {here.get(key)!r} here, {there.get(key)!r} in {where}")
    for key in EXPERIMENT:
        a, b = here["experiment"].get(key), ex_b.get(key)
        if a != b:
            out.append(f"{key} {a!r} here, {b!r} in {where}")
    axes_a = {a["key"]: a for a in here["axes"]}
    axes_b = {a["key"]: a for a in axes_there if isinstance(a, dict) and isinstance(a.get("key"), str)}
    if list(axes_a) != list(axes_b):
        out.append(f"swept parameters {list(axes_a)} here, {list(axes_b)} in {where}")
    else:
        for k, a in axes_a.items():
            if canonical(a) != canonical(axes_b[k]):
                out.append(f"{k} {_axis_text(a)} here, {_axis_text(axes_b[k])} in {where}")
    return out


def _axis_text(axis: dict) -> str:
    if isinstance(axis.get("values"), list) and axis["values"]:
        v = axis["values"]
        return repr(v) if len(v) <= 6 else f"[{len(v)} values: {v[0]!r}, {v[1]!r}, ..., {v[-1]!r}]"
    return f"{axis.get('kind')} {axis.get('args')!r}"
