"""Build the three "FMI floor" FMUs: the standard ports with trivial maths.

They measure what the master plus FMI plus pythonfmu cost per step when the models do
(almost) nothing, the floor that ``bench_master.py`` compares the real FMUs against.
pythonfmu writes no output dependencies; this script adds them to the model description
(controller outputs depend on all its inputs, plant and path outputs on none), as the
project's own build does for the real FMUs, so that the master orders them the same way.

    python benchmarks/floor/build_floor.py [OUT_DIR]
"""
from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

HERE = Path(__file__).resolve().parent
#: FMU model name -> (script, do the outputs depend on the inputs?)
FLOOR = {"FloorPath": ("floor_path.py", False), "FloorController": ("floor_controller.py", True),
         "FloorPlant": ("floor_plant.py", False)}


def _patch_dependencies(fmu: Path, feedthrough: bool) -> None:
    with zipfile.ZipFile(fmu) as z:
        items = {n: z.read(n) for n in z.namelist()}
    root = ET.fromstring(items["modelDescription.xml"])
    variables = root.find("ModelVariables").findall("ScalarVariable")
    inputs = " ".join(str(i + 1) for i, v in enumerate(variables) if v.get("causality") == "input")
    for u in root.find("ModelStructure").find("Outputs").findall("Unknown"):
        u.set("dependencies", inputs if feedthrough else "")
        if feedthrough and inputs:
            u.set("dependenciesKind", " ".join("dependent" for _ in inputs.split()))
    items["modelDescription.xml"] = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        for n, data in items.items():
            z.writestr(n, data)


def build_floor(out_dir: Path | None = None, force: bool = False) -> dict[str, Path]:
    """Build (if missing) the floor FMUs into out_dir; return model name -> .fmu path."""
    out = Path(out_dir) if out_dir else HERE / "build"
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, (script, feedthrough) in FLOOR.items():
        fmu = out / f"{name}.fmu"
        if force or not fmu.exists() or fmu.stat().st_mtime < (HERE / script).stat().st_mtime:
            subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(HERE / script), "-d", str(out)],
                           check=True, capture_output=True)
            _patch_dependencies(fmu, feedthrough)
        paths[name] = fmu
    return paths


if __name__ == "__main__":
    for name, path in build_floor(Path(sys.argv[1]) if len(sys.argv) > 1 else None, force=True).items():
        print(f"{name}: {path}")
