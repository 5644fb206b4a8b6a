"""The wheel works for a new user: built from the sdist (``python -m build``), installed with its
dependencies into a fresh virtual environment, and used from an empty folder with nothing
of this clone around: ``ckc-fmu build --out fmus``, ``ckc-fmu validate fmus``, ``ckc-fmu
scenarios [--copy DIR]`` and ``ckc-fmu run`` of the bundled line study, whose results.csv
must equal the clone's run of the same scenario.

Skipped only when the fresh environment cannot be created (``venv`` fails, or pip cannot
install the dependencies from the package index or its cache); everything after that is
this project's and fails loudly. One environment and one wheel per module (pip's cache
makes the installs fast).
"""
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

from ckc_fmu import __version__
from ckc_fmu.core.interfaces import REGISTRY
from conftest import ROOT, run_cli

pytestmark = pytest.mark.slow

#: the line study's result columns (the CLI contract: time and <instance>.<variable>)
LINE_COLUMNS = ["time", "path.x_d", "path.y_d", "path.vx_d", "path.vy_d", "controller.F1", "controller.F2",
                "controller.x", "controller.y", "plant.l1", "plant.l2", "plant.l1_dot", "plant.l2_dot",
                "plant.x", "plant.y"]


def _pip(py: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check", *args],
                          capture_output=True, text=True, timeout=900)


