"""Standalone FMUs (``ckc-fmu build --standalone``) on a machine without Python.

The machine is simulated by a private mount namespace (``unshare --mount``, as root) in which
every Python of this machine (pyenv, the distribution's, /usr/local's, the virtual
environments, the libpython files, the folders on PATH that hold a python) is covered by an
empty folder or /dev/null. There the plain C importer (tests/c/fmi2_host.c, RTLD_LOCAL, only
PATH in its environment) runs

* a plain build, which must fail with its message (so the cover is shown to work);
* the standalone CkcPlant fed the forces of a line run, PathGenerator, and CartesianPD fed the
  line run's path and link lengths, each against what that run recorded, to 1e-12.

Without unshare (not root, no user namespaces) those tests are skipped with the reason.
Outside the namespace: the build refuses numpy, records glibc and the licences, stays under
10 MB; a Python host of the same version runs a standalone FMU with its own interpreter, and
one of another version (another pyenv Python, where installed) is refused with both versions.
"""
from __future__ import annotations

import csv
import glob
import os
import re
import shlex
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from ckc_fmu.cosim import scenario as scen
from ckc_fmu.cosim.master import simulate
from ckc_fmu.export import nativehost, standalone
from ckc_fmu.export.standalone.record import INFO, LICENSES, RECORD

from export_helpers import CLEAN_ENV, compile_host, extract, rows, scenario_with_built_fmus

ROOT = Path(__file__).resolve().parents[1]
LINE = ROOT / "scenarios" / "line.toml"
CC = nativehost.find_compiler()
RUNTIME = nativehost.discover_python()
MODELS = ("CkcPlant", "PathGenerator", "CartesianPD")
pytestmark = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="standalone FMUs are built on Linux only"),
    pytest.mark.skipif(CC is None, reason="no C compiler (cc, gcc, clang or $CC) for the shim and the C importer"),
    pytest.mark.skipif(bool(RUNTIME.problems()), reason="; ".join(RUNTIME.problems()) or "ok"),
    pytest.mark.skipif(shutil.which("strip") is None, reason="no strip (binutils) to shrink the runtime"),
]


# ------------------------------------------------------------------------------------------
# a machine without Python: a mount namespace

def python_places() -> list[str]:
    """Every place of this machine that holds a Python: interpreters, standard libraries,
    libpython files, virtual environments (existing paths; none inside another)."""
    patterns = ["/root/.pyenv", os.environ.get("PYENV_ROOT", ""), "/usr/lib/python3*", "/usr/lib/python2*",
                "/usr/local/lib/python3*", "/usr/bin/python*", "/usr/local/bin/python*",
                "/usr/lib/x86_64-linux-gnu/libpython*", "/usr/lib64/libpython*", "/usr/local/lib/libpython*",
                "/lib/x86_64-linux-gnu/libpython*", "/work/venv*", "/opt/conda", "/root/.local/lib/python*",
                "/root/.local/share/uv", str(ROOT / ".venv"), str(ROOT / "*" / ".venv"), os.environ.get("VIRTUAL_ENV", "")]
    for prefix in {sys.prefix, sys.base_prefix, sys.exec_prefix}:  # this interpreter's and its venv's
        if prefix in ("/", "/usr", "/usr/local", "/opt"):  # a system prefix: only its Python parts
            patterns += [f"{prefix}/lib/python3*", f"{prefix}/bin/python*", f"{prefix}/lib/libpython*"]
        else:
            patterns.append(prefix)
    for folder in os.environ.get("PATH", "").split(os.pathsep):  # any python on PATH (pyenv shims, venvs)
        if folder:
            patterns.append(os.path.join(folder, "python*"))
    found = set()
    for pattern in filter(None, patterns):
        for p in glob.glob(pattern):
            if os.path.exists(p):  # (a dangling symbolic link cannot be a mount point)
                found.add(os.path.realpath(p))
    dirs = sorted(p for p in found if os.path.isdir(p))
    return sorted(p for p in found if not any(p != d and p.startswith(d + "/") for d in dirs))


