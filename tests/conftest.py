import os
import subprocess
import sys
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
