"""Standalone FMUs: each carries the CPython runtime its code needs, so it runs on a Linux
machine where no Python is installed.

A build made by ``ckc-fmu build`` (pythonfmu or pythonfmu3, with the native-host shim of
:mod:`ckc_fmu.export.nativehost`) is rewritten into its standalone form, one concept a module:

* :mod:`.imports`      which standard-library modules the FMU's code imports (two passes of
                       ``tracer.py``, run as a script by ``python -I -S``, never imported); the
                       build fails, naming the module, on anything outside the standard library
                       and the FMU's vendored package (numpy included)
* :mod:`.runtime`      the runtime's files beside the FMU's binary: stripped libpython, the zip
                       of compiled standard-library modules, the extension modules
* :mod:`.libraries`    the shared libraries those link (the ``ldd`` closure, bundled) and the
                       glibc / libstdc++ symbol versions the target needs
* :mod:`.licenses`     the licence texts of what is bundled
* :mod:`.shim`         the native-host shim compiled with ``CKC_STANDALONE``: in a host that is
                       not a Python process it starts the FMU's runtime isolated (``PyConfig``:
                       the FMU's runtime folder as home and module search path, no
                       ``PYTHONPATH``/``PYTHONHOME``, no user site, no site-packages, UTF-8 mode,
                       no bytecode written); a host running Python of the same version uses its
                       own interpreter, one running another version is refused at
                       instantiation (fmi2Fatal/fmi3Fatal naming both versions)
* :mod:`.record`       ``documentation/standalone.txt`` and ``resources/ckc_standalone.json``
* :mod:`.make`         the FMU rewrite (:func:`make_standalone`, kept when up to date) and
                       :func:`standalone_scenario` for the system exports
* :mod:`.interpreter`  the build interpreter's layout and :class:`StandaloneError`
"""
from .interpreter import StandaloneError
from .make import make_standalone, standalone_scenario
from .record import is_standalone, read_info

__all__ = ["StandaloneError", "is_standalone", "make_standalone", "read_info", "standalone_scenario"]
