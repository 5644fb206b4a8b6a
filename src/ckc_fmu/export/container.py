"""The whole controlled robot as one co-simulation FMU: a scenario's FMUs in fmpy's container FMU.

:func:`export_container` packs the scenario's FMUs into one FMI 2.0 co-simulation FMU with
fmpy's container (``fmpy.container_fmu``, a prebuilt native binary that instantiates the
nested FMUs from its resources and moves values along the scenario's connections), so a
tool that takes a single FMU can run the closed loop.

The container's interface: ``time`` (value reference 0, the container's convention); every
parameter of every component as ``<instance>.<parameter>`` with the scenario's value (or
the FMU's default) as start value; every unconnected input as ``<instance>.<input>``; every
output as ``<instance>.<output>``. Units and descriptions are the components'.

Semantics. The container steps every nested FMU over one internal step (the scenario's
communication step) and then transfers the connections in the order it was given; this
module orders them so that the transfer reproduces the scenario's master algorithm:
outputs that depend on no input first for Gauss-Seidel (a direct-feedthrough component
then computes its outputs from inputs of the same instant), feedthrough outputs first
for Jacobi. One difference remains: the container transfers values in Initialization Mode
but not again after fmi2ExitInitializationMode, so during the first step a component sees
the values its sources gave in Initialization Mode. With this project's FMUs that is exact
for the plant and path outputs (they are computed in Initialization Mode) and a zero force
from the controller (its law samples first at t0 after initialization): identical to the
master whenever the force at t0 is zero (the report's law at rest on the path), otherwise
a one-step force error (see docs/export.md for the measured effect).

Workarounds for fmpy 0.3.32's container builder: connection types are given in the
container's own type names (Float64, Int32), ``time`` is the first variable and has no
mapping, InitialUnknowns are written, and the stray ``Container.zip`` the builder leaves
inside the archive is removed.
"""
from __future__ import annotations

import tempfile
import uuid
import zipfile
from pathlib import Path
from typing import Optional, Union

from .. import __version__
from ..core.errors import RunError
from ..core.fmitypes import FMI3_ELEMENT
from .archive import validated_replace, xml_value


def _start_text(v, value) -> Optional[str]:
    return v.start if value is None else xml_value(v.type, value)


