"""FMUs in a non-Python FMI host: a plain C importer (tests/c/fmi2_host.c) runs CkcPlant.

The C program dlopen()s the FMU binary with RTLD_LOCAL, as C/C++ hosts do, and runs in a
clean environment (no LD_PRELOAD, PYTHONPATH, PYTHONHOME or VIRTUAL_ENV). Its trajectory
under a constant force is checked against the core integrator run here in Python.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import pytest

from ckc_fmu.export import nativehost
from ckc_fmu.core.dynamics import gravity, make_rhs
from ckc_fmu.core.integrator import advance
from ckc_fmu.core.kinematics import forward
from ckc_fmu.core.params import REPORT

from export_helpers import compile_host, extract, run_host

CC = nativehost.find_compiler()
RUNTIME = nativehost.discover_python()
pytestmark = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the native-host shim is built on Linux only"),
    pytest.mark.skipif(CC is None, reason="no C compiler (cc, gcc, clang or $CC) to build the C importer"),
]
needs_runtime = pytest.mark.skipif(bool(RUNTIME.problems()), reason="; ".join(RUNTIME.problems()))


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    return compile_host(CC, tmp_path_factory.mktemp("host") / "fmi2_host")


def _extract(fmu: Path, dest: Path):
    return extract(fmu, dest)


def _run_host(host: Path, unzipped: Path, md, binary: str, h: float, n: int, sets: dict, gets: list[str]):
    return run_host(host, unzipped, md, binary, h, n, sets, gets, instance="plant")


@needs_runtime
def test_c_host_runs_ckc_plant_like_the_core_integrator(built_fmus, host, tmp_path):
    fmu = built_fmus["CkcPlant"]
    assert nativehost.is_native_loadable(fmu), "ckc-fmu build did not apply the native-host shim"
    unzipped, md = _extract(fmu, tmp_path / "plant")
    # a constant force a little off the holding force at home: the arm drifts a few cm in 0.5 s
    g1, g2 = gravity(*REPORT.home, REPORT)
    f1, f2 = g1 + 0.2, g2 - 0.1
    h, n = 0.01, 50
    proc = _run_host(host, unzipped, md, "CkcPlant.so", h, n, {"F1": f1, "F2": f2},
                     ["l1", "l2", "l1_dot", "l2_dot", "x", "y"])
    assert proc.returncode == 0, f"C host failed:\n{proc.stderr}"
    rows = [[float(c) for c in line.split(",")] for line in proc.stdout.split()]  # t, then the outputs
    assert len(rows) == n + 1

    # the reference: the core integrator, same step and the FMU's default sub-step (1 ms)
    max_step = float(next(v.start for v in md.modelVariables if v.name == "max_step"))
    rhs = make_rhs(REPORT, coriolis=True)
    z = (*REPORT.home, 0.0, 0.0)
    worst = 0.0
    for k, row in enumerate(rows):
        assert row[0] == pytest.approx(k * h, abs=1e-15)
        x, y = forward(z[0], z[1], REPORT)
        assert row[1:3] == pytest.approx(z[:2], abs=1e-12, rel=0)
        assert row[3:5] == pytest.approx(z[2:], abs=1e-12, rel=0)
        assert row[5:7] == pytest.approx([x, y], abs=1e-12, rel=0)
        worst = max(worst, abs(row[1] - z[0]), abs(row[2] - z[1]))
        z = advance(rhs, z, f1, f2, h, max_step)
    # the run did move the arm (the comparison is not of two resting states)
    assert abs(rows[-1][1] - REPORT.home[0]) > 0.01 or abs(rows[-1][2] - REPORT.home[1]) > 0.01
    assert worst <= 1e-12


def test_pythonfmu_binary_alone_fails_in_the_c_host(built_fmus, host, tmp_path):
    """The trap the shim fixes: pythonfmu's own binary does not link libpython."""
    fmu = built_fmus["CkcPlant"]
    if not nativehost.is_native_loadable(fmu):
        pytest.skip("the build could not apply the shim here")
    unzipped, md = _extract(fmu, tmp_path / "plant")
    proc = _run_host(host, unzipped, md, "CkcPlant" + nativehost.REAL_SUFFIX, 0.01, 1, {}, ["l1"])
    assert proc.returncode == 1
    assert "undefined symbol: _Py" in proc.stderr


