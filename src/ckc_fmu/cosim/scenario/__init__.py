"""Scenario files: a co-simulation as data, parsed and fully validated before any FMU loads.

A scenario (TOML, format documented in ``scenarios/README.md``) names the experiment
(start, stop, communication step, algorithm, output interval), the components (instance
name -> FMU and parameter values), the connections (input <- output), what to record,
the metrics' roles and a divergence guard. It becomes a frozen :class:`Scenario` in two
steps, whichever format it was written in:

1. a format's parser turns the file into a :class:`ScenarioSpec`, each value of its type
   but not yet checked against anything: :func:`parse_tables` for TOML (one parser per
   table: :func:`parse_experiment`, :func:`parse_components`, :func:`parse_connections`,
   :func:`parse_record`, :func:`parse_metrics`, :func:`parse_guard`), and
   ``ckc_fmu.export.ssp.read.read_scenario_data`` for SSP archives;
2. :func:`build_scenario`, the one constructor, applies the command line's
   :class:`Overrides` (:func:`apply_overrides`, the one place they apply), checks the
   values, resolves each component's FMU and checks every reference and parameter value
   against the model descriptions.

Every problem is an :class:`~ckc_fmu.core.errors.InputError` whose message names the file,
the key and what was expected. Variables are checked against each FMU's
``modelDescription.xml`` (``fmpy.read_model_description`` reads the XML only; no FMU binary
is loaded). A component given by model name (``fmu = "CkcPlant"``) needs a
``resolve_model(name, where) -> Path`` from the caller (the commands pass one that builds
missing FMUs); this layer builds nothing.

Times are in seconds, lengths in the guard in millimetres (converted to metres here, once).

The modules, in the order a scenario passes through them (each imports only those above it):

* :mod:`.model`        the frozen dataclasses: the scenario as written (:class:`ScenarioSpec`),
  as validated (:class:`Scenario`), and a model description's variables (:class:`VariableInfo`)
* :mod:`.description`  :func:`describe_fmu`, an FMU's model description read (and cached)
* :mod:`.checker`      :class:`Checker`, the ``file: key: problem; expected ...`` messages and
  type checks that the parsers, the checks and the sweep files share
* :mod:`.parse`        the TOML parsers, one per table
* :mod:`.overrides`    the command line's :class:`Overrides` and :func:`apply_overrides`
* :mod:`.checks`       ranges, references and parameter values against the model descriptions
* :mod:`.loading`      :func:`build_scenario`, :func:`load`, :func:`from_dict`, :func:`find_scenario`

This package re-exports their public names: import them from ``ckc_fmu.cosim.scenario``.
"""
from .checker import Checker, split_ref
from .checks import check_experiment, check_name, check_value, did_you_mean, settable_names
from .description import FMI_VERSIONS, Describe, describe_fmu
from .loading import ResolveModel, build_scenario, find_scenario, from_dict, load
from .model import (ALGORITHMS, Component, ComponentSpec, Connection, Experiment, Guard, MetricsRoles,
                    ModelDescription, RolesSpec, Scenario, ScenarioSpec, Value, VariableInfo, parse_start,
                    with_experiment)
from .overrides import Overrides, apply_overrides, parse_value
from .parse import (parse_components, parse_connections, parse_experiment, parse_guard, parse_metrics,
                    parse_record, parse_tables)

__all__ = [
    "ALGORITHMS", "FMI_VERSIONS", "Checker", "Component", "ComponentSpec", "Connection", "Describe", "Experiment",
    "Guard", "MetricsRoles", "ModelDescription", "Overrides", "ResolveModel", "RolesSpec", "Scenario",
    "ScenarioSpec", "Value", "VariableInfo", "apply_overrides", "build_scenario", "check_experiment",
    "check_name", "check_value", "describe_fmu", "did_you_mean", "find_scenario", "from_dict", "load",
    "parse_components", "parse_connections", "parse_experiment", "parse_guard", "parse_metrics",
    "parse_record", "parse_start", "parse_tables", "parse_value", "settable_names", "split_ref",
    "with_experiment",
]
