"""Analysis on top of the core: linearization and design, metrics, plots, and the
monolithic scipy reference simulation used to verify the master.

* :mod:`.linearize`  A, B, C of the linearized plant (eqs. 12-18)
* :mod:`.design`     pole placement and sampled-loop analysis
* :mod:`.models`     the core objects and result columns of a scenario's roles
* :mod:`.metrics`    the report's tracking metrics from a run
* :mod:`.plots`      the run's figures
* :mod:`.reference`  a monolithic simulation of a scenario, independent of FMI
* :mod:`.rundir`     a run folder read back (results.csv, metrics.json, the run's robot and path)
* :mod:`.animate`    the mechanism moving (GIF, MP4)
* :mod:`.compare`    several runs of one path side by side
* :mod:`.report`     ``ckc-fmu reproduce``: the report's numbers beside ours
* :mod:`.view`       the interactive run page in the browser (``ckc-fmu view``, ``run --live``)
"""
