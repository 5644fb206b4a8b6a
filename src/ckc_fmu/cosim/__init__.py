"""The co-simulation: scenarios as validated data, FMU slaves on fmpy, the master algorithm.

* :mod:`.scenario`   scenario files parsed into frozen dataclasses before any FMU loads (a package:
  model, model-description read, shared checker, TOML parsers, overrides, checks, loading)
* :mod:`.fmi`        the FMU instances the master steps: the ``Slave`` protocol, one runtime
  module per FMI version (``v2``, ``v3``) over a shared base, ``make_slave`` by version
* :mod:`.master`     the fixed-step Gauss-Seidel / Jacobi master (plan, loop, pacing, guard, result)
* :mod:`.fmucache`   FMU extractions shared between runs
* :mod:`.interrupt`  SIGINT / SIGTERM stop a run at its next communication point
* :mod:`.results`    run folders written as a whole, results.csv
"""
