"""Scenario parsing: overrides, FMU references, defaults, bundled scenarios by name and what
a run records of its scenario (the error table is test_scenario_errors.py)."""
from __future__ import annotations

import dataclasses
import json
import math
import shutil
import tomllib
from pathlib import Path

import pytest

from ckc_fmu.export.build.versions import resolve_model
from ckc_fmu.cosim import scenario
from ckc_fmu.core.errors import InputError
from ckc_fmu.cosim.scenario import Overrides, parse_value

ROOT = Path(__file__).resolve().parents[1]
LINE = ROOT / "scenarios" / "line.toml"


def _load(path, overrides=Overrides()):
    return scenario.load(path, overrides, resolve_model=resolve_model)


def test_standard_scenarios_load_with_the_reports_numbers():
    for name in ("line", "sinusoid", "circle", "line_3sps"):
        s = _load(ROOT / "scenarios" / f"{name}.toml")
        assert [c.name for c in s.components] == ["path", "controller", "plant"]
        ctl = s.component("controller")
        assert [ctl.parameter(k) for k in ("kp1", "kp2", "kd1", "kd2")] == [2400.0, 2600.0, 20.0, 20.0]
        assert s.component("path").parameter("speed") == 0.017          # 1.7 cm/s
        assert s.experiment.step == 1e-3 and len(s.connections) == 8
        assert ctl.parameter("sample_period") == (1 / 3 if name == "line_3sps" else 1e-3)
    assert _load(ROOT / "scenarios" / "circle.toml").component("path").parameter("laps") >= 1.0


def test_overrides_replace_file_values():
    ov = Overrides(step=5e-4, stop=2.0, algorithm="jacobi", realtime=True,
                   sets=Overrides.parse_sets(["controller.kp1=2000", "path.kind=\"circle\"", "plant.coriolis=false"]))
    s = _load(LINE, ov)
    assert (s.experiment.step, s.experiment.stop, s.experiment.algorithm, s.experiment.realtime) == \
        (5e-4, 2.0, "jacobi", True)
    assert s.experiment.steps == 4000
    assert s.component("controller").parameter("kp1") == 2000.0
    assert s.component("path").parameter("kind") == "circle"
    assert s.component("plant").parameter("coriolis") is False


def test_scenario_is_frozen():
    s = _load(LINE)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.experiment.step = 1.0  # type: ignore[misc]


@pytest.mark.parametrize("text, value", [("2400", 2400), ("1e-3", 1e-3), ("true", True), ('"line"', "line"),
                                         ("line", "line"), ("-1", -1)])
def test_set_values_are_toml_scalars(text, value):
    v = parse_value(text)
    assert v == value and type(v) is type(value)


def test_replacing_a_component_fmu_is_one_line(tmp_path):
    """A path to an .fmu (relative to the scenario file) instead of a model name."""
    from ckc_fmu.export.build.v2 import BUILDER

    fmu = BUILDER.build_all(names=["CkcPlant"])["CkcPlant"]
    (tmp_path / "fmus").mkdir()
    shutil.copy(fmu, tmp_path / "fmus" / "MyPlant.fmu")
    text = LINE.read_text()
    assert text.count('fmu = "CkcPlant"') == 1
    (tmp_path / "mine.toml").write_text(text.replace('fmu = "CkcPlant"', 'fmu = "fmus/MyPlant.fmu"'))
    s = _load(tmp_path / "mine.toml")
    assert s.component("plant").fmu == (tmp_path / "fmus" / "MyPlant.fmu").resolve()
    assert s.component("plant").model == "CkcPlant"


def test_default_record_is_every_real_output_and_output_interval_thins_it():
    s = _load(LINE)
    assert ("plant", "x") in s.record and ("controller", "F1") in s.record and ("path", "x_d") in s.record
    assert all(s.component(i).variables[v].causality == "output" for i, v in s.record)
    s2 = scenario.with_experiment(s, output_interval=1e-2)
    assert s2.experiment.output_every == 10


def test_message_names_the_file_and_key():
    with pytest.raises(InputError) as info:
        scenario.from_dict({"experiment": {"step": "x"}}, Path("my.toml"))
    assert str(info.value).startswith("my.toml: experiment.step:")


