"""The reference's core objects (ckc_fmu.analysis.models): every parameter of the FMUs it
stands in for is honoured or refused, and a gain-scheduled run agrees with the FMU master."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from export_helpers import scenario_with_built_fmus

from ckc_fmu.analysis import reference
from ckc_fmu.analysis.models import controller_of, parameter_values, path_spec_of
from ckc_fmu.core.control import SCHEDULE_POLES, CartesianPD
from ckc_fmu.core.errors import ConfigurationError, InputError
from ckc_fmu.core.interfaces import CARTESIAN_PD, CKC_PLANT, PATH_GENERATOR
from ckc_fmu.core.params import NAMES
from ckc_fmu.core.paths import parameter_names
from ckc_fmu.core.roles import GRIPPER, PLANT
from ckc_fmu.cosim import master, scenario
from ckc_fmu.cosim.scenario import Component, Overrides

LINE = Path(__file__).resolve().parents[1] / "scenarios" / "line.toml"


def component(model: str = "CartesianPD", **parameters) -> Component:
    """A component without an FMU: its parameters, else the interface table's start values."""
    return Component("controller", Path("none.fmu"), model, "", tuple(parameters.items()), {})


def names(interface) -> set[str]:
    return {v.name for v in interface.of("parameter")}


# ---------------------------------------------------------------------------------------------
# every CartesianPD parameter shapes the reference's force, or is refused

#: base settings under which a parameter acts: the fixed gains with gravity feed-forward, the
#: schedule keeping the poles the fixed gains have at home, or a schedule of its own design
#: poles (where neither the fixed gains nor home enter: home only picks the solution branch)
FF = {"gravity_feedforward": True}
HOME = {"gain_schedule": True}
SCHED = {"gain_schedule": True, **dict(zip(SCHEDULE_POLES, (50.0, 80.0, 0.7, 0.6)))}

#: parameter -> (base, changed value): the force differs
CHANGES = {
    "kp1": ({}, 3000.0), "kp2": ({}, 3000.0), "kd1": ({}, 40.0), "kd2": ({}, 40.0),
    "sample_period": ({}, 2e-3), "force_limit": ({}, 0.5), "gravity_feedforward": ({}, True),
    "gain_schedule": ({}, True), "schedule_wn1": (SCHED, 55.0), "schedule_wn2": (SCHED, 85.0),
    "schedule_zeta1": (SCHED, 0.8), "schedule_zeta2": (SCHED, 0.7),
    "d": ({}, 0.74), "m1": (FF, 0.65), "m": (FF, 5.2), "lm": (FF, 0.30), "g": (FF, 9.0),
    "home_l1": (HOME, 0.85), "home_l2": (HOME, 0.87),
}
#: parameter -> (changed value, error): limits that refuse a configuration, not shape the force
#: (the law ignores the stroke, as the FMU does; min_depth guards the singularity)
REFUSALS = {"l_min": (1.2, ValueError), "l_max": (0.6, ValueError), "min_depth": (0.9, ConfigurationError)}


def forces(comp: Component) -> tuple[float, ...]:
    """F1, F2 [N] at t = 0 and t = 1.5 ms (a second sample at T = 1 ms, none at 2 ms), off home."""
    law = controller_of(comp)
    a = law.output(0.0, 0.36, -0.78, 0.01, -0.01, 0.82, 0.88)
    b = law.output(1.5e-3, 0.36, -0.78, 0.01, -0.01, 0.821, 0.879)
    return a + b


def test_the_tables_classify_every_cartesian_pd_parameter():
    assert set(CHANGES) | set(REFUSALS) == names(CARTESIAN_PD)
    assert not set(CHANGES) & set(REFUSALS)


@pytest.mark.parametrize("name", sorted(CHANGES))
def test_changing_a_controller_parameter_changes_the_reference_force(name):
    base, value = CHANGES[name]
    before = forces(component(**base))
    after = forces(component(**{**base, name: value}))
    assert np.all(np.isfinite(before)) and np.all(np.isfinite(after))
    assert max(abs(x - y) for x, y in zip(before, after)) > 1e-6, name


@pytest.mark.parametrize("name", sorted(REFUSALS))
def test_a_limit_parameter_is_honoured_by_refusing(name):
    value, error = REFUSALS[name]
    forces(component())  # the base configuration is accepted
    with pytest.raises(error):
        forces(component(**{name: value}))


def test_from_parameters_reads_every_parameter_of_the_table():
    read = set()

    class Recording(dict):
        def __getitem__(self, key):
            read.add(key)
            return super().__getitem__(key)

    CartesianPD.from_parameters(Recording(parameter_values(component(), CARTESIAN_PD)))
    assert read == names(CARTESIAN_PD)


def test_a_component_of_another_model_or_an_unknown_parameter_is_bad_input():
    with pytest.raises(InputError, match=r"components\.controller: expected a CartesianPD .* HardwarePlant"):
        controller_of(component("HardwarePlant"))
    with pytest.raises(InputError, match=r"components\.controller\.parameters\.kp3: CartesianPD has no"):
        controller_of(component(kp3=1.0))


def test_the_path_and_plant_parameters_are_all_read():
    """The trajectory reads every PathGenerator parameter (PathSpec's and its curves' and the robot's);
    the reference plant every CkcPlant parameter but max_step (its tolerances replace it)."""
    assert set(parameter_names()) | set(NAMES) == names(PATH_GENERATOR)
    plant = set(NAMES) | {"coriolis", "max_step"} | {f"{n}_0" for n in reference.STATE}
    assert plant == names(CKC_PLANT)
    assert set(reference.STATE) | set(GRIPPER) == set(PLANT.outputs)
    spec = path_spec_of(component("PathGenerator", start_x=math.nan, direction=-1.0))
    assert spec.start_x is None and spec.direction == -1 and isinstance(spec.direction, int)


# ---------------------------------------------------------------------------------------------
# a gain-scheduled run: the reference against the FMUs

def test_gain_scheduled_line_matches_the_fmu_master(built_fmus, tmp_path):
    """The schedule of its own design poles (not the fixed gains') moves the gripper by
    millimetres; the FMU master and the reference agree to today's reference tolerance."""
    line = scenario_with_built_fmus(LINE, built_fmus, tmp_path)
    sched = ["controller.gain_schedule=true", "controller.schedule_wn1=40.0", "controller.schedule_wn2=45.0",
             "controller.schedule_zeta1=0.7", "controller.schedule_zeta2=0.8"]
    s = scenario.load(line, Overrides(stop=4.0, sets=Overrides.parse_sets(sched)))
    co, ref = master.simulate(s), reference.simulate(s)
    fixed = reference.simulate(scenario.load(line, Overrides(stop=4.0)))

    def dist(a, b):
        return np.hypot(a["plant.x"] - b["plant.x"], a["plant.y"] - b["plant.y"]).max()

    assert co.completed and co.data.shape[0] == ref.data.shape[0] == 4001
    assert dist(co, ref) < 0.05e-3
    assert np.abs(co["controller.F1"] - ref["controller.F1"]).max() < 1e-3
    assert np.abs(co["controller.F2"] - ref["controller.F2"]).max() < 1e-3
    assert dist(ref, fixed) > 1e-3  # the schedule acts: 20x the agreement's tolerance
