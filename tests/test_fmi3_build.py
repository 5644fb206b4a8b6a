"""FMI 3.0 builds (pythonfmu3) from the same interface tables as the FMI 2.0 builds."""
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from lxml import etree

from ckc_fmu.core import interfaces
from ckc_fmu.cosim.scenario import describe_fmu
from ckc_fmu.export.build import v3
from ckc_fmu.export.build.validation import validate_dir

pytest.importorskip("pythonfmu3")


def test_fmi3_builds_validate_with_zero_problems(built_fmus3):
    assert set(built_fmus3) == set(interfaces.REGISTRY) | set(interfaces.MODEL_EXCHANGE)
    folder = next(iter(built_fmus3.values())).parent
    assert folder.name == v3.SUBDIR
    assert validate_dir(folder) == {f"{n}.fmu": [] for n in built_fmus3}
    for name, path in built_fmus3.items():
        md = read_model_description(str(path))
        assert md.fmiVersion == "3.0" and md.modelName == name
        table = interfaces.MODEL_EXCHANGE.get(name) or interfaces.REGISTRY[name]
        de = md.defaultExperiment
        assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == table.default_experiment


@pytest.mark.parametrize("name", sorted(interfaces.REGISTRY))
def test_fmi3_and_fmi2_builds_describe_the_same_table(name, built_fmus, built_fmus3):
    """One source of truth: both versions' variables are the table's rows, with its units,
    starts, descriptions and dependencies (as the scenario checker and fmpy read them)."""
    v2 = describe_fmu(built_fmus[name]).variables
    v3 = describe_fmu(built_fmus3[name]).variables
    assert v3 == v2
    md2, md3 = (read_model_description(str(p)) for p in (built_fmus[name], built_fmus3[name]))
    row = {v.name: v for v in interfaces.REGISTRY[name].variables}
    for a, b in zip(md2.modelVariables, [v for v in md3.modelVariables if v.causality != "independent"]):
        assert (a.name, a.unit, a.description) == (b.name, b.unit, b.description) == \
            (a.name, row[a.name].unit, row[a.name].description)
    assert {u.name for u in md3.unitDefinitions} == {u.name for u in md2.unitDefinitions} | {"s"}  # s: time
    cs = etree.fromstring(zipfile.ZipFile(built_fmus3[name]).read("modelDescription.xml")).find("CoSimulation")
    state = "true" if interfaces.REGISTRY[name].can_get_and_set_state else "false"
    assert (cs.get("canGetAndSetFMUState"), cs.get("canSerializeFMUState")) == (state, state)
    assert cs.get("canHandleVariableCommunicationStepSize") == "true"


def test_fmi3_plant_matches_fmi2_bit_for_bit(built_fmus, built_fmus3):
    kw = dict(stop_time=0.5, output_interval=1e-3, start_values={"F1": 2.0, "F2": -1.5})
    r2 = simulate_fmu(str(built_fmus["CkcPlant"]), **kw)
    r3 = simulate_fmu(str(built_fmus3["CkcPlant"]), **kw)
    for n in ("l1", "l2", "l1_dot", "l2_dot", "x", "y"):
        assert np.array_equal(r2[n], r3[n]), n
    assert r3["l1"][-1] != r3["l1"][0]  # it moved


def test_fmi3_plant_state_save_restore_repeats_a_step(built_fmus3):
    from fmpy import extract
    from fmpy.fmi3 import FMU3Slave

    path = built_fmus3["CkcPlant"]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="CkcPlant",
                    instanceName="p")
    fmu.instantiate()
    try:
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        fmu.setFloat64([vr["F1"], vr["F2"]], [3.0, 1.0])
        fmu.doStep(0.0, 0.01)
        state = fmu.getFMUState()
        blob = fmu.serializeFMUState(state)
        fmu.doStep(0.01, 0.01)
        first = fmu.getFloat64([vr["l1"], vr["l2_dot"]])
        fmu.setFMUState(fmu.deserializeFMUState(blob))
        fmu.doStep(0.01, 0.01)
        assert fmu.getFloat64([vr["l1"], vr["l2_dot"]]) == first
        fmu.freeFMUState(state)
        fmu.terminate()
    finally:
        fmu.freeInstance()


