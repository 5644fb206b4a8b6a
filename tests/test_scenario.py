"""Scenario parsing: overrides, FMU references, defaults (the error table is test_scenario_errors.py)."""
from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import pytest

from ckc_fmu.cosim import scenario
from ckc_fmu.core.errors import InputError
from ckc_fmu.cosim.scenario import Overrides, parse_value

ROOT = Path(__file__).resolve().parents[1]
LINE = ROOT / "scenarios" / "line.toml"


def test_standard_scenarios_load_with_the_reports_numbers():
    for name in ("line", "sinusoid", "circle", "line_3sps"):
        s = scenario.load(ROOT / "scenarios" / f"{name}.toml")
        assert [c.name for c in s.components] == ["path", "controller", "plant"]
        ctl = s.component("controller")
        assert [ctl.parameter(k) for k in ("kp1", "kp2", "kd1", "kd2")] == [2400.0, 2600.0, 20.0, 20.0]
        assert s.component("path").parameter("speed") == 0.017          # 1.7 cm/s
        assert s.experiment.step == 1e-3 and len(s.connections) == 8
        assert ctl.parameter("sample_period") == (1 / 3 if name == "line_3sps" else 1e-3)
    assert scenario.load(ROOT / "scenarios" / "circle.toml").component("path").parameter("laps") >= 1.0


def test_overrides_replace_file_values():
    ov = Overrides(step=5e-4, stop=2.0, algorithm="jacobi", realtime=True,
                   sets=Overrides.parse_sets(["controller.kp1=2000", "path.kind=\"circle\"", "plant.coriolis=false"]))
    s = scenario.load(LINE, ov)
    assert (s.experiment.step, s.experiment.stop, s.experiment.algorithm, s.experiment.realtime) == \
        (5e-4, 2.0, "jacobi", True)
    assert s.experiment.steps == 4000
    assert s.component("controller").parameter("kp1") == 2000.0
    assert s.component("path").parameter("kind") == "circle"
    assert s.component("plant").parameter("coriolis") is False


def test_scenario_is_frozen():
    s = scenario.load(LINE)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.experiment.step = 1.0  # type: ignore[misc]


@pytest.mark.parametrize("text, value", [("2400", 2400), ("1e-3", 1e-3), ("true", True), ('"line"', "line"),
                                         ("line", "line"), ("-1", -1)])
def test_set_values_are_toml_scalars(text, value):
    v = parse_value(text)
    assert v == value and type(v) is type(value)


def test_replacing_a_component_fmu_is_one_line(tmp_path):
    """A path to an .fmu (relative to the scenario file) instead of a model name."""
    from ckc_fmu.export.fmubuild import build_all

    fmu = build_all(names=["CkcPlant"])["CkcPlant"]
    (tmp_path / "fmus").mkdir()
    shutil.copy(fmu, tmp_path / "fmus" / "MyPlant.fmu")
    text = LINE.read_text()
    assert text.count('fmu = "CkcPlant"') == 1
    (tmp_path / "mine.toml").write_text(text.replace('fmu = "CkcPlant"', 'fmu = "fmus/MyPlant.fmu"'))
    s = scenario.load(tmp_path / "mine.toml")
    assert s.component("plant").fmu == (tmp_path / "fmus" / "MyPlant.fmu").resolve()
    assert s.component("plant").model == "CkcPlant"


def test_default_record_is_every_real_output_and_output_interval_thins_it():
    s = scenario.load(LINE)
    assert ("plant", "x") in s.record and ("controller", "F1") in s.record and ("path", "x_d") in s.record
    assert all(s.component(i).variables[v].causality == "output" for i, v in s.record)
    s2 = scenario.with_experiment(s, output_interval=1e-2)
    assert s2.experiment.output_every == 10


def test_message_names_the_file_and_key():
    with pytest.raises(InputError) as info:
        scenario.from_dict({"experiment": {"step": "x"}}, Path("my.toml"))
    assert str(info.value).startswith("my.toml: experiment.step:")