@pytest.fixture(scope="module")
def venv(tmp_path_factory) -> Path:
    """A fresh virtual environment with the package's declared dependencies (not the package)."""
    where = tmp_path_factory.mktemp("wheel_venv")
    r = subprocess.run([sys.executable, "-m", "venv", "--clear", str(where)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot create a virtual environment (python -m venv failed): {r.stderr[-500:]}")
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    r = _pip(where / "bin" / "python", *deps)
    if r.returncode != 0:
        pytest.skip(f"cannot install the dependencies into a fresh environment (pip failed): {r.stderr[-500:]}")
    return where


@pytest.fixture(scope="module")
def build_run(tmp_path_factory) -> tuple[subprocess.CompletedProcess, Path]:
    """``python -m build`` of the clone (the sdist, then the wheel from it): its output and folder."""
    out = tmp_path_factory.mktemp("dist")
    r = subprocess.run([sys.executable, "-m", "build", "--outdir", str(out), str(ROOT)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    return r, out


@pytest.fixture(scope="module")
def wheel(build_run) -> Path:
    """The wheel, built from the sdist as ``python -m build`` does (no stale build/ folder)."""
    wheels = list(build_run[1].glob("*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def test_build_prints_no_deprecation_warning(build_run, wheel):
    """The license as an SPDX expression (not the deprecated table), and it reaches the metadata."""
    r = build_run[0]
    assert "Deprecat" not in r.stdout + r.stderr, [ln for ln in (r.stdout + r.stderr).splitlines() if "eprecat" in ln]
    with zipfile.ZipFile(wheel) as z:
        meta = z.read(next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))).decode()
    assert "License-Expression: MIT" in meta.splitlines(), meta[:1500]


@pytest.fixture(scope="module")
def user(venv, wheel, tmp_path_factory):
    """Run ``ckc-fmu ARGS`` of the installed wheel in a folder, as a user's shell would: the
    fresh environment's bin/ first on PATH, this clone nowhere, a private per-user cache."""
    r = _pip(venv / "bin" / "python", str(wheel))  # with its dependencies (already there): checks them
    assert r.returncode == 0, r.stderr[-3000:]
    cache = tmp_path_factory.mktemp("xdg_cache")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "CKC_FMU_BUILD_DIR", "PYTHONHOME")}
    env.update(PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}", VIRTUAL_ENV=str(venv),
               XDG_CACHE_HOME=str(cache), PYTHONUNBUFFERED="1")

    def ckc_fmu(*args: str, cwd: Path) -> subprocess.CompletedProcess:  # the wheel's script, never another on PATH
        return subprocess.run([str(venv / "bin" / "ckc-fmu"), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)

    ckc_fmu.cache = cache
    return ckc_fmu


@pytest.fixture(scope="module")
def clone_line(tmp_path_factory) -> Path:
    """results.csv of this clone's run of scenarios/line.toml."""
    out = tmp_path_factory.mktemp("clone_line")
    r = run_cli("run", str(ROOT / "scenarios" / "line.toml"), "--out", str(out), "--no-plots", "--quiet")
    assert r.returncode == 0, r.stderr[-3000:]
    return out / "results.csv"


def _assert_same_results(csv: Path, reference: Path) -> None:
    assert csv.is_file(), f"{csv} was not written"
    header = csv.read_text().splitlines()[0].split(",")
    assert header == LINE_COLUMNS
    assert reference.read_text().splitlines()[0].split(",") == LINE_COLUMNS
    got, want = (np.loadtxt(f, delimiter=",", skiprows=1) for f in (csv, reference))
    assert got.shape == want.shape == (8001, len(LINE_COLUMNS))
    assert np.max(np.abs(got - want)) <= 1e-12


def test_wheel_carries_the_package_the_adapters_and_the_scenarios(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    src = ROOT / "src"
    for init in (src / "ckc_fmu").rglob("__init__.py"):  # every subpackage (pyproject lists them)
        assert init.relative_to(src).as_posix() in names
    for f in (ROOT / "fmus").glob("*.py"):
        assert f"ckc_fmu/_bundled/fmus/{f.name}" in names
    for f in [*(ROOT / "scenarios").glob("*.toml"), ROOT / "scenarios" / "README.md"]:
        assert f"ckc_fmu/_bundled/scenarios/{f.name}" in names
    for f in [*(ROOT / "sweeps").glob("*.toml"), ROOT / "sweeps" / "README.md"]:
        assert f"ckc_fmu/_bundled/sweeps/{f.name}" in names
    assert "ckc_fmu/export/native/fmi2_python_shim.c" in names
    package = "ckc_fmu/export/build/"  # the package of the builds, not a build folder
    assert not [n for n in names if n.endswith(".fmu") or "/build/" in n and not n.startswith(package)
                or n.startswith(("fmus/", "scenarios/"))]
    assert all(n.endswith(".py") for n in names if n.startswith(package))  # no stamps, locks, caches


def test_build_and_validate_from_an_empty_folder(user, tmp_path):
    r = user("build", "--out", "fmus", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert sorted(p.name for p in (tmp_path / "fmus").glob("*.fmu")) == sorted(f"{n}.fmu" for n in REGISTRY)
    assert f"{len(REGISTRY)} FMU(s) in {tmp_path / 'fmus'}" in r.stdout
    r = user("validate", "fmus", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{len(REGISTRY)} FMU(s) valid" in r.stdout


def test_bundled_scenarios_are_listed_copied_and_run(user, clone_line, tmp_path):
    r = user("scenarios", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    listed = {line.split()[0] for line in r.stdout.splitlines()[:-1]}
    assert listed == {p.stem for p in (ROOT / "scenarios").glob("*.toml")}
    r = user("scenarios", "--copy", "scenarios", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "scenarios" / "line.toml").read_text() == (ROOT / "scenarios" / "line.toml").read_text()
    r = user("scenarios", "--copy", "scenarios", cwd=tmp_path)
    assert r.returncode == 2 and "line.toml" in r.stderr and "--force" in r.stderr and "Traceback" not in r.stderr
    r = user("run", "scenarios/line.toml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    _assert_same_results(tmp_path / "results" / "line" / "results.csv", clone_line)
    # the FMUs the run needed were built in the per-user cache, not in the installed package
    cached = user.cache / "ckc-fmu" / __version__ / "fmus"
    assert {"CkcPlant.fmu", "CartesianPD.fmu", "PathGenerator.fmu"} <= {p.name for p in cached.glob("*.fmu")}


def test_a_bundled_sweep_is_found_by_name_from_an_empty_folder(user, tmp_path):
    """``ckc-fmu sweep NAME`` finds the wheel's sweeps: an unknown name lists them (the sweep
    itself, 39 runs of 20 s, is not run here)."""
    r = user("sweep", "no_such_sweep", cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "one of the bundled sweeps: " + ", ".join(sorted(p.stem for p in (ROOT / "sweeps").glob("*.toml"))) \
        in r.stderr, r.stderr


def test_run_a_bundled_scenario_by_name_from_an_empty_folder(user, clone_line, tmp_path):
    """``ckc-fmu run line``: NAME finds the bundled scenario when no such file exists (the
    commands layer's run-by-name; this test fails until that change is merged)."""
    r = user("run", "line", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    out = tmp_path / "results" / "line"
    for name in ("metrics.json", "path_xy.png"):
        assert (out / name).is_file(), name
    _assert_same_results(out / "results.csv", clone_line)