@needs_runtime
def test_shim_reports_a_missing_interpreter_through_the_logger(tmp_path, host, built_fmus):
    """A target machine without the build-time Python: fmi2Instantiate fails with a message."""
    rt = nativehost.PythonRuntime(executable="/nonexistent/python", version=RUNTIME.version,
                                  libpython=Path("/nonexistent/libpython-ckc.so"), soname="libpython-ckc-none.so",
                                  include_dir=RUNTIME.include_dir, site_dirs=(), shared=True)
    unzipped, md = _extract(built_fmus["CkcPlant"], tmp_path / "plant")
    nativehost.compile_shim(unzipped / "binaries" / "linux64" / "CkcPlant.so", rt)
    proc = _run_host(host, unzipped, md, "CkcPlant.so", 0.01, 1, {}, ["l1"])
    assert proc.returncode == 1
    assert "needs the Python interpreter it was built with" in proc.stderr
    assert "/nonexistent/libpython-ckc.so" in proc.stderr


def test_without_a_compiler_the_fmu_is_left_unchanged_with_a_warning(built_fmus, tmp_path):
    fmu = tmp_path / "CkcPlant.fmu"
    with zipfile.ZipFile(built_fmus["CkcPlant"]) as z, zipfile.ZipFile(fmu, "w") as out:
        for info in z.infolist():  # back to pythonfmu's layout: its binary as <id>.so
            if info.filename.endswith(nativehost.REAL_SUFFIX) or info.filename == nativehost.RECORD:
                continue
            name = info.filename
            data = z.read(name)
            if name == "binaries/linux64/CkcPlant.so" and "binaries/linux64/CkcPlant_pythonfmu.so" in z.namelist():
                data = z.read("binaries/linux64/CkcPlant_pythonfmu.so")
            out.writestr(info, data)
    before = fmu.read_bytes()
    with pytest.warns(nativehost.NativeHostWarning, match="Python hosts only"):
        assert nativehost.make_native_loadable(fmu, cc="/nonexistent/cc") is False
    assert fmu.read_bytes() == before
    with pytest.raises(nativehost.NativeHostError):
        nativehost.make_native_loadable(fmu, cc="/nonexistent/cc", strict=True)


@needs_runtime
def test_applying_twice_keeps_pythonfmus_binary(built_fmus, tmp_path):
    fmu = tmp_path / "CkcPlant.fmu"
    shutil.copy(built_fmus["CkcPlant"], fmu)
    with zipfile.ZipFile(fmu) as z:
        real = z.read("binaries/linux64/CkcPlant" + nativehost.REAL_SUFFIX)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert nativehost.make_native_loadable(fmu) is True
    with zipfile.ZipFile(fmu) as z:
        assert z.read("binaries/linux64/CkcPlant" + nativehost.REAL_SUFFIX) == real
        assert z.read("binaries/linux64/CkcPlant.so") != real
        assert len([n for n in z.namelist() if n.startswith("binaries/linux64/")]) == 2
        assert RUNTIME.executable in z.read(nativehost.RECORD).decode()


def test_c_string_literals_round_trip_through_the_compiler(tmp_path):
    text = 'dir with "quotes", back\\slash, tri??graph and ünïcode/ß'
    src = tmp_path / "s.c"
    src.write_text("#include <stdio.h>\nint main(void){fputs(" + nativehost.c_string(text) + ",stdout);return 0;}\n")
    exe = tmp_path / "s"
    subprocess.run([*CC.split(), str(src), "-o", str(exe)], check=True, capture_output=True)
    assert subprocess.run([str(exe)], capture_output=True).stdout.decode("utf-8") == text


def test_an_interpreter_without_shared_libpython_is_reported(monkeypatch, tmp_path):
    """A static interpreter (Py_ENABLE_SHARED = 0) with no libpython installed beside it."""
    real = nativehost.sysconfig.get_config_var
    fake = {"Py_ENABLE_SHARED": 0, "LIBDIR": str(tmp_path), "LDLIBRARY": "libpython3.11.a",
            "INSTSONAME": "libpython3.11.a", "MULTIARCH": ""}
    monkeypatch.setattr(nativehost.sysconfig, "get_config_var", lambda k: fake.get(k, real(k)))
    monkeypatch.setattr(nativehost.sys, "base_prefix", str(tmp_path))
    rt = nativehost.discover_python()
    assert rt.libpython is None and not rt.shared
    assert rt.soname.endswith(".so.1.0")
    (problem,) = [p for p in rt.problems() if "libpython" in p]
    assert "--enable-shared" in problem
    with pytest.raises(nativehost.NativeHostError, match="enable-shared"):
        nativehost.compile_shim(tmp_path / "x.so", rt)


def test_only_pythonfmu_binaries_are_wrapped(tmp_path):
    fmu = tmp_path / "Other.fmu"
    md = ('<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" modelName="Other" guid="{x}">'
          '<CoSimulation modelIdentifier="Other"/><ModelVariables/><ModelStructure/></fmiModelDescription>')
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", md)
        z.writestr("binaries/linux64/Other.so", b"\x7fELF not python at all")
    with pytest.raises(nativehost.NativeHostError, match="not a pythonfmu binary"):
        nativehost.make_native_loadable(fmu)
