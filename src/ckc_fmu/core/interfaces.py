"""One interface table per FMU: every variable's name, causality, variability, type, unit,
start value and description, in one place (the role of Reference-FMUs' ``config.h``).

The FMU adapters under ``fmus/`` declare their variables from these tables, the build
(:mod:`ckc_fmu.export.build`) writes units, descriptions and the model structure into each
``modelDescription.xml`` from them, and the docs (``docs/fmus.md``) list them.

This module is plain data: it imports only the pure core (it is vendored into every FMU).

Conventions (FMI 2.0):

* parameters are ``variability="fixed"``, ``initial="exact"``: set them before
  ``fmi2ExitInitializationMode``;
* every Real has a unit from :data:`UNITS` (``"1"`` for dimensionless numbers);
  Integer, Boolean and String variables have none (FMI 2.0 gives them no unit);
* every output lists the inputs it depends on *directly* (``depends``): ``()`` for an
  output that depends on no input at the same instant (the plant, the path generator),
  the names of the inputs for direct feedthrough (the controller).

To add an FMU: write its script under ``fmus/``, build its table (e.g. ``plant_ports() +
robot_parameters() + (...its own parameters...)``, as HardwarePlant's below) with
:func:`make_interface`, and :func:`register` it; the build and the docs pick it up.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Optional, Union

from .fmitypes import TABLE_TYPES
from .kinematics import forward
from .params import NAMES, REPORT, REPORT_GAINS

Start = Union[float, int, bool, str, None]

#: Unit name -> exponents of the SI base units (FMI 2.0 ``BaseUnit`` attributes).
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "rad": {"rad": 1},
    "m": {"m": 1},
    "kg": {"kg": 1},
    "s": {"s": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "rad/s": {"rad": 1, "s": -1},
}

CAUSALITIES = ("parameter", "input", "output")
VARIABILITIES = ("fixed", "tunable", "discrete", "continuous")


@dataclass(frozen=True)
class Variable:
    """One FMU variable.

    name : FMI name (also the adapter's attribute name); causality : parameter | input |
    output; variability : fixed | tunable | discrete | continuous; type : Real | Integer |
    Boolean | String; unit : a key of :data:`UNITS` for Reals, None otherwise; start : the
    start value (required for parameters and inputs, None for outputs); description : text
    naming the quantity and its unit; depends : for outputs, the inputs it depends on directly.
    """

    name: str
    causality: str
    variability: str
    type: str
    unit: Optional[str]
    start: Start
    description: str
    depends: Optional[tuple[str, ...]] = None

    def __post_init__(self) -> None:
        where = f"interface variable {self.name!r}"
        if self.causality not in CAUSALITIES:
            raise ValueError(f"{where}: causality {self.causality!r} not in {CAUSALITIES}")
        if self.variability not in VARIABILITIES:
            raise ValueError(f"{where}: variability {self.variability!r} not in {VARIABILITIES}")
        if self.type not in TABLE_TYPES:
            raise ValueError(f"{where}: type {self.type!r} not in {TABLE_TYPES}")
        if self.type == "Real" and self.unit not in UNITS:
            raise ValueError(f"{where}: a Real needs a unit from UNITS, got {self.unit!r}")
        if self.type != "Real" and self.unit is not None:
            raise ValueError(f"{where}: only Reals carry a unit in FMI 2.0")
        if self.type != "Real" and self.variability == "continuous":
            raise ValueError(f"{where}: a {self.type} cannot be continuous")
        if self.causality in ("parameter", "input") and self.start is None:
            raise ValueError(f"{where}: parameters and inputs need a start value")
        if self.causality == "output" and self.start is not None:
            raise ValueError(f"{where}: outputs are calculated, they take no start value")
        if self.causality == "output" and self.depends is None:
            raise ValueError(f"{where}: an output must list its direct input dependencies (depends)")
        if self.causality != "output" and self.depends is not None:
            raise ValueError(f"{where}: only outputs have dependencies")
        if not self.description:
            raise ValueError(f"{where}: a description is required")


@dataclass(frozen=True)
class Interface:
    """The interface table of one FMU plus what the build needs to make it.

    model_name : FMI model name and model identifier (the adapter class name);
    script : file name of the adapter under ``fmus/`` (a unique module name);
    core_modules : modules of ``ckc_fmu`` the adapter imports (their relative imports are
    vendored too); default_experiment : (start, stop, step) [s];
    can_get_and_set_state : the adapter saves and restores its complete state.
    """

    model_name: str
    description: str
    script: str
    core_modules: tuple[str, ...]
    variables: tuple[Variable, ...]
    default_experiment: tuple[float, float, float] = (0.0, 5.0, 1e-3)
    can_get_and_set_state: bool = True
    version: str = "0.1.0"
    extra_files: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        names = [v.name for v in self.variables]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"interface {self.model_name}: duplicate variable names {dup}")
        inputs = {v.name for v in self.variables if v.causality == "input"}
        for v in self.variables:
            for dep in v.depends or ():
                if dep not in inputs:
                    raise ValueError(f"interface {self.model_name}: output {v.name} depends on "
                                     f"{dep!r}, which is not an input")

    def __getitem__(self, name: str) -> Variable:
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(f"interface {self.model_name} has no variable {name!r}")

    def of(self, causality: str) -> tuple[Variable, ...]:
        """The variables of one causality, in table order."""
        return tuple(v for v in self.variables if v.causality == causality)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.variables)

    def starts(self) -> dict[str, Start]:
        """Start values of parameters and inputs by name."""
        return {v.name: v.start for v in self.variables if v.start is not None}


def make_interface(model_name: str, description: str, script: str, core_modules: Iterable[str],
                   variables: Iterable[Variable], **kwargs) -> Interface:
    """An :class:`Interface` from any iterable of variables (e.g. ``plant_ports() + extra``)."""
    return Interface(model_name, description, script, tuple(core_modules), tuple(variables), **kwargs)


# --------------------------------------------------------------------------------------------
# building blocks

def _p(name: str, unit: Optional[str], start: Start, description: str, type_: str = "Real") -> Variable:
    return Variable(name, "parameter", "fixed", type_, unit, start, description)


_ROBOT_DOC = {
    "d": ("m", "distance between the two platform pins"),
    "m1": ("kg", "mass of the moving (sliding) part of one link"),
    "m": ("kg", "total mass of one link"),
    "lm": ("m", "fixed length of the actuator (derived from the report's A, 11.0 in)"),
    "g": ("m/s2", "gravitational acceleration"),
    "home_l1": ("m", "home (linearization) length of link 1"),
    "home_l2": ("m", "home (linearization) length of link 2"),
    "l_min": ("m", "shortest link length the actuators reach"),
    "l_max": ("m", "longest link length the actuators reach"),
    "min_depth": ("m", "smallest gripper depth |y| accepted (singularity guard, q -> 0)"),
}


def robot_parameters() -> tuple[Variable, ...]:
    """One fixed Real parameter per :class:`~ckc_fmu.core.params.RobotParams` field, start = REPORT."""
    out = []
    for name in NAMES:
        unit, text = _ROBOT_DOC[name]
        out.append(_p(name, unit, float(getattr(REPORT, name)), f"robot constant: {text} [{unit}]"))
    return tuple(out)


def plant_ports() -> tuple[Variable, ...]:
    """Inputs and outputs of a plant (CkcPlant, HardwarePlant): forces in, LVDT lengths out."""
    c, no = "continuous", ()
    return (
        Variable("F1", "input", c, "Real", "N", 0.0, "actuator force on link 1 along the link [N], held over the step"),
        Variable("F2", "input", c, "Real", "N", 0.0, "actuator force on link 2 along the link [N], held over the step"),
        Variable("l1", "output", c, "Real", "m", None, "length of link 1 (LVDT signal) [m]", no),
        Variable("l2", "output", c, "Real", "m", None, "length of link 2 (LVDT signal) [m]", no),
        Variable("l1_dot", "output", c, "Real", "m/s", None, "rate of change of link 1 length [m/s]", no),
        Variable("l2_dot", "output", c, "Real", "m/s", None, "rate of change of link 2 length [m/s]", no),
        Variable("x", "output", c, "Real", "m", None, "gripper x position (forward kinematics) [m]", no),
        Variable("y", "output", c, "Real", "m", None, "gripper y position, negative below the platform [m]", no),
    )


def _plant_model_parameters(*between: Variable) -> tuple[Variable, ...]:
    """The parameters CkcPlant and CkcPlantME share (the Coriolis switch, then the initial
    state), with a plant's own ones ``between`` the two (CkcPlant's ``max_step``)."""
    return (
        _p("coriolis", None, True, "include the centrifugal/Coriolis term H (tiny; MODEL.md reading)", "Boolean"),
        *between,
        _p("l1_0", "m", REPORT.home_l1, "initial length of link 1 [m] (default home)"),
        _p("l2_0", "m", REPORT.home_l2, "initial length of link 2 [m] (default home)"),
        _p("l1_dot_0", "m/s", 0.0, "initial rate of link 1 [m/s]"),
        _p("l2_dot_0", "m/s", 0.0, "initial rate of link 2 [m/s]"),
    )


HOME_X, HOME_Y = forward(REPORT.home_l1, REPORT.home_l2, REPORT)

# --------------------------------------------------------------------------------------------
# the tables

CKC_PLANT = make_interface(
    "CkcPlant",
    "Nonlinear dynamics of the two-DOF closed-kinematic-chain manipulator (m1 l'' = F - H - G), "
    "RK4 with internal sub-steps of at most max_step over each communication step",
    "ckc_plant.py",
    ("core.dynamics", "core.integrator", "core.kinematics", "core.params", "core.errors"),
    plant_ports() + robot_parameters() + _plant_model_parameters(
        _p("max_step", "s", 1e-3, "longest internal RK4 sub-step [s]; a communication step h is cut "
                                  "into ceil(h/max_step) equal sub-steps"),
    ),
    default_experiment=(0.0, 5.0, 1e-3),
)

_PD_INPUTS = ("x_d", "y_d", "vx_d", "vy_d", "l1", "l2")

CARTESIAN_PD = make_interface(
    "CartesianPD",
    "Sampled cartesian PD controller of the report's Fig. 2: forward kinematics of the measured "
    "lengths, backward-difference velocity, J^-1 to joint errors, F = P e + D e', zero-order hold",
    "ckc_cartesian_pd.py",
    ("core.control", "core.kinematics", "core.params", "core.errors", "core.gain_schedule"),
    (
        Variable("x_d", "input", "continuous", "Real", "m", HOME_X, "desired gripper x position [m]"),
        Variable("y_d", "input", "continuous", "Real", "m", HOME_Y, "desired gripper y position [m]"),
        Variable("vx_d", "input", "continuous", "Real", "m/s", 0.0, "desired gripper x velocity [m/s]"),
        Variable("vy_d", "input", "continuous", "Real", "m/s", 0.0, "desired gripper y velocity [m/s]"),
        Variable("l1", "input", "continuous", "Real", "m", REPORT.home_l1, "measured length of link 1 (LVDT) [m]"),
        Variable("l2", "input", "continuous", "Real", "m", REPORT.home_l2, "measured length of link 2 (LVDT) [m]"),
        Variable("F1", "output", "discrete", "Real", "N", None,
                 "force command for actuator 1 [N], held between samples", _PD_INPUTS),
        Variable("F2", "output", "discrete", "Real", "N", None,
                 "force command for actuator 2 [N], held between samples", _PD_INPUTS),
        Variable("x", "output", "discrete", "Real", "m", None,
                 "measured gripper x at the latest sample (forward kinematics of l1, l2) [m]", ("l1", "l2")),
        Variable("y", "output", "discrete", "Real", "m", None,
                 "measured gripper y at the latest sample (forward kinematics of l1, l2) [m]", ("l1", "l2")),
        _p("kp1", "N/m", REPORT_GAINS[0], "proportional gain of joint 1 [N/m] (report: 2400)"),
        _p("kp2", "N/m", REPORT_GAINS[1], "proportional gain of joint 2 [N/m] (report: 2600)"),
        _p("kd1", "N.s/m", REPORT_GAINS[2], "derivative gain of joint 1 [N s/m] (report: 20)"),
        _p("kd2", "N.s/m", REPORT_GAINS[3], "derivative gain of joint 2 [N s/m] (report: 20)"),
        _p("sample_period", "s", 1e-3, "controller sample period T [s]; samples at t0 + k T"),
        _p("force_limit", "N", 0.0, "clip each |Fi| to this value [N]; 0 = no limit"),
        _p("gravity_feedforward", None, False, "add G(l) of the measured configuration (off in the report)",
           "Boolean"),
        _p("gain_schedule", None, False, "schedule the gains on the measured configuration so that the "
           "linearized loop keeps the design poles (ckc_fmu.core.gain_schedule; off in the report)", "Boolean"),
        _p("schedule_wn1", "rad/s", float("nan"), "gain schedule: design natural frequency of axis 1 [rad/s]; "
           "all four schedule_* NaN: the poles of kp1..kd2 at home"),
        _p("schedule_wn2", "rad/s", float("nan"), "gain schedule: design natural frequency of axis 2 [rad/s]; "
           "NaN: see schedule_wn1"),
        _p("schedule_zeta1", "1", float("nan"), "gain schedule: design damping ratio of axis 1 [1]; "
           "NaN: see schedule_wn1"),
        _p("schedule_zeta2", "1", float("nan"), "gain schedule: design damping ratio of axis 2 [1]; "
           "NaN: see schedule_wn1"),
    ) + robot_parameters(),
    default_experiment=(0.0, 5.0, 1e-3),
)

_NAN = float("nan")

PATH_GENERATOR = make_interface(
    "PathGenerator",
    "Desired cartesian position and velocity along the report's line, sinusoid or circle at constant "
    "path speed (arc-length parametrisation), after a smooth approach from the start point",
    "ckc_path_generator.py",
    ("core.paths", "core.units", "core.kinematics", "core.params", "core.errors"),
    (
        Variable("x_d", "output", "continuous", "Real", "m", None, "desired gripper x position [m]", ()),
        Variable("y_d", "output", "continuous", "Real", "m", None, "desired gripper y position [m]", ()),
        Variable("vx_d", "output", "continuous", "Real", "m/s", None, "desired gripper x velocity [m/s]", ()),
        Variable("vy_d", "output", "continuous", "Real", "m/s", None, "desired gripper y velocity [m/s]", ()),
        _p("kind", None, "line", "path kind: line | sinusoid | circle", "String"),
        _p("speed", "m/s", 0.017, "constant path speed along the curve [m/s] (report: 1.7 cm/s)"),
        _p("direction", None, 1, "+1: towards increasing x (line, sinusoid) or counter-clockwise (circle); "
                                 "-1: the other way", "Integer"),
        _p("length", "m", 0.10, "arc length travelled on the line and the sinusoid [m]"),
        _p("laps", "1", 1.0, "circle: number of turns [1] (fractions allowed)"),
        _p("line_unit", None, "cm", "length unit of the printed line equation y = -x - 42: m | cm | mm | in",
           "String"),
        _p("sinusoid_unit", None, "cm", "length unit of the printed sinusoid y = 2.5 sin(2x - 50) - 82.5: "
                                        "m | cm | mm | in", "String"),
        _p("sinusoid_angle_unit", None, "rad", "unit of the sinusoid's argument: rad | deg", "String"),
        _p("circle_unit", None, "in", "length unit of the printed circle (x - 13.5)^2 + (y + 33)^2 = 14: "
                                      "m | cm | mm | in", "String"),
        _p("start_x", "m", _NAN, "x of the robot's start point [m]; NaN: home (forward kinematics)"),
        _p("start_y", "m", _NAN, "y of the robot's start point [m]; NaN: home (forward kinematics)"),
        _p("approach_time", "s", 2.0, "duration of the smooth approach from the start point onto the path [s]"),
        _p("path_start_x", "m", _NAN, "line and sinusoid: x of the path start [m]; NaN: nearest the start point"),
        _p("circle_start_angle", "rad", _NAN, "circle: angle of the path start about the centre from +x "
                                              "[rad]; NaN: nearest the start point"),
    ) + robot_parameters(),
    default_experiment=(0.0, 10.0, 1e-3),
)

#: model name -> interface table; the build makes one FMU per entry.
REGISTRY: dict[str, Interface] = {}


def register(interface: Interface) -> Interface:
    """Add (or replace) an FMU's table in :data:`REGISTRY`."""
    REGISTRY[interface.model_name] = interface
    return interface


