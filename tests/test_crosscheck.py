"""``ckc-fmu export-crosscheck``: the fmi-cross-check layout, checked by fmpy's own validator."""
import os

import numpy as np
import pytest
from fmpy.cross_check.validate_vendor_repo import validate_repo, validate_test_fmu
from fmpy.util import read_csv

from conftest import ROOT

pytest.importorskip("pythonfmu3")


@pytest.fixture(scope="module")
def vendor(tmp_path_factory):
    """The layout of the 1 s line study and that run's results.csv."""
    from conftest import run_cli

    build = tmp_path_factory.mktemp("build")
    root = tmp_path_factory.mktemp("xc")
    saved = os.environ.get("CKC_FMU_BUILD_DIR")
    os.environ["CKC_FMU_BUILD_DIR"] = str(build)
    try:
        r = run_cli("export-crosscheck", str(root), "--stop", "1")
        assert r.returncode == 0, r.stderr
        run = run_cli("run", str(ROOT / "scenarios" / "line.toml"), "--stop", "1", "--out", str(root.parent / "run"),
                      "--no-plots", "--quiet")
        assert run.returncode == 0, run.stderr
    finally:
        if saved is None:
            os.environ.pop("CKC_FMU_BUILD_DIR")
        else:
            os.environ["CKC_FMU_BUILD_DIR"] = saved
    return root, read_csv(str(root.parent / "run" / "results.csv"))


def _folders(root):
    return sorted(p for p in (root / "fmus").glob("*/*/*/ckc-fmu/*/*") if p.is_dir())


def test_layout_passes_fmpys_vendor_repo_validation(vendor):
    root, _ = vendor
    fmu_count, result_count, problems = validate_repo(str(root))
    assert problems == [] and fmu_count == 7 and result_count == 0
    # validate_repo skips FMI 3.0 folders: check every folder with its per-FMU validation too
    folders = _folders(root)
    got = {tuple(p.relative_to(root / "fmus").parts[:2]) + (p.name,) for p in folders}
    assert got == {("2.0", "cs", m) for m in ("CkcPlant", "CartesianPD", "PathGenerator")} | \
        {("3.0", "cs", m) for m in ("CkcPlant", "CartesianPD", "PathGenerator")} | {("3.0", "me", "CkcPlantME")}
    for folder in folders:
        assert validate_test_fmu(str(folder)) == [], folder
        assert (folder / "ReadMe.md").is_file() and (folder / f"{folder.name}_ref.opt").is_file()
        library = {"2.0": "pythonfmu", "3.0": "pythonfmu3"}[folder.relative_to(root / "fmus").parts[0]]
        assert f"({library}) on " in (folder / "ReadMe.md").read_text()  # the library that built it


def test_inputs_are_the_line_studys_signals_and_references_agree(vendor):
    root, run = vendor
    v2 = root / "fmus" / "2.0" / "cs" / "linux64" / "ckc-fmu"
    v2 = next(v2.iterdir())
    inputs = read_csv(str(v2 / "CkcPlant" / "CkcPlant_in.csv"))
    rows = np.searchsorted(run["time"], inputs["time"])
    assert np.allclose(run["time"][rows], inputs["time"], rtol=0, atol=1e-12)
    assert np.allclose(inputs["F1"], run["controller.F1"][rows], rtol=1e-11, atol=1e-12)
    # the path generator depends on no input: standalone it repeats the closed-loop run
    path = read_csv(str(v2 / "PathGenerator" / "PathGenerator_ref.csv"))
    rows = np.searchsorted(run["time"], path["time"])
    assert np.allclose(path["x_d"], run["path.x_d"][rows], rtol=1e-11, atol=1e-14)
    # FMI 3.0 and FMI 2.0 builds give the same references
    v3 = next((root / "fmus" / "3.0" / "cs" / "x86_64-linux" / "ckc-fmu").iterdir())
    for m in ("CkcPlant", "CartesianPD", "PathGenerator"):
        assert (v3 / m / f"{m}_ref.csv").read_bytes() == (v2 / m / f"{m}_ref.csv").read_bytes(), m
    # the model-exchange plant under CVode follows the co-simulation plant under the same inputs,
    # within O(step): fmpy holds the interpolated inputs over each 1 ms interval at a different
    # point for the two kinds (0.35 mm after 1 s at 1 ms, 0.06 mm at 0.1 ms; with constant
    # forces they agree to the solver tolerance, test_fmi3_build)
    me = read_csv(str(root / "fmus" / "3.0" / "me" / "x86_64-linux" / "ckc-fmu" / v3.name / "CkcPlantME" /
                      "CkcPlantME_ref.csv"))
    cs = read_csv(str(v3 / "CkcPlant" / "CkcPlant_ref.csv"))
    assert np.max(np.abs(me["l1"] - cs["l1"])) < 1e-3
