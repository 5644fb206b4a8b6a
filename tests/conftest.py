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
def built_fmus(tmp_path_factory):
    """Build every registered FMU once per test session into a temporary folder; name -> .fmu path."""
    from ckc_fmu.fmubuild import build_all

    return build_all(tmp_path_factory.mktemp("fmus"))