def covered(argv: list[str], empty: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    """Run argv (in CLEAN_ENV) in a private mount namespace where python_places() are covered."""
    lines = ["set -e"]
    for place in python_places():
        lines.append(f"mount --bind {shlex.quote(str(empty) if os.path.isdir(place) else '/dev/null')} "
                     f"{shlex.quote(place)}")
    lines.append('exec "$@"')
    return subprocess.run(["unshare", "--mount", "--propagation", "private", "sh", "-c", "\n".join(lines), "sh",
                           *argv], capture_output=True, text=True, env=CLEAN_ENV, timeout=timeout)


@pytest.fixture(scope="module")
def empty(tmp_path_factory) -> Path:
    """An empty folder, and the check that this machine lets the tests make the namespace."""
    folder = tmp_path_factory.mktemp("empty")
    if shutil.which("unshare") is None:
        pytest.skip("no unshare (util-linux) to make a mount namespace without Python")
    probe = subprocess.run(["unshare", "--mount", "--propagation", "private", "sh", "-c",
                            f"mount --bind {shlex.quote(str(folder))} {shlex.quote(str(folder))}"],
                           capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"cannot make a private mount namespace here (unshare --mount needs root or user "
                    f"namespaces): {probe.stderr.strip()}")
    return folder


# ------------------------------------------------------------------------------------------
# the line run and the standalone builds (once per module)

@pytest.fixture(scope="module")
def line_run(built_fmus, tmp_path_factory):
    """The line study (8 s, 1 ms) run by the master with the session's FMUs: (columns of the
    recorded arrays, full precision) and its results.csv written by ``ckc-fmu run``."""
    sc = scen.load(LINE, resolve_model=lambda name, where: built_fmus[name])
    res = simulate(sc)
    assert res.completed
    out = tmp_path_factory.mktemp("line")
    toml = scenario_with_built_fmus(LINE, built_fmus, out)
    p = subprocess.run([sys.executable, "-m", "ckc_fmu", "run", str(toml), "--out", str(out / "run"), "--no-plots",
                        "--quiet"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    with open(out / "run" / "results.csv") as f:
        recorded = list(csv.DictReader(f))
    return res, recorded


@pytest.fixture(scope="module")
def standalone_fmus(built_fmus, tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("standalone")
    return {n: standalone.make_standalone(built_fmus[n], out / f"{n}.fmu")[0] for n in MODELS}


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    return compile_host(CC, tmp_path_factory.mktemp("host") / "fmi2_host")


def _inputs_file(path: Path, md, columns: dict[str, list[float]]) -> Path:
    """The C host's --inputs table: the value references, then one row per communication point."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    names = list(columns)
    with open(path, "w") as f:
        f.write(",".join(str(vr[n]) for n in names) + "\n")
        for values in zip(*columns.values()):
            f.write(",".join(repr(float(v)) for v in values) + "\n")
    return path


def _host_args(host: Path, unzipped: Path, md, n: int, gets: list[str], inputs: Path | None) -> list[str]:
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = [str(host), str(unzipped / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"),
            (unzipped / "resources").as_uri(), md.guid, "inst", "0.001", str(n)]
    for name in gets:
        args += ["--get", str(vr[name])]
    return args + (["--inputs", str(inputs)] if inputs else [])


def _run_covered(host, fmu, tmp_path, empty, gets, columns=None, n=None):
    unzipped, md = extract(fmu, tmp_path / fmu.stem)
    inputs = _inputs_file(tmp_path / "inputs.csv", md, columns) if columns else None
    n = n if n is not None else len(next(iter(columns.values()))) - 1
    proc = covered(_host_args(host, unzipped, md, n, gets, inputs), empty)
    assert proc.returncode == 0, f"the standalone {fmu.stem} failed without Python:\n{proc.stderr[-3000:]}"
    got = np.array(rows(proc.stdout))
    assert got.shape == (n + 1, len(gets) + 1)
    return got


# ------------------------------------------------------------------------------------------
# without Python

def test_the_cover_hides_every_python(host, empty):
    probe = covered(["sh", "-c", "for p in python3 python python3.11; do $p -c 1 2>/dev/null && exit 9; done; "
                                 "ls -A /root/.pyenv 2>/dev/null | head -1; exit 0"], empty)
    assert probe.returncode == 0 and not probe.stdout.strip(), (probe.stdout, probe.stderr)


def test_a_plain_fmu_fails_without_python(built_fmus, host, empty, tmp_path):
    """The plain build's shim cannot find the build-time interpreter there: its message."""
    unzipped, md = extract(built_fmus["CkcPlant"], tmp_path / "plain")
    proc = covered(_host_args(host, unzipped, md, 1, ["l1"], None), empty)
    assert proc.returncode == 1
    assert "needs the Python interpreter it was built with" in proc.stderr, proc.stderr
    # the same FMU runs outside the namespace (so what failed was the Python it needs)
    assert subprocess.run(_host_args(host, unzipped, md, 1, ["l1"], None), capture_output=True, text=True,
                          env=CLEAN_ENV).returncode == 0


def test_standalone_plant_reproduces_the_line_run_without_python(standalone_fmus, line_run, host, empty, tmp_path):
    res, recorded = line_run
    got = _run_covered(host, standalone_fmus["CkcPlant"], tmp_path, empty, ["l1", "l2"],
                       {"F1": res["controller.F1"], "F2": res["controller.F2"]})
    assert got[-1, 0] == pytest.approx(8.0, abs=1e-12)
    assert np.abs(got[:, 1] - res["plant.l1"]).max() <= 1e-12
    assert np.abs(got[:, 2] - res["plant.l2"]).max() <= 1e-12
    assert np.ptp(got[:, 1]) > 0.05  # the arm moved (0.10 m of line)
    # fed results.csv's forces (12 significant digits), against results.csv's lengths
    csv_got = _run_covered(host, standalone_fmus["CkcPlant"], tmp_path / "csv", empty, ["l1", "l2"],
                           {"F1": [float(r["controller.F1"]) for r in recorded],
                            "F2": [float(r["controller.F2"]) for r in recorded]})
    for j, name in ((1, "plant.l1"), (2, "plant.l2")):
        assert np.abs(csv_got[:, j] - [float(r[name]) for r in recorded]).max() <= 1e-12


def test_standalone_path_generator_reproduces_the_line_run_without_python(standalone_fmus, line_run, host, empty,
                                                                          tmp_path):
    res, _ = line_run
    names = ["x_d", "y_d", "vx_d", "vy_d"]
    got = _run_covered(host, standalone_fmus["PathGenerator"], tmp_path, empty, names, n=len(res.time) - 1)
    for j, name in enumerate(names, 1):
        assert np.abs(got[:, j] - res[f"path.{name}"]).max() <= 1e-12, name
    assert np.hypot(*np.ptp(got[:, 1:3], axis=0)) > 0.09  # 10 cm of line


def test_standalone_controller_reproduces_the_line_run_without_python(standalone_fmus, line_run, host, empty,
                                                                      tmp_path):
    res, _ = line_run
    inputs = {n: res[f"path.{n}"] for n in ("x_d", "y_d", "vx_d", "vy_d")}
    inputs.update(l1=res["plant.l1"], l2=res["plant.l2"])
    got = _run_covered(host, standalone_fmus["CartesianPD"], tmp_path, empty, ["F1", "F2", "x", "y"], inputs)
    assert np.abs(got[:, 1:3] - np.column_stack([res["controller.F1"], res["controller.F2"]])).max() <= 1e-12
    assert np.abs(got[:, 3:5] - np.column_stack([res["controller.x"], res["controller.y"]])).max() <= 1e-12
    assert np.ptp(got[:, 1]) > 1.0  # the controller did act [N]


# ------------------------------------------------------------------------------------------
# the build

def test_standalone_fmu_contents_record_and_licences(standalone_fmus, tmp_path):
    for name, fmu in standalone_fmus.items():
        assert fmu.stat().st_size <= 10 * 2 ** 20, f"{name}: {fmu.stat().st_size} bytes"
        info = standalone.read_info(fmu)
        with zipfile.ZipFile(fmu) as z:
            names = set(z.namelist())
            record = z.read(RECORD).decode()
            psf = z.read(LICENSES + "CPython-LICENSE.txt").decode()
            mit = z.read(LICENSES + "pythonfmu-LICENSE").decode()
            runtime = f"binaries/linux64/python{sys.version_info.major}.{sys.version_info.minor}/"
            assert runtime + RUNTIME.soname in names
            assert runtime + info["stdlib_zip"] in names
            assert nativehost.RECORD not in names  # the plain build's "needs the build-time Python"
            with zipfile.ZipFile(z.open(runtime + info["stdlib_zip"])) as stdlib:
                inner = stdlib.infolist()
            libpython = z.read(runtime + RUNTIME.soname)
        assert "PYTHON SOFTWARE FOUNDATION LICENSE" in psf
        assert "Permission is hereby granted, free of charge" in mit  # MIT
        assert all(i.compress_type == zipfile.ZIP_STORED for i in inner)  # zipimport needs no zlib
        assert {"json/__init__.pyc", "encodings/utf_8.pyc", "enum.pyc"} <= {i.filename for i in inner}
        assert "math" in info["extension_modules"]
        assert not any(i.filename.startswith(("numpy", "site-packages")) for i in inner)
        assert f"glibc {info['requires']['glibc']} or newer" in record
        # the glibc version recorded: the newest GLIBC_2.x that readelf lists for the bundled libpython
        # is not newer than it, and it is not newer than this machine's C library
        required = tuple(map(int, info["requires"]["glibc"].split(".")))
        if shutil.which("readelf"):  # the versions readelf lists for the bundled libpython: none newer
            (tmp_path / "lib.so").write_bytes(libpython)
            listing = subprocess.run(["readelf", "-V", "-W", str(tmp_path / "lib.so")], capture_output=True,
                                     text=True).stdout
            found = {tuple(map(int, v.split("."))) for v in re.findall(r"GLIBC_(2\.\d+(?:\.\d+)?)", listing)}
            assert found and max(found) <= required
        machine = os.confstr("CS_GNU_LIBC_VERSION").split()[1]  # and not newer than this machine's
        assert required <= tuple(map(int, machine.split(".")))
    # core.paths imports numpy inside one function (distance_to_curve, for plots): recorded, not bundled
    assert "numpy" in standalone.read_info(standalone_fmus["PathGenerator"])["not_bundled_lazy_imports"]


def test_the_build_refuses_numpy(built_fmus, tmp_path):
    """An FMU whose vendored code imports numpy (at module level) is refused, naming it."""
    src = built_fmus["CkcPlant"]
    fmu = tmp_path / "CkcPlant.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if "/core/kinematics.py" in item.filename:
                data += b"\nimport numpy as _np\n"
            zout.writestr(item, data)
    with pytest.raises(standalone.StandaloneError, match=r"imports 'numpy' \(imported by ckc_core_\w+\.core\.kinematics\)"):
        standalone.make_standalone(fmu, tmp_path / "out.fmu")
    assert not (tmp_path / "out.fmu").exists()


def test_the_build_is_kept_when_up_to_date(standalone_fmus, built_fmus, tmp_path):
    target = tmp_path / "CkcPlant.fmu"
    shutil.copy(standalone_fmus["CkcPlant"], target)
    before = target.stat().st_mtime_ns
    assert standalone.make_standalone(built_fmus["CkcPlant"], target) == (target, False)
    assert target.stat().st_mtime_ns == before


def test_cli_build_standalone(cli, tmp_path):
    p = cli("build", "--standalone", "--only", "CkcPlant", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    fmu = tmp_path / "standalone" / "CkcPlant.fmu"
    assert standalone.is_standalone(fmu) and not standalone.is_standalone(tmp_path / "CkcPlant.fmu")
    again = cli("build", "--standalone", "--only", "CkcPlant", "--out", str(tmp_path))
    assert again.returncode == 0 and again.stdout.count("up to date") == 2, again.stdout


# ------------------------------------------------------------------------------------------
# in Python hosts

def test_a_python_host_of_the_same_version_runs_it_with_its_own_interpreter(standalone_fmus, built_fmus):
    from fmpy import simulate_fmu

    kw = dict(stop_time=0.2, output_interval=0.001, output=["l1", "l2"], start_values={"l1_0": 0.85})
    a = simulate_fmu(str(standalone_fmus["CkcPlant"]), **kw)
    b = simulate_fmu(str(built_fmus["CkcPlant"]), **kw)
    assert np.array_equal(a["l1"], b["l1"]) and np.array_equal(a["l2"], b["l2"])
    assert abs(a["l1"][-1] - 0.85) > 1e-4


def _other_pythons() -> list[str]:
    """Interpreters of another minor version (pyenv's, the system's)."""
    here = f"{sys.version_info.major}.{sys.version_info.minor}"
    out = []
    for exe in sorted(glob.glob("/root/.pyenv/versions/3.*/bin/python3.*") + glob.glob("/usr/bin/python3.*")):
        name = os.path.basename(exe)
        if name.startswith("python3.") and name[6:].replace(".", "").isdigit() and name[6:] != here:
            out.append(exe)
    return out


PYHOST = '''
import ctypes, sys
binary, guid, resources = sys.argv[1:4]
lib = ctypes.CDLL(binary)
messages = []
LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_char_p, ctypes.c_char_p)
logger = LOGGER(lambda env, inst, status, cat, fmt, arg: messages.append((status, (arg or b"").decode())))
class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocate", ctypes.c_void_p), ("free", ctypes.c_void_p),
                ("step", ctypes.c_void_p), ("env", ctypes.c_void_p)]
libc = ctypes.CDLL(None)
cb = Callbacks(logger, ctypes.cast(libc.calloc, ctypes.c_void_p), ctypes.cast(libc.free, ctypes.c_void_p), None, None)
lib.fmi2Instantiate.restype = ctypes.c_void_p
lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                                ctypes.POINTER(Callbacks), ctypes.c_int, ctypes.c_int]
c = lib.fmi2Instantiate(b"plant", 1, guid.encode(), resources.encode(), ctypes.byref(cb), 0, 0)
print("instance" if c else "refused")
for status, text in messages:
    print(status, text)
'''


@pytest.mark.parametrize("kind", ["standalone", "plain"])
def test_a_python_host_of_another_version_is_refused(kind, standalone_fmus, built_fmus, tmp_path):
    others = _other_pythons()
    if not others:
        pytest.skip("no Python of another minor version on this machine "
                    "(looked in /root/.pyenv/versions and /usr/bin)")
    fmu = standalone_fmus["CkcPlant"] if kind == "standalone" else built_fmus["CkcPlant"]
    unzipped, md = extract(fmu, tmp_path / "plant")
    for exe in others:
        p = subprocess.run([exe, "-I", "-c", PYHOST, str(unzipped / "binaries" / "linux64" / "CkcPlant.so"), md.guid,
                            (unzipped / "resources").as_uri()], capture_output=True, text=True, timeout=120)
        version = subprocess.run([exe, "-c", "import platform; print(platform.python_version())"],
                                 capture_output=True, text=True).stdout.strip()
        assert p.returncode == 0, (exe, p.stderr)
        lines = p.stdout.splitlines()
        assert lines[0] == "refused", (exe, p.stdout)
        assert lines[1].startswith("4 ")  # fmi2Fatal
        assert f"runs Python {RUNTIME.version} code" in lines[1] and f"runs Python {version}," in lines[1], lines[1]


# ------------------------------------------------------------------------------------------
# systems

def test_export_fmu_standalone_runs_the_closed_loop_without_python(cli, built_fmus, line_run, host, empty, tmp_path):
    """export-fmu --standalone: the closed loop as one FMU whose three nested FMUs are standalone
    (in one process they share the runtime the first one starts, each adding its own modules)."""
    res, _ = line_run
    toml = scenario_with_built_fmus(LINE, built_fmus, tmp_path)
    p = cli("export-fmu", str(toml), "-o", str(tmp_path / "robot.fmu"), "--standalone")
    assert p.returncode == 0, p.stderr
    unzipped, md = extract(tmp_path / "robot.fmu", tmp_path / "robot")
    for name in MODELS:  # the container keeps its nested FMUs unzipped in resources/<name>/
        assert (unzipped / "resources" / name / INFO).is_file(), name
    vr = {v.name: v.valueReference for v in md.modelVariables}
    n = len(res.time) - 1
    args = [str(host), str(unzipped / "binaries" / "linux64" / "container_fmu.so"), (unzipped / "resources").as_uri(),
            md.guid, "robot", "0.001", str(n), "--get", str(vr["plant.x"]), "--get", str(vr["plant.y"])]
    proc = covered(args, empty)
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = np.array(rows(proc.stdout))
    assert got.shape == (n + 1, 3)
    assert np.hypot(got[:, 1] - res["plant.x"], got[:, 2] - res["plant.y"]).max() <= 1e-12
    assert np.hypot(*np.ptp(got[:, 1:], axis=0)) > 0.09  # the gripper went along the line


# ------------------------------------------------------------------------------------------
# FMI 3.0 (pythonfmu3)

HOST3 = Path(__file__).parent / "c" / "fmi3_host.c"


@pytest.fixture(scope="module")
def standalone_fmus3(built_fmus3, tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("standalone3")
    return {n: standalone.make_standalone(built_fmus3[n], out / f"{n}.fmu", fmi=3)[0] for n in MODELS}


@pytest.fixture(scope="module")
def host3(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("host3") / "fmi3_host"
    proc = subprocess.run([*CC.split(), "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", str(HOST3), "-o", str(exe),
                           "-ldl"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def test_fmi3_standalone_fmus_reproduce_the_line_run_without_python(standalone_fmus3, line_run, host3, empty,
                                                                   tmp_path):
    """The FMI 3.0 builds' standalone forms, fed the (FMI 2.0) line run's inputs, give its outputs."""
    res, _ = line_run
    cases = {
        "CkcPlant": ({"F1": res["controller.F1"], "F2": res["controller.F2"]}, {"l1": "plant.l1", "l2": "plant.l2"}),
        "PathGenerator": ({}, {n: f"path.{n}" for n in ("x_d", "y_d", "vx_d", "vy_d")}),
        "CartesianPD": ({**{n: res[f"path.{n}"] for n in ("x_d", "y_d", "vx_d", "vy_d")},
                         "l1": res["plant.l1"], "l2": res["plant.l2"]},
                        {n: f"controller.{n}" for n in ("F1", "F2", "x", "y")}),
    }
    n = len(res.time) - 1
    for name, (columns, outputs) in cases.items():
        unzipped, md = extract(standalone_fmus3[name], tmp_path / name)
        assert (unzipped / "binaries" / "x86_64-linux" / f"python{RUNTIME.version}" / RUNTIME.soname).is_file()
        vr = {v.name: v.valueReference for v in md.modelVariables}
        args = [str(host3), str(unzipped / "binaries" / "x86_64-linux" / f"{name}.so"), str(unzipped / "resources") + "/",
                md.guid, "inst", "0.001", str(n)]
        for out in outputs:
            args += ["--get", str(vr[out])]
        if columns:
            args += ["--inputs", str(_inputs_file(tmp_path / f"{name}_in.csv", md, columns))]
        proc = covered(args, empty)
        assert proc.returncode == 0, f"{name}:\n{proc.stderr[-3000:]}"
        got = np.array(rows(proc.stdout))
        assert got.shape == (n + 1, len(outputs) + 1)
        for j, column in enumerate(outputs.values(), 1):
            assert np.abs(got[:, j] - res[column]).max() <= 1e-12, (name, column)


def test_export_ssp_standalone_runs_in_ecos_without_python(cli, built_fmus, line_run, empty, tmp_path):
    """export-ssp --standalone, run by Ecos's command-line engine (C++), copied out of its wheel
    with its libtbb, with every Python covered: the Jacobi master's gripper path within the CSV's
    6 decimals."""
    import importlib.util

    spec = importlib.util.find_spec("ecospy")
    tbb = [Path(p) / "lib" / "libtbb.so.12" for p in (sys.prefix, sys.base_prefix)]
    if spec is None or not any(t.is_file() for t in tbb):
        pytest.skip("ecospy and tbb (the test extra) are not installed: no SSP engine without Python here")
    binaries = Path(spec.submodule_search_locations[0]) / "binaries"
    engine = tmp_path / "ecos"
    (engine / "lib").mkdir(parents=True)
    for name in ("ecos", "proxyfmu"):
        shutil.copy(binaries / name, engine / name)
        (engine / name).chmod(0o755)
    shutil.copy(next(t for t in tbb if t.is_file()), engine / "lib" / "libtbb.so.12")
    toml = scenario_with_built_fmus(LINE, built_fmus, tmp_path)
    archive = tmp_path / "line.ssp"
    p = cli("export-ssp", str(toml), "-o", str(archive), "--standalone")
    assert p.returncode == 0, p.stderr
    with zipfile.ZipFile(archive) as z:
        for name in MODELS:
            (tmp_path / f"{name}.fmu").write_bytes(z.read(f"resources/{name}.fmu"))
            assert standalone.is_standalone(tmp_path / f"{name}.fmu")
    proc = covered(["env", f"LD_LIBRARY_PATH={engine / 'lib'}", "sh", "-c",
                    f"cd {shlex.quote(str(tmp_path))} && exec {shlex.quote(str(engine / 'ecos'))} simulate --path "
                    f"{shlex.quote(str(archive))} --stepSize 0.001 --stopTime 8 --parameterSet scenario"], empty)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    with open(tmp_path / "line.csv") as f:
        table = list(csv.reader(f))
    header = [h.strip().split("[")[0] for h in table[0]]
    wanted = [header.index(n) for n in ("time", "plant::x", "plant::y")]
    data = np.array([[float(row[i]) for i in wanted] for row in table[1:]])  # (string parameters too)
    header = ["time", "plant::x", "plant::y"]
    sc = scen.load(toml, scen.Overrides(algorithm="jacobi"))
    jacobi = simulate(sc)
    assert jacobi.completed
    n = len(jacobi.time) - 1  # Ecos writes the points 0 .. stop - h
    assert data.shape == (n, 3) and np.abs(data[:, 0] - jacobi.time[:n]).max() < 1e-9
    gap = np.hypot(data[:, 1] - jacobi["plant.x"][:n], data[:, 2] - jacobi["plant.y"][:n])
    assert gap.max() < 1e-6, gap.max()  # 6 decimals: up to hypot(0.5e-6, 0.5e-6) = 0.71e-6 m of rounding
    assert np.hypot(*np.ptp(data[:, 1:], axis=0)) > 0.09


def test_export_crosscheck_standalone(cli, tmp_path):
    """export-crosscheck --standalone lays out the standalone forms, valid for the cross-check."""
    from fmpy.cross_check.validate_vendor_repo import validate_repo

    p = cli("export-crosscheck", str(tmp_path / "xc"), "--fmi", "2", "--standalone", "--stop", "0.2")
    assert p.returncode == 0, p.stderr
    fmus = sorted((tmp_path / "xc").rglob("*.fmu"))
    assert {f.stem for f in fmus} == set(MODELS)
    for fmu in fmus:
        assert standalone.is_standalone(fmu), fmu
        assert "needs no Python" in (fmu.parent / "ReadMe.md").read_text()
    fmu_count, _results, problems = validate_repo(str(tmp_path / "xc"))
    assert fmu_count == len(MODELS) and problems == []
