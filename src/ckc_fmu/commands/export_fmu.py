"""``ckc-fmu export-fmu SCENARIO -o SYSTEM.fmu [--standalone]``: the scenario's whole system as one FMU.

The scenario's FMUs go into fmpy's container FMU (one FMI 2.0 co-simulation FMU that runs
the nested FMUs along the scenario's connections), for tools that take a single FMU. See
ckc_fmu.export.container and docs/export.md for its interface and timing semantics. With
``--standalone`` the nested FMUs are their standalone forms (ckc_fmu.export.standalone).
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from .common import add_scenario_overrides, load_scenario, output_file, scenario_overrides


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("export-fmu", help="export a scenario's whole system (e.g. the controlled robot) as one FMU",
                        description="Pack the scenario's FMUs (built first if missing) into one FMI 2.0 "
                                    "co-simulation FMU (fmpy's container FMU) whose parameters are the "
                                    "components' parameters with the scenario's values, whose outputs are every "
                                    "component output (<instance>.<variable>), and whose internal step is the "
                                    "scenario's communication step. See docs/export.md.")
    add_scenario_overrides(ap, step_help="internal communication step [s] (overrides the file)",
                           stop_help="default stop time [s] (overrides the file)")
    ap.add_argument("-o", "--output", metavar="FILE.fmu", required=True, type=Path, help="the FMU to write")
    ap.add_argument("--name", help="modelName of the FMU (default: <scenario>_system)")
    ap.add_argument("--standalone", action="store_true",
                    help="pack the standalone forms of the FMUs (each carries its own Python runtime, see "
                         "'ckc-fmu build --standalone'): the system FMU then runs on a Linux machine without Python")
    ap.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..export.container import export_container
    from ..core.errors import InputError

    if not str(args.output).lower().endswith(".fmu"):
        raise InputError(f"-o {args.output}: expected a file name ending in .fmu")
    scenario = load_scenario(args.scenario, scenario_overrides(args))
    with tempfile.TemporaryDirectory(prefix="ckc_export_") as tmp:
        if args.standalone:
            from ..export.standalone import standalone_scenario

            scenario = standalone_scenario(scenario, Path(tmp))
        path = export_container(scenario, output_file(args.output, "-o"), args.name)
    print(f"wrote {path}: {len(scenario.components)} {'standalone ' if args.standalone else ''}FMUs of "
          f"{scenario.name!r} in one co-simulation FMU (internal step {scenario.experiment.step:g} s, "
          f"{scenario.experiment.algorithm} transfer order)")
    return 0
