"""`ckc-fmu build` / `ckc-fmu validate` and the completed model descriptions."""
import ast
import dataclasses
import os
import shutil
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from lxml import etree

from ckc_fmu import __version__, bundled
from ckc_fmu.export.build import docs, inputs, stamp, staging, validation, versions
from ckc_fmu.export.build.folder import BUILD_DIR_VARIABLE, default_build_dir
from ckc_fmu.export.build.builder import Builder
from ckc_fmu.export.build.v2 import BUILDER

from ckc_fmu.core import interfaces
from ckc_fmu.core.errors import InputError, RunError
from conftest import ROOT
from source_trees import copy_tree


def test_built_fmus_validate_with_zero_problems(built_fmus):
    assert set(built_fmus) == {"CkcPlant", "CartesianPD", "PathGenerator"} | set(interfaces.REGISTRY)
    folder = next(iter(built_fmus.values())).parent
    assert validation.validate_dir(folder) == {f"{n}.fmu": [] for n in built_fmus}


def test_cli_validate_lists_problems_and_exits_nonzero(built_fmus, cli, tmp_path):
    folder = next(iter(built_fmus.values())).parent
    ok = cli("validate", str(folder))
    assert ok.returncode == 0 and "valid" in ok.stdout, ok.stderr
    # an FMU whose model description lost its units and InitialUnknowns
    src = built_fmus["CkcPlant"]
    bad = tmp_path / "CkcPlant.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                root = etree.fromstring(data)
                for el in root.iter("Real"):
                    el.attrib.pop("unit", None)
                ms = root.find("ModelStructure")
                ms.remove(ms.find("InitialUnknowns"))
                data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
            zout.writestr(item, data)
    r = cli("validate", str(tmp_path))
    assert r.returncode == 1
    assert "InitialUnknowns" in r.stdout and "CkcPlant.fmu" in r.stdout
    empty = tmp_path / "empty"
    empty.mkdir()
    r = cli("validate", str(empty))
    assert r.returncode == 2 and "no *.fmu" in r.stderr


@pytest.mark.parametrize("name", ["CkcPlant", "CartesianPD", "PathGenerator"])
def test_model_description_is_completed_from_the_table(built_fmus, name):
    table = interfaces.get(name)
    md = read_model_description(str(built_fmus[name]))
    assert md.modelName == name and md.version == table.version and md.description == table.description
    de = md.defaultExperiment
    assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == table.default_experiment
    units = {u.name: u.baseUnit for u in md.unitDefinitions}
    by_name = {v.name: v for v in md.modelVariables}
    assert list(by_name) == list(table.names)
    for v in table.variables:
        m = by_name[v.name]
        assert (m.causality, m.variability, m.type, m.description) == (v.causality, v.variability, v.type,
                                                                       v.description)
        if v.type == "Real":
            assert m.unit == v.unit and m.unit in units
            if v.start is not None:
                s = float(m.start)
                assert s == v.start or (s != s and v.start != v.start)
        elif v.start is not None:
            assert str(m.start).lower() == str(v.start).lower()
    # SI base units of a few
    if "N" in units:
        b = units["N"]
        assert (b.kg, b.m, b.s) == (1, 1, -2)
    outputs = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert outputs == {v.name: sorted(v.depends) for v in table.of("output")}
    assert sorted(u.variable.name for u in md.initialUnknowns) == sorted(v.name for v in table.of("output"))
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate


def test_controller_outputs_are_direct_feedthrough_plant_and_path_are_not(built_fmus):
    pd = read_model_description(str(built_fmus["CartesianPD"]))
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in pd.outputs}
    assert deps["F1"] == deps["F2"] == {"x_d", "y_d", "vx_d", "vy_d", "l1", "l2"}
    assert deps["x"] == deps["y"] == {"l1", "l2"}
    for name in ("CkcPlant", "PathGenerator"):
        md = read_model_description(str(built_fmus[name]))
        assert all(u.dependencies == [] for u in md.outputs)


