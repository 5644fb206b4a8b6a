"""Everything that makes files for other tools: FMU builds, the native-host shim, standalone
FMUs, SSP archives and the closed-loop container FMU.

* :mod:`.build`       builds and validates the FMUs from the interface tables (one builder per FMI version)
* :mod:`.nativehost`  makes pythonfmu binaries loadable by non-Python FMI hosts
* :mod:`.standalone`  standalone FMUs: each carries the Python runtime its code needs
                      (``imports`` with its script ``tracer.py``, ``runtime``, ``libraries``,
                      ``licenses``, ``shim``, ``record``, ``make``)
* :mod:`.ssp`         SSP archives of a scenario: ``write`` (export), ``read`` (import),
                      ``schema`` (the names both share, the schema check)
* :mod:`.container`   the closed loop as one FMU
"""
