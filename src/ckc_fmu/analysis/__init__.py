"""Analysis on top of the core: linearization and design, metrics, plots, and the
monolithic scipy reference simulation used to verify the master.

* :mod:`.linearize`  A, B, C of the linearized plant (eqs. 12-18)
* :mod:`.design`     pole placement and sampled-loop analysis
* :mod:`.models`     the core objects and result columns of a scenario's roles
* :mod:`.metrics`    the report's tracking metrics from a run
* :mod:`.plots`      the run's figures
* :mod:`.reference`  a monolithic simulation of a scenario, independent of FMI
"""
