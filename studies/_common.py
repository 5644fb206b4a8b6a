"""Shared helpers of the study scripts: run a scenario through the master, write tables.

Every run goes through the command line exactly as a user runs it
(``python -m ckc_fmu run SCENARIO --set ... --out DIR --quiet``), so the studies exercise
the FMUs and the master, not a shortcut. Results land in ``results/studies/<study>/``
(git-ignored build output).
"""
from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path
from typing import Optional, Sequence

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def run(scenario: Path, out: Path, sets: Sequence[str] = (), extra: Sequence[str] = (),
        plots: bool = False) -> dict:
    """Run one scenario; returns metrics.json as a dict plus 'returncode' and 'stderr'."""
    cmd = [sys.executable, "-m", "ckc_fmu", "run", str(scenario), "--out", str(out), "--quiet"]
    for s in sets:
        cmd += ["--set", s]
    cmd += list(extra)
    if not plots:
        cmd.append("--no-plots")
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    path = out / "metrics.json"
    info = json.loads(path.read_text()) if path.is_file() else {}
    info["returncode"] = r.returncode
    info["stderr"] = r.stderr.strip()
    if r.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(cmd)} failed with status {r.returncode}: {r.stderr.strip()}")
    return info


def read_csv(path: Path) -> dict[str, list[float]]:
    """results.csv -> column name -> values."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    head, data = rows[0], rows[1:]
    return {h: [float(r[i]) for r in data] for i, h in enumerate(head)}


def write_tables(out: Path, name: str, header: Sequence[str], rows: Sequence[Sequence[object]],
                 notes: Optional[str] = None) -> tuple[Path, Path]:
    """Write <name>.csv and <name>.md (a markdown table, notes below it)."""
    out.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out / f"{name}.csv", out / f"{name}.md"
    with open(csv_path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)

    def cell(v: object) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in rows]
    if notes:
        lines += ["", notes]
    md_path.write_text("\n".join(lines) + "\n")
    return csv_path, md_path


def out_dir(study: str, argv: Sequence[str], doc: str) -> Path:
    """Parse the study's command line (``--out DIR``, ``--help`` printing doc's first paragraph);
    the output folder, default results/studies/<study>."""
    ap = argparse.ArgumentParser(prog=f"python studies/{study}.py", description=doc.split("\n\n")[0])
    ap.add_argument("--out", type=Path, metavar="DIR", default=ROOT / "results" / "studies" / study,
                    help=f"output folder (default results/studies/{study})")
    return ap.parse_args(list(argv)).out.resolve()


def load(scenario: Path):
    """The validated scenario (its [metrics] name the instances that play path, controller and
    plant); model names resolve to the FMUs in the default build folder, built if missing."""
    from ckc_fmu.cosim.scenario import load as load_scenario
    from ckc_fmu.export.build.v2 import BUILDER

    return load_scenario(scenario, resolve_model=lambda name, where: BUILDER.build_all(names=[name])[name])
