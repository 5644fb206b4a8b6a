"""A run folder as data: what ``ckc-fmu run`` wrote, read back for the viewer verbs.

A run folder holds ``results.csv`` (``time``, then ``<instance>.<variable>`` columns, SI) and
``metrics.json`` (scenario, file, algorithm, times, wall time, real-time factor, metrics,
maybe timing and error). The robot constants and the path definition come from the run
itself, never from defaults, in this order:

1. ``metrics.json`` ``components`` (instance -> model, fmu, every parameter's value) and
   ``roles`` (path, controller, plant -> instance), written by runs that record them;
2. older runs: the scenario file named by ``metrics.json`` ``file`` (as recorded, relative to
   the current folder or to the run folder's parents, else the bundled scenario of that
   name), loaded and validated by :mod:`ckc_fmu.cosim.scenario`, start values from its model
   descriptions. Command-line ``--set`` overrides of that run are not known then;
   :attr:`Run.source` says so.

Parameters a record leaves out take the start values of the model's interface table
(:mod:`ckc_fmu.core.interfaces`). Which columns each role provides is
:mod:`ckc_fmu.core.roles`' table. Every problem is an :class:`InputError` naming the path
and what is missing (the command line exits 2).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Optional

import numpy as np

from ..core import interfaces
from ..core.errors import CkcError, InputError
from ..core.params import NAMES, RobotParams
from ..core.paths import PathSpec, Trajectory
from ..core.roles import CONTROLLER, PATH, PLANT, ROLES
from ..cosim.results import sha256_of

@dataclass(frozen=True)
class Run:
    """One run folder read back.

    folder : Path; info : metrics.json as a dict; columns : CSV header; data : (rows, columns)
    ndarray [SI]; roles : role name -> instance (or None); components : instance ->
    {"model": str, "parameters": {name: value}}; robot : the constants the mechanism is
    drawn with; trajectory : the desired path; source : where robot and path came from.
    """

    folder: Path
    info: dict
    columns: tuple[str, ...]
    data: np.ndarray
    roles: Mapping[str, Optional[str]]
    components: Mapping[str, dict]
    robot: RobotParams
    trajectory: Trajectory
    source: str

    @property
    def time(self) -> np.ndarray:
        return self.data[:, 0]

    def has(self, role: str, name: str) -> bool:
        inst = self.roles.get(role)
        return inst is not None and f"{inst}.{name}" in self.columns

    def column(self, role: str, name: str) -> np.ndarray:
        """The recorded output ``name`` of the instance playing ``role`` [SI]."""
        return self.data[:, self.columns.index(f"{self.roles[role]}.{name}")]

    @property
    def label(self) -> str:
        return self.folder.name or str(self.folder)


def load(folder, resolve_model=None) -> Run:
    """Read a run folder (see the module docstring); InputError naming what is missing.
    ``resolve_model`` (see :func:`ckc_fmu.cosim.scenario.load`) is needed only for an older
    run whose metrics.json has no components: its scenario file is loaded then."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a run folder (no such folder)")
    missing = [n for n in ("results.csv", "metrics.json") if not (folder / n).is_file()]
    if missing:
        raise InputError(f"{folder}: not a run folder (no {' and no '.join(missing)})")
    info = _read_json(folder / "metrics.json")
    _check_pairing(folder, info)
    columns, data = read_csv(folder / "results.csv")
    components, roles, source = _components_and_roles(folder, info, resolve_model)
    plant = roles.get(PLANT.name)
    lacking = [f"{plant}.{n}" for n in PLANT.outputs if f"{plant}.{n}" not in columns]
    if plant is None or lacking:
        raise InputError(f"{folder / 'results.csv'}: missing the plant's columns "
                         f"({', '.join(lacking) if plant else 'no plant role'})")
    robot, trajectory = robot_and_path(folder, components, roles)
    return Run(folder, info, columns, data, roles, components, robot, trajectory, source)


def _check_pairing(folder: Path, info: dict) -> None:
    """Refuse a results.csv that is not the one its metrics.json was written with
    (``results_sha256``, recorded since runs write their folder as a whole): an edited file,
    or a run killed in the microseconds of its commit. Older runs carry no digest."""
    recorded = info.get("results_sha256")
    if recorded is None:
        return
    if sha256_of(folder / "results.csv") != recorded:
        raise InputError(f"{folder / 'results.csv'}: not the results.csv its metrics.json was written with "
                         f"(SHA-256 differs from metrics.json results_sha256): the file was changed after the run, "
                         f"or the run was killed while committing; run the scenario again")


def _read_json(path: Path) -> dict:
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not readable JSON ({exc})") from None
    if not isinstance(info, dict):
        raise InputError(f"{path}: expected a JSON object (the run's metrics.json)")
    return info


