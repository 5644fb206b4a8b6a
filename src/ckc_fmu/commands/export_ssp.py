"""``ckc-fmu export-ssp SCENARIO -o FILE.ssp [--standalone]``: a scenario as an SSP 1.0 archive.

The archive holds SystemStructure.ssd (components, typed connectors with units,
connections, units, default experiment), the built FMUs and one parameter set (.ssv) per
component; it validates against the SSP 1.0 schema. ``ckc-fmu run FILE.ssp`` runs it again
here; libcosim, FMPy's SSP support and other SSP tools read it (see docs/export.md).
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from .common import add_scenario_overrides, load_scenario, output_file, scenario_overrides


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("export-ssp", help="export a scenario as an SSP archive (system structure + FMUs + parameters)",
                        description="Write the scenario (with the same overrides as 'ckc-fmu run') as an SSP 1.0 "
                                    "archive: SystemStructure.ssd, the built FMUs under resources/ (built first "
                                    "if missing) and a parameter set per component. See docs/export.md.")
    add_scenario_overrides(ap)
    ap.add_argument("-o", "--output", metavar="FILE.ssp", required=True, type=Path, help="the archive to write")
    ap.add_argument("--standalone", action="store_true",
                    help="put the standalone forms of the FMUs into the archive (each carries its own Python "
                         "runtime, see 'ckc-fmu build --standalone'): SSP tools then run it on a Linux machine "
                         "without Python")
    ap.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..core.errors import InputError
    from ..export.ssp.schema import is_ssp
    from ..export.ssp.write import export_ssp

    if not is_ssp(args.output):
        raise InputError(f"-o {args.output}: expected a file name ending in .ssp")
    if is_ssp(args.scenario):
        raise InputError(f"{args.scenario}: already an SSP archive; expected a scenario file (TOML)")
    scenario = load_scenario(args.scenario, scenario_overrides(args))
    with tempfile.TemporaryDirectory(prefix="ckc_export_") as tmp:
        if args.standalone:
            from ..export.standalone import standalone_scenario

            scenario = standalone_scenario(scenario, Path(tmp))
        path = export_ssp(scenario, output_file(args.output, "-o"))
    n = len(scenario.components)
    print(f"wrote {path}: system {scenario.name!r}, {n} component{'s' if n != 1 else ''}, "
          f"{len(scenario.connections)} connections, step {scenario.experiment.step:g} s, "
          f"{scenario.experiment.start:g} .. {scenario.experiment.stop:g} s")
    return 0
