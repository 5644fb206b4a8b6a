"""Helpers of the export tests: build and run the minimal C FMI 2 importer (tests/c/fmi2_host.c)."""
from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

HOST_SOURCE = Path(__file__).parent / "c" / "fmi2_host.c"
#: the environment of a plain non-Python host: no LD_PRELOAD, PYTHONPATH, PYTHONHOME, VIRTUAL_ENV
CLEAN_ENV = {"PATH": "/usr/bin:/bin", "LC_ALL": "C"}


def compile_host(cc: str, exe: Path) -> Path:
    """Compile tests/c/fmi2_host.c with the C compiler cc into exe (warnings are errors)."""
    proc = subprocess.run([*cc.split(), "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", str(HOST_SOURCE),
                           "-o", str(exe), "-ldl"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def extract(fmu: Path, dest: Path):
    """Unzip an FMU into dest; returns (dest, fmpy model description)."""
    from fmpy import read_model_description

    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    return dest, read_model_description(str(fmu))


def run_host(host: Path, unzipped: Path, md, binary: str, h: float, n: int, sets: dict, gets: list[str],
             instance: str = "inst") -> subprocess.CompletedProcess:
    """Run the C host on an extracted FMU in CLEAN_ENV: n steps of h [s], Real start values and
    inputs `sets` (name -> value, set before initialization and before every step), printing
    the Real variables `gets` at every communication point (CSV on stdout, time first)."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = [str(host), str(unzipped / "binaries" / "linux64" / binary), (unzipped / "resources").as_uri(),
            md.guid, instance, repr(h), str(n)]
    for name, value in sets.items():
        args += ["--set", f"{vr[name]}={value!r}"]
    for name in gets:
        args += ["--get", str(vr[name])]
    return subprocess.run(args, capture_output=True, text=True, env=CLEAN_ENV, timeout=120)


def rows(stdout: str) -> list[list[float]]:
    return [[float(c) for c in line.split(",")] for line in stdout.split()]


def scenario_with_built_fmus(scenario: Path, built_fmus: dict, dest: Path) -> Path:
    """A copy of ``scenario`` in ``dest`` whose components name the session's built FMUs by path."""
    text = scenario.read_text()
    for name, path in built_fmus.items():
        text = text.replace(f'fmu = "{name}"', f'fmu = "{path}"')
    out = dest / scenario.name
    out.write_text(text)
    return out
