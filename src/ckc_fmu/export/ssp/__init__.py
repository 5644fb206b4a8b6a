"""SSP 1.0 archives: a scenario exported as a System Structure Package, and an SSP read back
into a :class:`~ckc_fmu.cosim.scenario.Scenario` that this project's master runs.

==============  ============================================================================
module          holds
==============  ============================================================================
:mod:`.schema`  what both directions share: namespaces, member and annotation names,
                ``PARAMETER_SET``, ``SspWarning``, ``validate_ssp`` (SSP 1.0 schema), ``is_ssp``
:mod:`.write`   ``export_ssp``: the scenario as an archive
:mod:`.read`    ``load_ssp`` / ``read_scenario_data``: an archive (ours or another tool's) as a
                scenario; ``extract`` into a content-keyed cache
==============  ============================================================================

Archive layout written by :func:`.write.export_ssp`::

    SystemStructure.ssd          the system: components, connectors (type, unit), connections,
                                 units, default experiment
    resources/<Model>.fmu        the built FMUs (one file per distinct FMU)
    resources/<instance>.ssv     the component's values of the scenario, as an ssv:ParameterSet
                                 named PARAMETER_SET ("scenario") in every file

The default experiment carries two annotations: libcosim's (``com.opensimulationplatform``:
a fixed-step algorithm with the communication step) and this project's
(``org.ckc-fmu.scenario`` at the end of the SSD: step, algorithm, output interval, what is
recorded, metrics roles, guard), so that ``ckc-fmu run FILE.ssp`` reproduces the scenario's
run exactly. Tools that do not know the annotations ignore them (SSP 1.0, section 2.2.6).

Every component's parameter set carries the one name :data:`.schema.PARAMETER_SET`, so one name
selects every value of the scenario: tools that gather the sets of all components by name
and apply one named set (Ecos: ``--parameterSet scenario``) apply all of them, and tools
that apply each component's first set (libcosim's default configuration, this project's
import) apply the same values.
"""
