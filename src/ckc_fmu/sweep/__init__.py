"""Parameter sweeps and Monte Carlo studies: many co-simulations of one scenario on Dask.

* :mod:`.spec`     sweep files parsed and validated into a frozen :class:`~.spec.Sweep`
* :mod:`.worker`   one run on a Dask worker, on FMU instances kept between runs
* :mod:`.identity` what determines a row: the experiment, a digest per run, the definition
* :mod:`.table`    runs.csv (appended as runs finish) and runs.parquet
* :mod:`.execute`  the driver: validation, LocalCluster or an existing cluster, progress
* :mod:`.plots`    metric against a parameter, heat maps, scatter and histograms
* :mod:`.view`     a sweep folder's page in the browser (``ckc-fmu view SWEEP_DIR``)
"""