register(CKC_PLANT)
register(CARTESIAN_PD)
register(PATH_GENERATOR)


def markdown(interface: Interface) -> str:
    """The interface table as a Markdown table (docs/fmus.md embeds these verbatim)."""
    def cell(text: object) -> str:
        return str(text).replace("|", "\\|")

    def start(v: Variable) -> str:
        if v.start is None:
            return ""
        if isinstance(v.start, float) and v.start != v.start:
            return "NaN"
        if isinstance(v.start, bool):
            return "true" if v.start else "false"
        return f"`{v.start}`" if isinstance(v.start, str) else f"{v.start:g}" if isinstance(v.start, float) \
            else str(v.start)

    rows = ["| name | causality | variability | type | unit | start | depends on | description |",
            "|---|---|---|---|---|---|---|---|"]
    for v in interface.variables:
        deps = "" if v.depends is None else (", ".join(v.depends) if v.depends else "—")
        rows.append(f"| `{v.name}` | {v.causality} | {v.variability} | {v.type} | {v.unit or ''} | "
                    f"{start(v)} | {deps} | {cell(v.description)} |")
    return "\n".join(rows)


def get(name: str) -> Interface:
    """The table of FMU ``name``; KeyError naming the known FMUs otherwise."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown FMU {name!r}; known: {', '.join(REGISTRY)}") from None


# HardwarePlant: CkcPlant's ports, backed by a robot I/O server (docs/protocol.md)
HARDWARE_PLANT = register(make_interface(
    "HardwarePlant",
    "The manipulator behind a robot I/O server (a lab's data-acquisition bridge or the bundled emulator): "
    "each communication step sends F1, F2 over UDP and returns the measured lengths, rates and x, y",
    "hardware_plant.py",
    ("hardware.client", "hardware.protocol", "hardware.auth"),
    plant_ports() + (
        _p("host", None, "127.0.0.1", "robot I/O server address (IPv4 or host name)", "String"),
        _p("port", None, 50870, "robot I/O server UDP port", "Integer"),
        _p("timeout", "s", 0.02, "time-out of one request attempt [s]"),
        _p("retries", None, -1, "extra attempts after a time-out before the step fails; -1 = as many as fit in "
                                "half the watchdog time: (retries + 1) x timeout <= watchdog / 2", "Integer"),
        _p("timing", None, "lockstep", "timing mode: 'lockstep' (physics advances one step per command) "
                                       "or 'realtime' (physics runs on the wall clock)", "String"),
        _p("watchdog", "s", 0.0, "watchdog time asked of the server [s]: no command for this long sets the "
                                 "forces to zero; 0 = the server's default; the server grants at most its cap"),
        _p("reset", None, True, "ask an emulator to start from its initial state (hardware ignores it)",
           "Boolean"),
        _p("key_file", None, "", "file of the pre-shared key of an authenticated robot server (its --key-file); "
                                 "empty = unauthenticated link (loopback servers only)", "String"),
        _p("spin", "s", 0.0, "busy-poll budget of each reply wait [s] before blocking (0 = block at once)"),
    ),
    default_experiment=(0.0, 5.0, 1e-3),
    can_get_and_set_state=False,
))


# --------------------------------------------------------------------------------------------
# model exchange (FMI 3.0 only: built with pythonfmu3 by ckc_fmu.export.build.v3)

def _der(name: str, unit: str, depends: tuple[str, ...], text: str) -> Variable:
    return Variable(name, "output", "continuous", "Real", unit, None, text, depends)


#: CkcPlantME: CkcPlant's ports and parameters for model exchange. The outputs l1, l2, l1_dot,
#: l2_dot are the continuous states; the importer integrates them from the der_* outputs.
CKC_PLANT_ME = make_interface(
    "CkcPlantME",
    "Nonlinear dynamics of the two-DOF closed-kinematic-chain manipulator (m1 l'' = F - H - G) for "
    "model exchange: continuous states l1, l2, l1_dot, l2_dot, integrated by the importer's solver",
    "ckc_plant_me.py",
    ("core.dynamics", "core.kinematics", "core.params", "core.errors"),
    plant_ports() + (
        _der("der_l1", "m/s", (), "derivative of the state l1: the rate of link 1 [m/s]"),
        _der("der_l2", "m/s", (), "derivative of the state l2: the rate of link 2 [m/s]"),
        _der("der_l1_dot", "m/s2", ("F1",), "derivative of the state l1_dot: the acceleration of "
             "link 1, (F1 - H1 - G1)/m1 [m/s2]"),
        _der("der_l2_dot", "m/s2", ("F2",), "derivative of the state l2_dot: the acceleration of "
             "link 2, (F2 - H2 - G2)/m1 [m/s2]"),
    ) + robot_parameters() + _plant_model_parameters(),
    default_experiment=(0.0, 1.0, 1e-3),
)

#: model name -> ((derivative variable, state variable), ...) of the model-exchange tables
DERIVATIVES: dict[str, tuple[tuple[str, str], ...]] = {
    "CkcPlantME": (("der_l1", "l1"), ("der_l2", "l2"), ("der_l1_dot", "l1_dot"), ("der_l2_dot", "l2_dot")),
}

#: model name -> interface table of the model-exchange FMUs (FMI 3.0 builds only; not in REGISTRY)
MODEL_EXCHANGE: dict[str, Interface] = {CKC_PLANT_ME.model_name: CKC_PLANT_ME}
