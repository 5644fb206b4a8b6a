import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_cli(*args: str, cwd: Path | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run ``python -m ckc_fmu ARGS`` as a user would, capturing output."""
    return subprocess.run([sys.executable, "-m", "ckc_fmu", *args], cwd=cwd or ROOT, capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, "PYTHONUNBUFFERED": "1"})


@pytest.fixture
def cli():
    return run_cli


#: the session's default build folder and FMU cache (variable -> folder), see hermetic_dirs
HERMETIC: dict[str, Path] = {}
_SAVED: dict[str, str | None] = {}


def pytest_configure(config):
    """Point the default build folder and the FMU cache at temporary folders before any test
    module is imported (so nothing computed at import sees the user's)."""
    from ckc_fmu.cosim.fmucache import CACHE_VARIABLE
    from ckc_fmu.export.fmubuild import BUILD_DIR_VARIABLE

    base = Path(tempfile.mkdtemp(prefix="ckc_fmu_tests_"))
    for name, sub in ((BUILD_DIR_VARIABLE, "build_dir"), (CACHE_VARIABLE, "fmu_cache")):
        HERMETIC[name] = base / sub
        HERMETIC[name].mkdir()
        _SAVED[name] = os.environ.get(name)
        os.environ[name] = str(HERMETIC[name])


def pytest_unconfigure(config):
    for name, value in _SAVED.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    if HERMETIC:
        shutil.rmtree(next(iter(HERMETIC.values())).parent, ignore_errors=True)


@pytest.fixture(scope="session", autouse=True)
def hermetic_dirs():
    """The session's default build folder and FMU cache: temporary folders, set in this process's
    environment for the whole session (subprocesses, run_cli's among them, inherit them), so no
    test writes into the repository's fmus/build or the user's ~/.cache/ckc-fmu. A test that
    sets its own (monkeypatch.setenv / delenv) wins for its duration. variable -> folder."""
    with pytest.MonkeyPatch.context() as mp:
        for name, folder in HERMETIC.items():  # again, should anything at import have changed them
            mp.setenv(name, str(folder))
        yield dict(HERMETIC)


@pytest.fixture(scope="session")
def fresh_python(tmp_path_factory):
    """A virtual environment with only fmpy and numpy from PyPI (created once per session)."""
    where = tmp_path_factory.mktemp("fresh_venv")
    subprocess.run([sys.executable, "-m", "venv", "--clear", str(where)], check=True, capture_output=True)
    py = where / "bin" / "python"
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check", "fmpy", "numpy"],
                       capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        pytest.skip(f"cannot create a fresh fmpy+numpy environment (pip install failed): {r.stderr[-500:]}")
    return py


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory):
    """Build every registered FMU once per test session into a temporary folder; name -> .fmu path."""
    from ckc_fmu.export.fmubuild import build_all

    return build_all(tmp_path_factory.mktemp("fmus"))


def free_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago (for robot servers in tests)."""
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture(scope="session")
def built_fmus3(tmp_path_factory):
    """The FMI 3.0 builds (co-simulation and model exchange) once per session; name -> .fmu path
    (skipped without pythonfmu3, the optional ``fmi3`` extra)."""
    pytest.importorskip("pythonfmu3")
    from ckc_fmu.export.fmi3build import build_all

    return build_all(tmp_path_factory.mktemp("fmus3"))
