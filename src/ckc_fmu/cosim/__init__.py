"""The co-simulation: scenarios as validated data, FMU slaves on fmpy, the master algorithm.

* :mod:`.scenario`  scenario files parsed into frozen dataclasses before any FMU loads (a package:
  model, model-description read, shared checker, TOML parsers, overrides, checks, loading)
* :mod:`.slave`     one FMU instance behind fmpy's FMI 2 co-simulation API
* :mod:`.master`    the fixed-step Gauss-Seidel / Jacobi master
"""
