"""SSP export and import: schema validity, fmpy reading every parameter and connection back,
the export -> import round trip reproducing the run exactly, and SSPs from other tools."""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from ckc_fmu.cosim import scenario as scen
from ckc_fmu.export.ssp import read, schema, write
from ckc_fmu.core.errors import InputError
from ckc_fmu.cosim.master import simulate
from export_helpers import scenario_with_built_fmus

ROOT = Path(__file__).resolve().parents[1]
LINE = ROOT / "scenarios" / "line.toml"
NS = schema.NS


def _load(built_fmus, path=LINE, **overrides):
    return scen.load(path, scen.Overrides(**overrides), resolve_model=lambda name, where: built_fmus[name])


@pytest.fixture(scope="module")
def line(built_fmus):
    return _load(built_fmus, stop=0.5)


@pytest.fixture(scope="module")
def exported(line, tmp_path_factory):
    return write.export_ssp(line, tmp_path_factory.mktemp("ssp") / "line.ssp")


def _rewrite(src: Path, dest: Path, edit) -> Path:
    """A copy of an SSP archive with its SystemStructure.ssd changed by edit(root)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == schema.SSD_NAME:
                root = etree.fromstring(data)
                edit(root)
                data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
            zout.writestr(item, data)
    return dest


def _typed(p) -> object:
    """An fmpy ssd.Parameter's value as a Python value of its type."""
    return {"Real": float, "Integer": int, "String": str,
            "Boolean": lambda s: s in ("true", "1")}[p.type](p.value)


# ---------------------------------------------------------------------------------------------
# the archive

def test_exported_ssp_validates_against_the_ssp_schema(exported, tmp_path):
    assert schema.validate_ssp(exported) == []
    from fmpy.ssp.ssd import read_ssd

    read_ssd(str(exported), validate=True)  # fmpy's own schema check of the SSD
    # the check can fail: a component without its required source
    broken = _rewrite(exported, tmp_path / "broken.ssp",
                      lambda r: r.find("ssd:System/ssd:Elements/ssd:Component", NS).attrib.pop("source"))
    problems = schema.validate_ssp(broken)
    assert problems and any("source" in p for p in problems)


def test_fmpy_reads_back_every_parameter_connection_connector_and_unit(exported, line):
    from fmpy import read_model_description
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(exported))
    elements = {e.name: e for e in ssd.system.elements}
    assert list(elements) == [c.name for c in line.components]
    with zipfile.ZipFile(exported) as z:
        raw = etree.fromstring(z.read(schema.SSD_NAME))
        for c in line.components:
            e = elements[c.name]
            assert z.read(e.source) == Path(c.fmu).read_bytes()        # the built FMU itself
            got = [(p.name, _typed(p)) for b in e.parameterBindings for s in b.parameterValues
                   for p in s.parameters]
            assert got == list(c.parameters)                          # every value, bit for bit
            md = read_model_description(str(c.fmu))
            ports = [(v.name, v.causality) for v in md.modelVariables
                     if v.causality in ("input", "output", "parameter")]
            assert [(k.name, k.kind) for k in e.connectors] == ports
            comp = raw.find(f"ssd:System/ssd:Elements/ssd:Component[@name='{c.name}']", NS)
            for v in md.modelVariables:
                if v.type == "Real" and v.causality in ("input", "output", "parameter"):
                    t = comp.find(f"ssd:Connectors/ssd:Connector[@name='{v.name}']/ssc:Real", NS)
                    assert t is not None and t.get("unit") == v.unit, v.name
            units = {u.name: u for u in md.unitDefinitions}
            for u in ssd.units:
                if u.name in units:
                    bu = units[u.name].baseUnit
                    assert (u.kg, u.m, u.s, u.rad) == (bu.kg, bu.m, bu.s, bu.rad), u.name
    conns = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    assert conns == {(*c.source, *c.target) for c in line.connections}
    assert len(ssd.system.connections) == len(line.connections)
    used = {t.get("unit") for t in raw.iter(f"{{{NS['ssc']}}}Real") if t.get("unit")}
    assert used <= {u.name for u in ssd.units}
    de = raw.find("ssd:DefaultExperiment", NS)
    assert (float(de.get("startTime")), float(de.get("stopTime"))) == (line.experiment.start, line.experiment.stop)
    fixed = de.find("ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    assert float(fixed.get("baseStepSize")) == line.experiment.step


def test_one_parameter_set_name_selects_every_value_of_the_scenario(exported, line):
    # Gather the sets as an engine that applies ONE named set does (Ecos: by the
    # ssv:ParameterSet's name over every component's bindings) and as libcosim's default
    # configuration does (each component's first set): both must give all of the scenario's values.
    by_name: dict[str, set] = {}
    first: set = set()
    with zipfile.ZipFile(exported) as z:
        root = etree.fromstring(z.read(schema.SSD_NAME))
        for comp in root.findall("ssd:System/ssd:Elements/ssd:Component", NS):
            for i, b in enumerate(comp.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS)):
                pset = etree.fromstring(z.read(b.get("source")))
                values = {(comp.get("name"), p.get("name"), p[0].get("value"))
                          for p in pset.findall("ssv:Parameters/ssv:Parameter", NS)}
                by_name.setdefault(pset.get("name"), set()).update(values)
                first |= values if i == 0 else set()
    want = {(c.name, n) for c in line.components for n, _ in c.parameters}
    assert {c for c, _ in want} == {"path", "controller", "plant"} and len(want) >= 10
    assert len(by_name) == 1, sorted(by_name)                      # one name ...
    assert list(by_name) == [schema.PARAMETER_SET]
    assert {(c, n) for c, n, _ in by_name[schema.PARAMETER_SET]} == want
    assert by_name[schema.PARAMETER_SET] == first