def test_model_exchange_structure(built_fmus3):
    root = etree.fromstring(zipfile.ZipFile(built_fmus3["CkcPlantME"]).read("modelDescription.xml"))
    assert root.find("ModelExchange") is not None and root.find("CoSimulation") is None
    vr = {e.get("name"): e.get("valueReference") for e in root.find("ModelVariables")}
    derivative = {e.get("name"): e.get("derivative") for e in root.find("ModelVariables") if e.get("derivative")}
    assert derivative == {d: vr[s] for d, s in interfaces.DERIVATIVES["CkcPlantME"]}
    listed = [e.get("valueReference") for e in root.find("ModelStructure").iter("ContinuousStateDerivative")]
    assert listed == [vr[d] for d, _s in interfaces.DERIVATIVES["CkcPlantME"]]


@pytest.mark.parametrize("forces", [(0.0, 0.0), (4.0, -2.5)])
def test_model_exchange_plant_under_cvode_matches_the_cosimulation_plant(built_fmus, built_fmus3, forces):
    """Free fall from home under constant forces for 1 s: fmpy's CVode integrating CkcPlantME
    against the co-simulation plant's RK4 with 0.1 ms sub-steps (its own error ~1e-13 m)."""
    start = {"F1": forces[0], "F2": forces[1]}
    me = simulate_fmu(str(built_fmus3["CkcPlantME"]), stop_time=1.0, output_interval=1e-2, solver="CVode",
                      relative_tolerance=1e-10, start_values=start)
    cs = simulate_fmu(str(built_fmus["CkcPlant"]), stop_time=1.0, output_interval=1e-2,
                      start_values={**start, "max_step": 1e-4})
    assert np.allclose(me["time"], cs["time"], rtol=0, atol=1e-12)
    drop = abs(cs["l1"][-1] - cs["l1"][0]) + abs(cs["l2"][-1] - cs["l2"][0])
    assert drop > 0.1  # it fell
    for n in ("l1", "l2", "x", "y"):  # CVode at rtol 1e-10 is off by ~1e-8 m, at 1e-8 by ~3e-7 m
        assert np.max(np.abs(me[n] - cs[n])) < 1e-7, n
    for n in ("l1_dot", "l2_dot"):
        assert np.max(np.abs(me[n] - cs[n])) < 1e-6, n
    # the derivatives are the states' rates
    assert np.max(np.abs(me["der_l1"] - me["l1_dot"])) == 0.0


def test_model_exchange_update_discrete_states_writes_its_flags(built_fmus3):
    """fmi3UpdateDiscreteStates must write every flag (pythonfmu3 0.3.4's own result class leaves
    discreteStatesNeedUpdate unwritten: fmusim, which starts it at true, then loops forever)."""
    from ctypes import byref, c_bool, c_double

    from fmpy import extract
    from fmpy.fmi3 import FMU3Model

    path = built_fmus3["CkcPlantME"]
    md = read_model_description(str(path))
    fmu = FMU3Model(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="CkcPlantME",
                    instanceName="me")
    fmu.instantiate()
    try:
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        flags = [c_bool(True) for _ in range(5)]
        status = fmu.fmi3UpdateDiscreteStates(fmu.component, *(byref(f) for f in flags), byref(c_double(7.0)))
        assert status == 0 and [f.value for f in flags] == [False] * 5
        fmu.terminate()
    finally:
        fmu.freeInstance()


def test_a_build_after_loading_fmi3_fmus_in_the_process_keeps_its_binaries(built_fmus3, tmp_path):
    """An FMI 3 FMU loaded first puts its embedded pythonfmu3 (no binaries) on sys.modules; a
    later build in that process must still use the installed one (a fresh interpreter: this
    one imported the installed pythonfmu3 first)."""
    import subprocess
    import sys

    code = (f"from fmpy import simulate_fmu; simulate_fmu({str(built_fmus3['PathGenerator'])!r}, stop_time=0.01)\n"
            "from ckc_fmu.export.build.v3 import BUILDER; from ckc_fmu.core.interfaces import REGISTRY\n"
            f"print(BUILDER.build_one(REGISTRY['PathGenerator'], {str(tmp_path)!r}, force=True)[0])\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    path = r.stdout.strip().splitlines()[-1]
    assert "binaries/x86_64-linux/PathGenerator.so" in zipfile.ZipFile(path).namelist()
    assert simulate_fmu(path, stop_time=0.01)["x_d"][-1] == \
        simulate_fmu(str(built_fmus3["PathGenerator"]), stop_time=0.01)["x_d"][-1]