def read_csv(path: Path) -> tuple[tuple[str, ...], np.ndarray]:
    """(header, rows) of a results.csv; InputError if it has no 'time' column or no rows."""
    try:
        with open(path, encoding="utf-8") as f:
            header = tuple(f.readline().strip().split(","))
            data = np.loadtxt(f, delimiter=",", ndmin=2)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{path}: not a readable results.csv ({exc})") from None
    if header[:1] != ("time",) or data.shape[0] == 0 or data.shape[1] != len(header):
        raise InputError(f"{path}: expected a header 'time,<instance>.<variable>,...' and at least one row "
                         f"of {len(header)} numbers")
    return header, data


def _components_and_roles(folder: Path, info: dict, resolve_model) -> tuple[dict, dict, str]:
    """(components, roles, source) from metrics.json, else from the scenario file it names."""
    comps, roles = info.get("components"), info.get("roles")
    if isinstance(comps, dict) and isinstance(roles, dict):
        return ({inst: {"model": c.get("model"), "parameters": dict(c.get("parameters") or {})}
                 for inst, c in comps.items()},
                {r: roles.get(r) for r in ROLES}, f"{folder / 'metrics.json'} (components, roles)")
    return _from_scenario(folder, info.get("file"), resolve_model)


def _from_scenario(folder: Path, file, resolve_model) -> tuple[dict, dict, str]:
    """Components and roles of the scenario file an older run names (its start values)."""
    from ..cosim import scenario

    where = f"{folder / 'metrics.json'}"
    if not file:
        raise InputError(f"{where}: no 'components' and 'roles' and no scenario 'file' to read the robot "
                         "constants and the path from")
    path = _find_scenario(Path(file), folder)
    if path is None:
        raise InputError(f"{where}: no 'components' and 'roles', and its scenario file {file} is not found")
    try:
        s = scenario.load(path, resolve_model=resolve_model)
    except CkcError as exc:
        raise InputError(f"{where}: no 'components' and 'roles', and its scenario file {file} does not "
                         f"load: {exc}") from None
    comps = {c.name: {"model": c.model, "parameters": {n: c.parameter(n) for n, v in c.variables.items()
                                                       if v.causality == "parameter"}}
             for c in s.components}
    roles = {r: getattr(s.metrics, r) for r in ROLES}
    return comps, roles, f"{path} (scenario file of the run; --set overrides of the run are not known)"


def _find_scenario(file: Path, folder: Path) -> Optional[Path]:
    """The scenario file as recorded (absolute, or relative to here or to the folder the run
    was written from: ``results/<name>`` two levels up), else the bundled one of its name."""
    from ..bundled import scenarios_dir

    above = [p / file for p in folder.resolve().parents[:2]] if not file.is_absolute() else []
    for p in (file, *above, scenarios_dir() / file.name):
        if p.is_file():
            return p
    return None


def parameters(component: Mapping) -> dict:
    """A component's parameter values: the recorded ones over its model table's start values."""
    try:
        table = interfaces.get(component.get("model"))
        starts = {v.name: v.start for v in table.of("parameter")}
    except KeyError:  # a model without a table here (another tool's FMU): recorded values only
        starts = {}
    return {**starts, **component.get("parameters", {})}


def robot_of(params: Mapping) -> RobotParams:
    """RobotParams from a parameter dict holding every robot constant (KeyError otherwise)."""
    return RobotParams.from_parameters(params)


def path_spec_of(params: Mapping) -> PathSpec:
    """The PathSpec of a path component's parameters, as the FMU builds it (NaN or None = default)."""
    return PathSpec.from_parameters(params)


def robot_and_path(folder: Path, components: Mapping, roles: Mapping) -> tuple[RobotParams, Trajectory]:
    """The mechanism's constants (plant's, else controller's, else path's) and the desired trajectory."""
    where = folder / "metrics.json"
    params = {r: parameters(components.get(roles.get(r)) or {}) for r in ROLES}
    holder = next((r for r in (PLANT.name, CONTROLLER.name, PATH.name) if all(n in params[r] for n in NAMES)),
                  None)
    if holder is None:
        raise InputError(f"{where}: no component of the run carries the robot constants ({', '.join(NAMES)})")
    if roles.get(PATH.name) is None or "kind" not in params[PATH.name]:
        raise InputError(f"{where}: the run has no path component (roles.path) to draw the desired path from")
    try:
        robot = robot_of(params[holder])
        path_robot = robot_of(params[PATH.name]) if all(n in params[PATH.name] for n in NAMES) else robot
        return robot, Trajectory(path_spec_of(params[PATH.name]), path_robot)
    except (CkcError, TypeError, ValueError) as exc:
        raise InputError(f"{where}: the recorded parameters do not make a robot and a path: {exc}") from None