# ---------------------------------------------------------------------------------------------
# the round trip

def test_round_trip_reproduces_the_scenario_and_its_run_exactly(exported, line):
    back = read.load_ssp(exported)
    assert back.experiment == line.experiment
    assert (back.name, back.description, back.record, back.metrics, back.guard) == \
           (line.name, line.description, line.record, line.metrics, line.guard)
    assert back.connections == line.connections
    assert [(c.name, c.model, c.guid, c.parameters) for c in back.components] == \
           [(c.name, c.model, c.guid, c.parameters) for c in line.components]
    a, b = simulate(line), simulate(back)
    assert a.completed and b.completed
    assert a.columns == b.columns
    assert np.array_equal(a.data, b.data)
    # the run moved: the gripper left home by more than a micrometre
    assert np.ptp(a["plant.x"]) > 1e-6


def test_ssp_import_goes_through_the_scenario_constructor(exported, built_fmus):
    """The archive reads as a typed ScenarioSpec; the one constructor (with the same overrides)
    makes of it the scenario the TOML file gives: experiment, components, parameters, connections."""
    spec = read.read_scenario_data(exported)
    assert isinstance(spec, scen.ScenarioSpec)
    assert all(isinstance(c.source, Path) for c in spec.components)
    sets = scen.Overrides.parse_sets(["controller.kp1=2000", "path.speed=0.02"])
    back = scen.build_scenario(spec, scen.Overrides(stop=0.3, algorithm="jacobi", sets=sets))
    toml = _load(built_fmus, stop=0.3, algorithm="jacobi", sets=sets)
    assert back.experiment == toml.experiment
    assert [(c.name, c.model, c.guid, c.parameters) for c in back.components] == \
           [(c.name, c.model, c.guid, c.parameters) for c in toml.components]
    assert back.component("controller").parameter("kp1") == 2000.0
    assert back.connections == toml.connections
    assert (back.record, back.metrics, back.guard) == (toml.record, toml.metrics, toml.guard)


def test_cli_export_ssp_then_run_ssp_gives_the_scenario_run(cli, built_fmus, tmp_path):
    toml = scenario_with_built_fmus(LINE, built_fmus, tmp_path)
    archive = tmp_path / "line.ssp"
    p = cli("export-ssp", str(toml), "-o", str(archive), "--stop", "0.2", "--algorithm", "jacobi")
    assert p.returncode == 0, p.stderr
    assert "wrote" in p.stdout and archive.is_file()
    p1 = cli("run", str(archive), "--out", str(tmp_path / "a"), "--no-plots", "--quiet")
    p2 = cli("run", str(toml), "--stop", "0.2", "--algorithm", "jacobi", "--out", str(tmp_path / "b"),
             "--no-plots", "--quiet")
    assert p1.returncode == 0 and p2.returncode == 0, p1.stderr + p2.stderr
    a = (tmp_path / "a" / "results.csv").read_text()
    assert a == (tmp_path / "b" / "results.csv").read_text()
    assert len(a.splitlines()) == 202  # header + t = 0 .. 0.2 s at 1 ms


def test_cli_rejects_bad_ssp_input_with_one_line(cli, tmp_path):
    p = cli("run", str(tmp_path / "missing.ssp"))
    assert p.returncode == 2 and "SSP archive not found" in p.stderr and "Traceback" not in p.stderr
    (tmp_path / "bad.ssp").write_text("not a zip")
    p = cli("run", str(tmp_path / "bad.ssp"))
    assert p.returncode == 2 and "not an SSP archive" in p.stderr
    p = cli("export-ssp", str(LINE), "-o", str(tmp_path / "x.zip"))
    assert p.returncode == 2 and "expected a file name ending in .ssp" in p.stderr