def test_parsers_return_typed_values_and_only_apply_overrides_applies_the_command_line():
    data = tomllib.loads(LINE.read_text())
    spec = scenario.parse_tables(data, LINE)
    assert spec.experiment == scenario.Experiment(0.0, 8.0, 1e-3, "gauss-seidel", 1e-3)
    assert [(c.name, c.source) for c in spec.components] == \
        [("path", "PathGenerator"), ("controller", "CartesianPD"), ("plant", "CkcPlant")]
    assert spec.components[1].parameters[0] == ("kp1", 2400.0) and spec.components[1].sets == ()
    assert spec.connections[0] == scenario.Connection(("path", "x_d"), ("controller", "x_d"))
    assert spec.record is None and spec.guard.max_tracking_error == pytest.approx(0.050)
    assert dict(spec.roles.named) == {"path": "path", "controller": "controller", "plant": "plant"}
    ov = Overrides(step=5e-4, sets=Overrides.parse_sets(["controller.kp1=2000"]))
    applied = scenario.apply_overrides(spec, ov)
    assert applied.experiment.step == 5e-4 and spec.experiment.step == 1e-3
    assert applied.components[1].sets == (("kp1", 2000),) and applied.components[0].sets == ()
    built = scenario.build_scenario(spec, ov, resolve_model=resolve_model)
    assert built.component("controller").parameter("kp1") == 2000.0 and built.experiment.step == 5e-4


def test_experiment_defaults_are_the_dataclass_defaults():
    spec = scenario.parse_tables({"components": {"p": {"fmu": "PathGenerator"}}}, None)
    assert spec.experiment == scenario.Experiment()
    assert (scenario.Experiment().step, scenario.Experiment().stop) == (1e-3, 1.0)


def test_a_bundled_scenario_is_found_by_name(tmp_path, monkeypatch):
    from ckc_fmu import bundled

    monkeypatch.chdir(tmp_path)
    assert scenario.find_scenario("line") == bundled.scenarios_dir() / "line.toml"
    assert scenario.find_scenario("line").read_text() == LINE.read_text()
    (tmp_path / "line").write_text("x")               # an existing file wins over the bundled name
    assert scenario.find_scenario("line") == Path("line")
    assert scenario.find_scenario("other/line") == Path("other/line")   # a path is taken as given
    assert scenario.find_scenario("line.toml") == Path("line.toml")
    with pytest.raises(InputError, match=r"no bundled scenario .* circle, .*line, .*sinusoid"):
        scenario.find_scenario("lin")


def test_unknown_bundled_name_exits_2_naming_the_bundled_ones(cli, tmp_path):
    for verb, extra in (("run", []), ("export-ssp", ["-o", "x.ssp"]), ("export-fmu", ["-o", "x.fmu"])):
        p = cli(verb, "lin", *extra, cwd=tmp_path)
        assert p.returncode == 2, (verb, p.stderr)
        assert "Traceback" not in p.stderr and "lin:" in p.stderr and "line, line_3sps" in p.stderr, p.stderr
    assert list(tmp_path.iterdir()) == []


def _expected_components(toml: dict, sets: dict) -> dict:
    """instance -> (model, parameters) from the scenario file and the FMUs' model descriptions
    (read with fmpy here), independently of the scenario module."""
    from fmpy import read_model_description

    out = {}
    for inst, comp in toml["components"].items():
        md = read_model_description(str(resolve_model(comp["fmu"], "test")))
        given = {**comp.get("parameters", {}), **sets.get(inst, {})}
        params = {}
        for v in md.modelVariables:
            if v.causality == "parameter":
                start = {"Real": float, "Integer": int, "Enumeration": int, "String": str,
                         "Boolean": lambda s: s in ("true", "1")}[v.type](v.start)
                value = given.get(v.name, start)
                params[v.name] = None if isinstance(value, float) and not math.isfinite(value) else value
        out[inst] = (md.modelName, params)
    return out


def test_run_by_bundled_name_records_components_parameters_and_roles(cli, tmp_path):
    p = cli("run", "line", "--stop", "0.02", "--set", "controller.kp1=2000", "--no-plots", "--quiet",
            "--out", "out", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    info = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert info["scenario"] == "line" and info["completed"] and info["steps"] == 20  # the old keys stay
    toml = tomllib.loads(LINE.read_text())
    expected = _expected_components(toml, {"controller": {"kp1": 2000.0}})
    assert list(info["components"]) == list(toml["components"])
    for inst, (model, params) in expected.items():
        got = info["components"][inst]
        assert got["model"] == model
        assert Path(got["fmu"]) == resolve_model(toml["components"][inst]["fmu"], "test")
        assert got["parameters"] == params, inst
    assert info["components"]["controller"]["parameters"]["kp1"] == 2000.0
    assert info["components"]["controller"]["parameters"]["kd1"] == 20.0   # the file's value
    assert info["roles"] == {"path": "path", "controller": "controller", "plant": "plant"}


def test_roles_record_null_for_a_role_no_instance_plays():
    from ckc_fmu.commands.run import what_ran

    s = _load(LINE)
    s = dataclasses.replace(s, metrics=dataclasses.replace(s.metrics, controller=None))
    assert what_ran(s)["roles"] == {"path": "path", "controller": None, "plant": "plant"}
