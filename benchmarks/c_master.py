"""The C-master anchor of ``bench_master.py``: a scenario's FMUs closed in the container FMU of
``fmu-manipulation-toolbox`` (FMUContainer: a C runtime inside the FMU that steps the nested
FMUs and moves values along the links), run by fmpy or by the C ``fmusim`` of
modelica/Reference-FMUs.

``python benchmarks/c_master.py build SCENARIO.toml OUT.fmu [--stop T]``: build the container;
``python benchmarks/c_master.py fmpy CONTAINER.fmu STOP OUT.csv``: one run in fmpy, results
written as CSV (what ``ckc-fmu run`` writes as results.csv), the end-to-end command that
``bench_master.py`` times.

Semantics (``-sequential``): at each internal step the container takes the FMUs in the order
given, and for each sets its inputs from the latest values, calls ``fmi2DoStep`` and reads its
outputs. Ordered as the components whose outputs depend on no input (path, plant) first and
the direct-feedthrough ones (the controller) last, in the master's Gauss-Seidel order, this is
the master's Gauss-Seidel: the plant steps from t with the force the controller sampled at t
from the path and plant values of t (read after the controller's step to t, when it samples
again with the new inputs). ``bench_master.py`` prints the largest difference of the gripper
path against our run, so that the two timed runs are seen to be one computation.
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

def container_order(scenario) -> list[str]:
    """The components in the container's sequential order: those whose outputs depend on no
    input first (scenario order), then the direct-feedthrough ones in the master's plan order."""
    from ckc_fmu.cosim.master import plan_order

    late = plan_order(scenario)
    early = [c.name for c in scenario.components if c.name not in late]
    return early + late


def port_name(instance: str, variable: str) -> str:
    """The container's output port of ``instance.variable`` (``instance_variable``: the
    container names the local variable of each link ``instance.variable`` itself)."""
    return f"{instance}_{variable}"


def _start_text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def build_container(scenario, out: Path) -> Path:
    """The scenario's FMUs in one FMUContainer (sequential, the scenario's step) at ``out``."""
    from fmu_manipulation_toolbox.assembly import AssemblyNode

    out = Path(out).resolve()
    ex = scenario.experiment
    if ex.algorithm != "gauss-seidel":
        raise SystemExit(f"the C-master anchor is sequential (Gauss-Seidel); the scenario has {ex.algorithm}")
    with tempfile.TemporaryDirectory(prefix="ckc_fmucontainer_") as tmp:
        tmp = Path(tmp)
        files = {}
        for c in scenario.components:
            files[c.name] = f"{c.name}.fmu"          # the instance name is the file's stem
            shutil.copyfile(c.fmu, tmp / files[c.name])
        node = AssemblyNode(out.stem + ".fmu", step_size=ex.step, sequential=True, auto_link=False,
                            auto_input=False, auto_output=False)
        for name in container_order(scenario):
            node.add_fmu(files[name])
        for conn in scenario.connections:
            (src, sv), (dst, dv) = conn.source, conn.target
            node.add_link(files[src], sv, files[dst], dv)
        for c in scenario.components:
            for p, value in dict(c.parameters).items():
                node.add_start_value(files[c.name], p, _start_text(value))
            for v, info in c.variables.items():
                if info.causality == "output":
                    node.add_output(files[c.name], v, port_name(c.name, v))
        node.make_fmu(tmp)
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(tmp / (out.stem + ".fmu")), out)
    return out


def run_fmpy(container: Path, stop: float, out_csv: Path, step: float = 1e-3) -> None:
    """One run of the container in fmpy, every output at every step written as CSV."""
    from fmpy import simulate_fmu
    from fmpy.util import write_csv

    result = simulate_fmu(str(container), stop_time=stop, step_size=step, output_interval=step,
                          fmi_type="CoSimulation")
    write_csv(str(out_csv), result)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    b = sub.add_parser("build", help="build the container FMU of a scenario")
    b.add_argument("scenario")
    b.add_argument("out")
    b.add_argument("--stop", type=float, default=None)
    r = sub.add_parser("fmpy", help="run a container in fmpy and write its results as CSV")
    r.add_argument("container")
    r.add_argument("stop", type=float)
    r.add_argument("out_csv")
    r.add_argument("--step", type=float, default=1e-3)
    a = ap.parse_args(argv)
    if a.what == "build":
        from ckc_fmu.cosim import scenario
        from ckc_fmu.export.build.versions import resolve_model

        s = scenario.load(a.scenario, scenario.Overrides(stop=a.stop), resolve_model=resolve_model)
        print(build_container(s, Path(a.out)))
    else:
        run_fmpy(Path(a.container), a.stop, Path(a.out_csv), a.step)
    return 0


if __name__ == "__main__":
    sys.exit(main())