# ---------------------------------------------------------------------------------------------
# SSPs written by other tools

def test_foreign_ssp_system_level_inline_bindings_and_defaults(exported, line, tmp_path):
    ctrl = line.component("controller")

    def edit(root):
        root.remove(root.find("ssd:Annotations", NS))  # no ckc annotation: the defaults apply
        comp = root.find("ssd:System/ssd:Elements/ssd:Component[@name='controller']", NS)
        comp.remove(comp.find("ssd:ParameterBindings", NS))
        system = root.find("ssd:System", NS)
        pbs = etree.Element(f"{{{NS['ssd']}}}ParameterBindings")
        pb = etree.SubElement(pbs, f"{{{NS['ssd']}}}ParameterBinding", prefix="controller.")
        pv = etree.SubElement(pb, f"{{{NS['ssd']}}}ParameterValues")
        ps = etree.SubElement(pv, f"{{{NS['ssv']}}}ParameterSet", version="1.0", name="gains")
        params = etree.SubElement(ps, f"{{{NS['ssv']}}}Parameters")
        for name, value in list(ctrl.parameters) + [("no_such_parameter", 1.0)]:
            p = etree.SubElement(params, f"{{{NS['ssv']}}}Parameter", name=name)
            etree.SubElement(p, f"{{{NS['ssv']}}}Real", value=repr(value))
        system.insert(0, pbs)

    foreign = _rewrite(exported, tmp_path / "foreign.ssp", edit)
    assert schema.validate_ssp(foreign) == []
    with pytest.warns(schema.SspWarning, match="no_such_parameter"):
        back = read.load_ssp(foreign)
    assert back.component("controller").parameters == ctrl.parameters
    assert back.experiment.step == line.experiment.step          # from libcosim's annotation
    assert back.experiment.algorithm == "gauss-seidel"            # the scenario format's default
    assert back.experiment.output_interval == 0.0
    outputs = [(c.name, v.name) for c in back.components for v in c.outputs if v.type == "Real"]
    assert back.record == tuple(outputs)


@pytest.mark.parametrize("what, edit", [
    ("transformations", lambda r: etree.SubElement(
        r.find("ssd:System/ssd:Connections/ssd:Connection", NS), f"{{{NS['ssc']}}}LinearTransformation",
        factor="2.0")),
    ("nested systems", lambda r: etree.SubElement(
        r.find("ssd:System/ssd:Elements", NS), f"{{{NS['ssd']}}}System", name="inner")),
    ("system boundary", lambda r: r.find("ssd:System/ssd:Connections/ssd:Connection", NS).attrib.pop("startElement")),
])
def test_unsupported_ssp_features_are_input_errors(exported, tmp_path, what, edit):
    bad = _rewrite(exported, tmp_path / "bad.ssp", edit)
    with pytest.raises(InputError, match=what):
        read.load_ssp(bad)


def test_a_malformed_annotation_number_is_an_input_error_naming_it(exported, tmp_path):
    bad = _rewrite(exported, tmp_path / "bad.ssp", lambda r: r.find(
        f"ssd:Annotations/ssc:Annotation/{{{NS['ckc']}}}Scenario", NS).set("step", "fast"))
    with pytest.raises(InputError, match=r"bad.ssp: ckc:Scenario step: 'fast' is not a number"):
        read.load_ssp(bad)


def test_extraction_cache_refuses_escaping_members_and_stays_bounded(tmp_path):
    evil = tmp_path / "evil.ssp"
    with zipfile.ZipFile(evil, "w") as z:
        z.writestr(schema.SSD_NAME, "<x/>")
        z.writestr("../outside.txt", "no")
    with pytest.raises(InputError, match="outside the archive"):
        read.extract(evil, cache=tmp_path / "cache")
    assert not (tmp_path / "outside.txt").exists()
    for i in range(read.KEEP_EXTRACTED + 3):
        a = tmp_path / f"a{i}.ssp"
        with zipfile.ZipFile(a, "w") as z:
            z.writestr(schema.SSD_NAME, f"<x n='{i}'/>")
        assert (read.extract(a, cache=tmp_path / "cache") / schema.SSD_NAME).is_file()
    assert len([p for p in (tmp_path / "cache").iterdir() if p.is_dir()]) <= read.KEEP_EXTRACTED
