"""FMI 3.0 builds in a non-Python host: tests/c/fmi3_host.c runs the FMI 3 CkcPlant with no
LD_PRELOAD or Python environment variables (the native-host shim, native/fmi3_python_shim.c)."""
from __future__ import annotations

import subprocess
import sys

import pytest

from ckc_fmu.core.dynamics import gravity, make_rhs
from ckc_fmu.core.integrator import advance
from ckc_fmu.core.params import REPORT
from ckc_fmu.export import nativehost

from export_helpers import CLEAN_ENV, extract, rows

CC = nativehost.find_compiler()
RUNTIME = nativehost.discover_python()
HOST3 = __import__("pathlib").Path(__file__).parent / "c" / "fmi3_host.c"
pytestmark = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the native-host shim is built on Linux only"),
    pytest.mark.skipif(CC is None, reason="no C compiler to build the C importer"),
    pytest.mark.skipif(bool(RUNTIME.problems()), reason="; ".join(RUNTIME.problems()) or "ok"),
]


@pytest.fixture(scope="module")
def host3(tmp_path_factory):
    exe = tmp_path_factory.mktemp("host3") / "fmi3_host"
    proc = subprocess.run([*CC.split(), "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", str(HOST3), "-o",
                           str(exe), "-ldl"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def _run(host3, unzipped, md, binary, h, n, sets, gets):
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = [str(host3), str(unzipped / "binaries" / "x86_64-linux" / binary), str(unzipped / "resources") + "/",
            md.guid, "plant", repr(h), str(n)]
    for name, value in sets.items():
        args += ["--set", f"{vr[name]}={value!r}"]
    for name in gets:
        args += ["--get", str(vr[name])]
    return subprocess.run(args, capture_output=True, text=True, env=CLEAN_ENV, timeout=120)


def test_c_host_runs_the_fmi3_plant_like_the_core_integrator(built_fmus3, host3, tmp_path):
    fmu = built_fmus3["CkcPlant"]
    assert nativehost.is_native_loadable(fmu, nativehost.FMI3)
    unzipped, md = extract(fmu, tmp_path / "plant")
    g1, g2 = gravity(*REPORT.home, REPORT)
    f1, f2 = g1 + 0.2, g2 - 0.1
    h, n = 0.01, 50
    proc = _run(host3, unzipped, md, "CkcPlant.so", h, n, {"F1": f1, "F2": f2}, ["l1", "l2", "l1_dot", "l2_dot"])
    assert proc.returncode == 0, proc.stderr
    got = rows(proc.stdout)
    assert len(got) == n + 1
    rhs, z = make_rhs(REPORT, coriolis=True), (*REPORT.home, 0.0, 0.0)
    for k, row in enumerate(got):
        assert row[0] == pytest.approx(k * h, abs=1e-15)
        assert row[1:] == pytest.approx(list(z), abs=1e-12, rel=0)
        z = advance(rhs, z, f1, f2, h, 1e-3)
    assert abs(got[-1][1] - REPORT.home[0]) > 0.01 or abs(got[-1][2] - REPORT.home[1]) > 0.01


def test_pythonfmu3_binary_alone_fails_in_the_c_host(built_fmus3, host3, tmp_path):
    unzipped, md = extract(built_fmus3["CkcPlant"], tmp_path / "plant")
    proc = _run(host3, unzipped, md, "CkcPlant" + nativehost.REAL_SUFFIX, 0.01, 1, {}, ["l1"])
    assert proc.returncode == 1 and "undefined symbol: _Py" in proc.stderr, proc.stderr