def test_fmus_are_self_contained_with_unique_module_names(built_fmus):
    packages, scripts = set(), set()
    for name, path in built_fmus.items():
        info = inputs.read_build_info(path)
        assert info["model"] == name and info["core_package"].startswith("ckc_core_")
        packages.add(info["core_package"])
        scripts.add(info["script_module"])
        with zipfile.ZipFile(path) as zf:
            assert zf.read("resources/slavemodule.txt").decode().strip() == info["script_module"]
            ours = [f for f in zf.namelist() if f.startswith("resources/") and f.endswith(".py")
                    and not f.startswith("resources/pythonfmu/")]
            assert f"resources/{info['core_package']}/core/dynamics.py" in ours or name != "CkcPlant"
            for f in ours:
                for node in ast.walk(ast.parse(zf.read(f))):
                    mods = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                        [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else []
                    for m in mods:
                        assert m.split(".")[0] not in ("ckc_fmu", "scipy", "matplotlib", "fmu_glue"), (f, m)
    assert len(packages) == len(built_fmus) and len(scripts) == len(built_fmus)


def test_rebuild_is_skipped_when_nothing_changed(built_fmus, tmp_path):
    for path in built_fmus.values():
        shutil.copy(path, tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.glob("*.fmu")}
    for name, table in interfaces.REGISTRY.items():
        path, built = BUILDER.build_one(table, tmp_path)
        assert not built and path.read_bytes() == before[path.name]
    # a changed input (here the model version in the table) rebuilds that FMU only
    changed = dataclasses.replace(interfaces.CKC_PLANT, version="9.9.9")
    path, built = BUILDER.build_one(changed, tmp_path)
    assert built and read_model_description(str(path)).version == "9.9.9"
    assert inputs.read_build_info(path)["hash"] != inputs.read_build_info(built_fmus["CkcPlant"])["hash"]
    path, built = BUILDER.build_one(interfaces.CKC_PLANT, tmp_path, force=False)
    assert built  # the stored hash no longer matches the real table
    path, built = BUILDER.build_one(interfaces.CKC_PLANT, tmp_path, force=True)
    assert built


def test_cli_build(cli, tmp_path):
    r = cli("build", "--out", str(tmp_path), "--only", "PathGenerator")
    assert r.returncode == 0, r.stderr
    assert "built" in r.stdout and (tmp_path / "PathGenerator.fmu").is_file()
    assert f"1 FMU(s) in {tmp_path.resolve()}" in r.stdout  # says where it built
    r = cli("build", "--out", str(tmp_path), "--only", "PathGenerator")
    assert r.returncode == 0 and "up to date" in r.stdout
    r = cli("build", "--out", str(tmp_path), "--only", "Nope")
    assert r.returncode == 2 and "unknown FMU" in r.stderr
    r = cli("build", "--out", str(tmp_path), "--fmi", "4")
    assert r.returncode == 2 and "--fmi 4: unsupported FMI version; expected 2, 3 or 2,3" in r.stderr


def test_cli_build_of_both_versions_keeps_what_is_up_to_date(cli, tmp_path):
    """A second ``build --fmi 2,3`` builds nothing: each version's FMU answers from its stamp."""
    pytest.importorskip("pythonfmu3")
    args = ("build", "--out", str(tmp_path), "--only", "PathGenerator", "--fmi", "2,3")
    first, again = cli(*args), cli(*args)
    assert first.returncode == 0 and again.returncode == 0, first.stderr + again.stderr
    fmus = [tmp_path / "PathGenerator.fmu", tmp_path / "fmi3" / "PathGenerator.fmu"]
    assert [line.split()[0] for line in first.stdout.splitlines()[:2]] == ["built", "built"]
    assert again.stdout.splitlines()[:2] == [f"up to date  {p}" for p in fmus]
    assert all(p.with_name(f".{p.name}.stamp.json").is_file() for p in fmus)


def test_up_to_date_check_reads_stats_only_and_stays_exact(built_fmus, tmp_path, monkeypatch):
    tree = copy_tree(tmp_path / "tree")  # sources to touch: a copy, never the repository
    monkeypatch.setattr(staging, "PACKAGE_DIR", tree / "src" / "ckc_fmu")
    monkeypatch.setattr(staging, "FMU_SOURCES", tree / "fmus")
    monkeypatch.setattr(stamp, "RACY_NS", 0)  # the copies are fresh files: trust their stats
    out = tmp_path / "out"
    out.mkdir()
    shutil.copy(built_fmus["CkcPlant"], out)
    target = out / "CkcPlant.fmu"
    assert BUILDER.build_one(interfaces.CKC_PLANT, out) == (target, False)  # exact check, then stamped
    real_digest = stamp.digest

    def no_hashing(inputs):
        raise AssertionError("the stamp should have answered")

    monkeypatch.setattr(stamp, "digest", no_hashing)
    assert BUILDER.build_one(interfaces.CKC_PLANT, out) == (target, False)  # stats only
    # an input touched but not changed: the stamp no longer answers, the hash does (no rebuild)
    vendored = tree / "src" / "ckc_fmu" / "core" / "dynamics.py"
    st = vendored.stat()
    os.utime(vendored, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    with pytest.raises(AssertionError, match="stamp"):
        BUILDER.build_one(interfaces.CKC_PLANT, out)
    monkeypatch.setattr(stamp, "digest", real_digest)
    before = target.read_bytes()
    assert BUILDER.build_one(interfaces.CKC_PLANT, out) == (target, False)
    assert target.read_bytes() == before
    monkeypatch.setattr(stamp, "digest", no_hashing)
    assert BUILDER.build_one(interfaces.CKC_PLANT, out) == (target, False)  # re-stamped
    # a changed table is never taken for the stamped one
    changed = dataclasses.replace(interfaces.CKC_PLANT, version="9.9.9")
    with pytest.raises(AssertionError, match="stamp"):
        BUILDER.build_one(changed, out)
    # an input changed just before the stamp's stats were taken is checked by its hash: a second
    # change of the same size within the file system's timestamp resolution would not show
    monkeypatch.setattr(stamp, "RACY_NS", 10 ** 18)
    with pytest.raises(AssertionError, match="stamp"):
        BUILDER.build_one(interfaces.CKC_PLANT, out)
    monkeypatch.setattr(stamp, "RACY_NS", 0)
    assert BUILDER.build_one(interfaces.CKC_PLANT, out) == (target, False)
    # a stamp made from another source tree never answers for this one
    other = copy_tree(tmp_path / "other")
    monkeypatch.setattr(staging, "PACKAGE_DIR", other / "src" / "ckc_fmu")
    monkeypatch.setattr(staging, "FMU_SOURCES", other / "fmus")
    with pytest.raises(AssertionError, match="stamp"):
        BUILDER.build_one(interfaces.CKC_PLANT, out)


def test_default_build_dir_in_a_clone_installed_and_chosen(monkeypatch, tmp_path):
    monkeypatch.delenv(BUILD_DIR_VARIABLE, raising=False)
    assert staging.FMU_SOURCES == ROOT / "fmus"  # the tests run from a clone
    assert default_build_dir() == ROOT / "fmus" / "build"
    # installed from a wheel: the per-user cache (XDG), never the package folder
    monkeypatch.setattr(bundled, "in_clone", lambda: False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_build_dir() == tmp_path / "xdg" / "ckc-fmu" / __version__ / "fmus"
    for unset in ("", "relative/cache"):  # unset, empty or relative (invalid per XDG): ~/.cache
        monkeypatch.setenv("XDG_CACHE_HOME", unset)
        assert default_build_dir() == tmp_path / "home" / ".cache" / "ckc-fmu" / __version__ / "fmus"
    # $CKC_FMU_BUILD_DIR wins, installed or in a clone
    monkeypatch.setenv(BUILD_DIR_VARIABLE, str(tmp_path / "mine"))
    assert default_build_dir() == tmp_path / "mine"
    monkeypatch.setattr(bundled, "in_clone", lambda: True)
    assert default_build_dir() == tmp_path / "mine"


def _listing(folder: Path) -> list:
    return sorted((str(p), p.stat().st_mtime_ns) for p in folder.rglob("*")) if folder.exists() else []


def test_the_tests_build_and_cache_in_temporary_folders(hermetic_dirs, cli, tmp_path):
    """conftest points CKC_FMU_BUILD_DIR and CKC_FMU_CACHE_DIR at the session's temporary folders:
    a run through the command line builds and caches there, not in the clone or the home folder."""
    from ckc_fmu.cosim import fmucache

    build, cache = hermetic_dirs[BUILD_DIR_VARIABLE], hermetic_dirs[fmucache.CACHE_VARIABLE]
    for folder in (build, cache):
        assert not folder.is_relative_to(ROOT) and not folder.is_relative_to(Path.home())
    assert default_build_dir() == build and fmucache.root() == cache
    in_clone, in_home = _listing(ROOT / "fmus" / "build"), _listing(bundled.user_cache_dir())
    r = cli("run", str(ROOT / "scenarios" / "line.toml"), "--stop", "0.05", "--no-plots", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr[-2000:]
    assert {"CkcPlant.fmu", "CartesianPD.fmu", "PathGenerator.fmu"} <= {p.name for p in build.glob("*.fmu")}
    assert list((cache / "describe").glob("*.json")) and list((cache / "extract").iterdir())
    assert _listing(ROOT / "fmus" / "build") == in_clone and _listing(bundled.user_cache_dir()) == in_home


def test_resolve_model_builds_into_the_default_dir_under_a_lock(built_fmus, monkeypatch, tmp_path):
    monkeypatch.setenv(BUILD_DIR_VARIABLE, str(tmp_path))
    shutil.copy(built_fmus["PathGenerator"], tmp_path)
    before = (tmp_path / "PathGenerator.fmu").read_bytes()
    assert versions.resolve_model("PathGenerator", "s.toml: components.path.fmu") == tmp_path / "PathGenerator.fmu"
    assert (tmp_path / "PathGenerator.fmu").read_bytes() == before  # up to date: kept, not rebuilt
    assert (tmp_path / ".build.lock").is_file()
    with pytest.raises(InputError) as err:
        versions.resolve_model("Nope", "s.toml: components.path.fmu")
    assert str(err.value).startswith("s.toml: components.path.fmu: unknown FMU model 'Nope'")
    assert all(name in str(err.value) for name in interfaces.REGISTRY)


def test_resolve_model_reports_a_failed_build_as_a_run_failure(monkeypatch, tmp_path):
    monkeypatch.setenv(BUILD_DIR_VARIABLE, str(tmp_path))

    def broken(self, interface, out_dir=None, force=False):
        raise OSError("disk full")

    monkeypatch.setattr(Builder, "build_one", broken)
    with pytest.raises(RunError, match=r"^s.toml: components.plant.fmu: building FMU CkcPlant failed: disk full$"):
        versions.resolve_model("CkcPlant", "s.toml: components.plant.fmu")

    def refused(self, interface, out_dir=None, force=False):
        raise RunError("CkcPlant: the built FMU is not valid")

    monkeypatch.setattr(Builder, "build_one", refused)  # the project's own errors pass unchanged
    with pytest.raises(RunError, match=r"^CkcPlant: the built FMU is not valid$"):
        versions.resolve_model("CkcPlant", "s.toml: components.plant.fmu")


def test_build_refuses_vendored_imports_outside_stdlib_and_numpy(tmp_path):
    with pytest.raises(RunError, match="scipy"):
        staging.check_imports(tmp_path / "x.py", "import math\nfrom scipy.integrate import quad\n")
    staging.check_imports(tmp_path / "x.py", "import math\nimport numpy as np\nfrom .errors import CkcError\n")


def test_interface_tables_are_consistent():
    from ckc_fmu.core.paths import KINDS, PathSpec

    pg = interfaces.PATH_GENERATOR
    for kind in KINDS:  # every curve's fields and the shared ones: the table's starts are their defaults
        for name, default in PathSpec.of(kind).parameters().items():
            start = pg[name].start if name != "kind" else kind
            assert start == default or (default is None and start != start), name
    assert pg["kind"].start == PathSpec().kind
    plant, pd = interfaces.CKC_PLANT, interfaces.CARTESIAN_PD
    assert [v.name for v in plant.of("input")] == ["F1", "F2"]
    assert [v.name for v in plant.of("output")] == ["l1", "l2", "l1_dot", "l2_dot", "x", "y"]
    assert [v.name for v in pd.of("input")] == ["x_d", "y_d", "vx_d", "vy_d", "l1", "l2"]
    assert (pd["kp1"].start, pd["kp2"].start, pd["kd1"].start, pd["kd2"].start) == (2400, 2600, 20, 20)
    with pytest.raises(ValueError, match="unit"):
        interfaces.Variable("z", "output", "continuous", "Real", None, None, "no unit", ())
    with pytest.raises(ValueError, match="not an input"):
        interfaces.make_interface("X", "x", "x.py", (), (
            interfaces.Variable("o", "output", "continuous", "Real", "m", None, "o", ("nope",)),))


def test_docs_port_tables_are_generated_from_the_interface_tables():
    text = docs.DOCS.read_text()
    assert docs.render_docs(text) == text, "run: python -c 'from ckc_fmu.export.build.docs import update_docs; update_docs()'"
    for name in ("CkcPlant", "CartesianPD", "PathGenerator"):
        assert interfaces.markdown(interfaces.get(name)) in text


def test_a_build_after_loading_fmus_in_this_process_uses_the_installed_pythonfmu(built_fmus, tmp_path):
    """A loaded FMU puts its embedded pythonfmu (no binaries) and its vendored package into
    sys.modules; a later build in the same process must still make a complete FMU."""
    from ckc_fmu.cosim.fmi import LogSink
    from ckc_fmu.cosim.fmi.v2 import Fmu2Slave

    guid = read_model_description(str(built_fmus["CkcPlant"])).guid
    s = Fmu2Slave("plant", built_fmus["CkcPlant"], guid)
    s.instantiate(LogSink(level=5))
    try:
        assert any(m.startswith(staging.CORE_PREFIX) for m in sys.modules)
        path, built = BUILDER.build_one(interfaces.CKC_PLANT, tmp_path, force=True)
    finally:
        s.free()
    assert built
    with zipfile.ZipFile(path) as zf:
        assert "binaries/linux64/CkcPlant.so" in zf.namelist()
    assert validation.validate_fmu(path, interfaces.CKC_PLANT) == []