def export_container(scenario, out: Union[str, Path], model_name: Optional[str] = None) -> Path:
    """Write the scenario's system as one FMI 2.0 co-simulation FMU at out; returns the path.

    RunError if the validation of the result (fmpy's and the house checks of ``ckc-fmu
    validate``: a unit on every Real, ``time`` included, a model version) reports a problem.
    """
    import attrs
    from fmpy import read_model_description
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Configuration, Connection
    from fmpy.model_description import (BaseUnit, CoSimulation, DefaultExperiment, ModelDescription,
                                        ModelVariable, Unit, Unknown)

    from ..cosim.master import plan_order
    from .build.validation import validate_fmu

    out = Path(out)
    ex = scenario.experiment
    mds = {c.name: read_model_description(str(c.fmu)) for c in scenario.components}
    comps = {c.name: Component(name=c.name, filename=Path(c.fmu), modelDescription=mds[c.name])
             for c in scenario.components}
    stems = [Path(c.fmu).stem for c in scenario.components]
    if len(set(stems)) != len(stems):
        raise RunError("the container FMU needs one FMU file (by name) per component: "
                       + ", ".join(sorted({s for s in stems if stems.count(s) > 1})) + " used twice")
    mvar = {c.name: {v.name: v for v in mds[c.name].modelVariables} for c in scenario.components}

    def typed(v):
        return attrs.evolve(v, type=FMI3_ELEMENT.get(v.type, v.type))

    # connections in the transfer order of the scenario's algorithm
    order = plan_order(scenario)

    def feedthrough_rank(conn) -> int:
        inst, var = conn.source
        info = scenario.component(inst).variables[var]
        if info.depends == ():
            return 0
        return 1 + (order.index(inst) if inst in order else len(order))

    conns = sorted(scenario.connections, key=feedthrough_rank)
    if ex.algorithm == "jacobi":
        conns = sorted(scenario.connections, key=lambda c: 0 if feedthrough_rank(c) else 1)
    connections = [Connection(comps[c.source[0]], [typed(mvar[c.source[0]][c.source[1]])],
                              comps[c.target[0]], [typed(mvar[c.target[0]][c.target[1]])]) for c in conns]

    # the container's variables
    time = ModelVariable(name="time", type="Real", causality="independent", variability="continuous",
                         unit="s", description="simulation time [s]")
    variables = [time]
    mappings = {}
    connected = {c.target for c in scenario.connections}
    outputs = []
    inputs_of = {}
    for c in scenario.components:
        given = dict(c.parameters)
        for v in mds[c.name].modelVariables:
            name = f"{c.name}.{v.name}"
            if v.causality == "parameter" or (v.causality == "input" and (c.name, v.name) not in connected):
                cv = ModelVariable(name=name, type=v.type, causality=v.causality,
                                   variability=v.variability or ("fixed" if v.causality == "parameter" else
                                                                 "continuous"),
                                   initial="exact" if v.causality == "parameter" else None,
                                   start=_start_text(v, given.get(v.name)), unit=v.unit,
                                   description=v.description, declaredType=v.declaredType)
                if v.causality == "input":
                    inputs_of[(c.name, v.name)] = cv
            elif v.causality == "output":
                cv = ModelVariable(name=name, type=v.type, causality="output",
                                   variability=v.variability or "continuous", initial="calculated",
                                   unit=v.unit, description=v.description, declaredType=v.declaredType)
                outputs.append((c.name, v.name, cv))
            else:
                continue
            variables.append(cv)
            mappings[cv] = [(comps[c.name], v)]

    units = {}
    for md in mds.values():
        for u in md.unitDefinitions:
            units.setdefault(u.name, u)
    units.setdefault("s", Unit(name="s", baseUnit=BaseUnit(s=1)))  # time's, if no component has it
    used = sorted({v.unit for v in variables if v.unit})
    md = ModelDescription(
        fmiVersion="2.0", modelName=model_name or f"{scenario.name}_system", version=__version__,
        instantiationToken="{" + str(uuid.uuid4()) + "}",
        description=f"the '{scenario.name}' scenario's system as one FMU (fmpy container of "
                    f"{', '.join(c.name for c in scenario.components)})",
        generationTool="ckc-fmu export-fmu (fmpy container FMU)",
        coSimulation=CoSimulation(modelIdentifier="container_fmu", fixedInternalStepSize=ex.step,
                                  canHandleVariableCommunicationStepSize=True, needsExecutionTool=True),
        defaultExperiment=DefaultExperiment(startTime=repr(ex.start), stopTime=repr(ex.stop), stepSize=repr(ex.step)),
        unitDefinitions=[units[u] for u in used if u in units],
        modelVariables=variables)
    index = {id(v): i + 1 for i, v in enumerate(variables)}
    for inst, var, cv in outputs:
        depends = scenario.component(inst).variables[var].depends
        deps = [inputs_of[(inst, d)] for d in (depends or ()) if (inst, d) in inputs_of]
        md.outputs.append(Unknown(index=index[id(cv)], variable=cv, dependencies=deps))
        md.initialUnknowns.append(Unknown(index=index[id(cv)], variable=cv, dependencies=deps))
    config = Configuration(parallelDoStep=False, modelDescription=md, components=list(comps.values()),
                           connections=connections, variableMappings=mappings)

    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ckc_container_") as tmp:
        build = Path(tmp) / "unzipped"
        build.mkdir()
        raw = Path(tmp) / "raw.fmu"
        create_container_fmu(config, build, raw)
        with validated_replace(out, validate_fmu, "the container FMU is not valid") as partial, \
                zipfile.ZipFile(raw) as zin, zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                if item.filename == "Container.zip":  # fmpy zips its own output folder into itself
                    continue
                zout.writestr(item, zin.read(item.filename))
    return out
