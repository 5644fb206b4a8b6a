"""ckc-fmu: FMI co-simulation of a two-DOF closed-kinematic-chain manipulator.

Layers, imports running one way (each only imports those above it in this list):

* :mod:`ckc_fmu.core`      the pure core, vendored into every FMU (model, control law,
                           paths, interface tables, roles) -- the report's Fig. 2 blocks
* :mod:`ckc_fmu.hardware`  the robot I/O link (protocol, client, server, emulator)
* :mod:`ckc_fmu.cosim`     scenarios, FMU slaves, the master algorithm
* :mod:`ckc_fmu.analysis`  linearization, design, metrics, plots, reference simulation
* :mod:`ckc_fmu.export`    FMU build, native shim, SSP, container FMU
* :mod:`ckc_fmu.sweep`     many runs of a scenario on Dask (parameter sweeps, Monte Carlo)
* :mod:`ckc_fmu.commands`  the ``ckc-fmu`` verbs (:mod:`ckc_fmu.cli` dispatches)
"""
__version__ = "0.1.0"
