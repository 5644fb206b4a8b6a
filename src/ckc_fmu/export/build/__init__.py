"""The FMU builds: every interface table as an FMU of each FMI version, self-contained, with its
model description completed from the table, kept while its inputs do not change.

* :mod:`.versions`     the table of builders by FMI version (``BUILDERS``), the ``--fmi``
                       choice of the commands, ``resolve_model`` for scenarios
* :mod:`.builder`      one version's build as data (``Builder``) and the steps all share
* :mod:`.v2`, :mod:`.v3`  FMI 2.0 (pythonfmu) and FMI 3.0 (pythonfmu3): the library's build
                       and the model description completed in that version's terms
* :mod:`.description`  the model-description parts both versions write alike
* :mod:`.staging`      the files an FMU carries (vendored core, glue) and their staged copy
* :mod:`.inputs`       the one list of a build's inputs, and the record it leaves in the FMU
* :mod:`.stamp`        the hash of the inputs and the stat stamp that decides rebuilds
* :mod:`.folder`       where FMUs are built, and the build lock
* :mod:`.validation`   fmpy's validation plus the checks against the tables
* :mod:`.docs`         the port tables of docs/fmus.md, generated from the tables

Adding FMI version N is one builder module and one entry in ``versions.BUILDERS``.
"""
