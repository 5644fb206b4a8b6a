"""FMU instances for the master: fmpy's low-level FMI 2.0 co-simulation API, pre-bound.

A :class:`Slave` is what the master steps: the FMI life cycle calls (instantiate, setup
experiment, start values, initialization mode, terminate, free) and three hot calls
bound once to the raw C functions and the instance handle, so that the loop makes no
attribute look-ups, builds no arrays and gets the fmi2Status back as an int:

* ``get_real(vr_array, n, value_array) -> status``  (fmi2GetReal)
* ``set_real(vr_array, n, value_array) -> status``  (fmi2SetReal)
* ``do_step(t, h, no_set_prior) -> status``          (fmi2DoStep)

:class:`FmuSlave` implements it on ``fmpy.fmi2.FMU2Slave``; tests implement it with plain
Python stand-ins (no FMU). FMU log messages go to a :class:`LogSink` with the instance name.
"""
from __future__ import annotations

import os
import re
import sys
from functools import partial
from ctypes import byref, c_double, c_int, c_uint, c_char_p
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Sequence

from ..core.errors import INVALID_PARAMETER, RunError
from ..core.fmitypes import STATUS

#: the fmi2Status values (FMI 2.0, fmi2FunctionTypes.h)
fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending = range(6)


def status_name(status: int) -> str:
    return STATUS[status] if 0 <= status < len(STATUS) else f"status {status}"


def failed(status: int) -> bool:
    """A call that did not do its job: fmi2Discard or worse (fmi2OK and fmi2Warning succeed)."""
    return status > fmi2Warning


@dataclass
class LogSink:
    """Collects FMU log messages; prints those at or above ``level`` (an fmi2Status) to ``stream``
    as ``[instance] Status: message``. Keeps the latest messages per instance for error reports."""

    level: int = fmi2Warning
    stream: object = None
    keep: int = 20
    messages: list = field(default_factory=list)

    errors: int = 0

    def __call__(self, instance: str, status: int, category: str, message: str) -> None:
        self.messages.append((instance, status, category, message))
        if status >= fmi2Error:
            self.errors += 1
        if len(self.messages) > 10 * self.keep:
            del self.messages[: len(self.messages) - self.keep * 5]
        if status >= self.level and not (status >= fmi2Error and INVALID_PARAMETER in message):
            # (a refused parameter value is not echoed: the master reports it as bad input, one line)
            print(f"[{instance}] {status_name(status)}: {message}", file=self.stream or sys.stderr)

    def last(self, instance: str, min_status: int = fmi2Discard, n: int = 3) -> list[str]:
        """The latest n messages of ``instance`` with status >= min_status (oldest first)."""
        out = [m for (i, s, _c, m) in self.messages if i == instance and s >= min_status]
        return out[-n:]


#: instance name -> where its log messages go (see FmuSlave.instantiate)
_ROUTES: dict = {}
_LOGGER = None


def _route(env, instance_name, status, category, message) -> None:
    try:
        name = (instance_name or b"?").decode("utf-8", "replace")
        sink = _ROUTES.get(name)
        text = (message or b"").decode("utf-8", "replace")
        cat = (category or b"").decode("utf-8", "replace")
        if sink is not None:
            sink(name, int(status), cat, text)
        else:
            print(f"[{name}] {status_name(int(status))}: {text}", file=sys.stderr)
    except Exception:  # never let a Python error escape into C
        pass


def _logger():
    """The process-wide fmi2CallbackLogger (created once, kept alive)."""
    global _LOGGER
    if _LOGGER is None:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        _LOGGER = fmi2CallbackLoggerTYPE(_route)
    return _LOGGER


class Slave:
    """Interface of one component instance as the master drives it (see module docstring).

    Call order (FMI 2.0): instantiate -> setup_experiment -> set_start ... ->
    enter_initialization_mode -> (get_real / set_real) -> exit_initialization_mode ->
    {set_real, get_real, do_step} ... -> terminate -> free. ``get_real``, ``set_real`` and
    ``do_step`` may exist only once :meth:`instantiate` has returned (an FmuSlave binds them
    there): take them from the instance after it, never before. ``free`` is safe after a
    failure at any stage and idempotent.
    """

    name: str
    get_real: Callable[[object, int, object], int]
    set_real: Callable[[object, int, object], int]
    do_step: Callable[[float, float, int], int]

    def instantiate(self, log: LogSink) -> None: ...
    def setup_experiment(self, start: float, stop: float) -> None: ...
    def set_start(self, vr: int, type_: str, value) -> None: ...
    def enter_initialization_mode(self) -> None: ...
    def exit_initialization_mode(self) -> None: ...
    def terminate(self) -> None: ...
    def free(self) -> None: ...


class FmuSlave(Slave):
    """An FMI 2.0 co-simulation FMU instance through fmpy, loaded from the extraction cache
    (:mod:`.fmucache`; unzipped once per FMU file, not per run) or, with
    ``private_extraction``, from its own unzipped copy."""

    #: extract into this instance's own folder instead of the shared cache (:mod:`.fmucache`)
    private_extraction = False

    #: the C function that frees an instance (the FMI 3.0 subclass names its own)
    FREE = "fmi2FreeInstance"

    def __init__(self, name: str, fmu: Path, guid: str) -> None:
        self.name = name
        self.fmu = Path(fmu)
        self.guid = guid
        self._fmu = None
        self._unzipped: Optional[str] = None
        self._extraction = None
        self._instantiated = False
        self._callbacks = None

    def _extract(self) -> tuple[str, str]:
        """(unzip folder, model identifier): the shared cached extraction, or a private one."""
        if not self.private_extraction:
            from .fmucache import extraction

            try:
                self._extraction = extraction(self.fmu)
                return str(self._extraction.folder), self._extraction.model_identifier
            except OSError:  # no writable cache folder (a read-only home): extract privately
                pass
        from .fmucache import private_extraction

        self._unzipped, model_identifier = private_extraction(self.fmu)
        return self._unzipped, model_identifier

    @staticmethod
    def _refuse_truncated(folder: str) -> None:
        """OSError naming a truncated shared library of the extraction (it would crash the load)."""
        why = _check_libraries(folder)
        if why:
            raise OSError(why)

    def _load_failed(self, exc: Exception, folder: str) -> RunError:
        """The one-line error of a binary that cannot be loaded (missing, no shared library, ...)."""
        reason = " ".join(str(exc).replace(folder.rstrip("/") + "/", "").split())
        # fmpy: "Failed to load shared library P. P: why" / "Cannot find shared library P."
        reason = re.sub(r"^Failed to load shared library (\S+)\. \1: ", r"\1: ", reason)
        reason = re.sub(r"^Cannot find shared library (\S+)\.$", r"\1 is missing", reason)
        return RunError(f"{self.name}: cannot load the binary of {self.fmu}: {reason} (a failed load)")

    def _check(self, what: str, status: int) -> None:
        if failed(status):
            raise RunError(f"{self.name}: {what} returned {status_name(status)}")

    def instantiate(self, log: LogSink) -> None:
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackAllocateMemoryTYPE, \
            fmi2CallbackFreeMemoryTYPE
        from fmpy.fmi1 import calloc, free
        from fmpy.logging import addLoggerProxy

        folder, model_identifier = self._extract()
        name = self.name
        # fmpy's native logger proxy (it formats the variadic message) keeps ONE Python logger
        # for the whole process: every instance gets the same callback, which routes each
        # message by the instance name the FMU passes with it
        _ROUTES[name] = log
        cb = fmi2CallbackFunctions()
        cb.logger = _logger()
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        self._callbacks = cb  # keep the C structure alive as long as the instance
        try:
            self._refuse_truncated(folder)
            self._fmu = FMU2Slave(guid=self.guid, unzipDirectory=folder, modelIdentifier=model_identifier,
                                  instanceName=name)
        except Exception as exc:  # noqa: BLE001 - fmpy raises a bare Exception for a missing or bad binary
            raise self._load_failed(exc, folder) from None
        try:
            self._fmu.instantiate(callbacks=cb, loggingOn=True)
        except Exception as exc:
            msgs = log.last(name, fmi2OK)
            raise RunError(f"{name}: fmi2Instantiate failed ({exc})" + (f": {' / '.join(msgs)}" if msgs else ""))
        self._instantiated = True
        f, c = self._fmu._functions, self._fmu.component
        raw_get, raw_set, raw_step = f["fmi2GetReal"], f["fmi2SetReal"], f["fmi2DoStep"]
        # bound once (partial: no Python frame per call): the loop calls these with ctypes arrays
        # and gets the fmi2Status as an int
        self.get_real = partial(raw_get, c)
        self.set_real = partial(raw_set, c)
        self.do_step = partial(raw_step, c)
        self._raw = f

    def _call(self, fname: str, *args) -> None:
        status = self._raw[fname](self._fmu.component, *args)
        self._check(fname, status)

    def setup_experiment(self, start: float, stop: float) -> None:
        self._call("fmi2SetupExperiment", 0, 0.0, start, 1, stop)

    def set_start(self, vr: int, type_: str, value) -> None:
        vra = (c_uint * 1)(vr)
        if type_ == "Real":
            self._call("fmi2SetReal", vra, 1, (c_double * 1)(value))
        elif type_ in ("Integer", "Enumeration"):
            self._call("fmi2SetInteger", vra, 1, (c_int * 1)(value))
        elif type_ == "Boolean":
            self._call("fmi2SetBoolean", vra, 1, (c_int * 1)(1 if value else 0))
        elif type_ == "String":
            self._call("fmi2SetString", vra, 1, (c_char_p * 1)(str(value).encode("utf-8")))
        else:
            raise RunError(f"{self.name}: cannot set a {type_} variable")

    def enter_initialization_mode(self) -> None:
        self._call("fmi2EnterInitializationMode")

    def exit_initialization_mode(self) -> None:
        self._call("fmi2ExitInitializationMode")

    def reset(self, log: LogSink) -> None:
        """fmi2Reset: back to the state right after fmi2Instantiate (FMI 2.0, 4.2.1), for
        another run on the same instance; its messages go to ``log`` from now on."""
        _ROUTES[self.name] = log
        self._call("fmi2Reset")

    def terminate(self) -> None:
        self._call("fmi2Terminate")

    def free(self) -> None:
        """fmi2FreeInstance, unload the library, remove a private unzipped copy or let go of
        the cached one (idempotent)."""
        import shutil

        try:
            if self._fmu is not None:
                if self._instantiated:
                    self._raw[self.FREE](self._fmu.component)
                    self._instantiated = False
                try:
                    self._fmu.freeLibrary()
                except Exception:
                    pass
                self._fmu = None
        finally:
            if _ROUTES.get(self.name) is not None:
                _ROUTES.pop(self.name, None)
            if self._unzipped:
                shutil.rmtree(self._unzipped, ignore_errors=True)
                self._unzipped = None
            if self._extraction is not None:  # the cached extraction stays for the next run
                self._extraction.release()
                self._extraction = None


def truncated_library(path: Path) -> Optional[str]:
    """Why the ELF shared library at ``path`` is shorter than its own headers say (None if it
    is not, or is no ELF file): loading a truncated library maps pages past its end, and the
    first touch of one kills the process (SIGBUS) instead of failing the load."""
    import struct

    with open(path, "rb") as f:
        head = f.read(64)
        size = os.fstat(f.fileno()).st_size
        if len(head) < 52 or head[:4] != b"\x7fELF" or head[4] not in (1, 2) or head[5] not in (1, 2):
            return None
        wide, end = head[4] == 2, "<" if head[5] == 1 else ">"
        if wide and len(head) < 64:
            return f"truncated: {size} bytes, less than an ELF header"
        phoff, shoff = struct.unpack_from(end + ("QQ" if wide else "II"), head, 32 if wide else 28)
        phentsize, phnum, shentsize, shnum = struct.unpack_from(end + "HHHH", head, 54 if wide else 42)
        need = max(phoff + phentsize * phnum, shoff + shentsize * shnum)
        f.seek(phoff)
        table = f.read(phentsize * phnum)
        word, at_offset, at_filesz = ("Q", 8, 32) if wide else ("I", 4, 16)  # Elf64_Phdr / Elf32_Phdr
        for k in range(phnum if len(table) == phentsize * phnum else 0):
            (offset,) = struct.unpack_from(end + word, table, k * phentsize + at_offset)
            (filesz,) = struct.unpack_from(end + word, table, k * phentsize + at_filesz)
            need = max(need, offset + filesz)
    if size < need:
        return f"truncated: {size} bytes, its headers need {need}"
    return None


def _check_libraries(folder: str) -> Optional[str]:
    """The first shared library in an extraction's binaries that is truncated, and why."""
    from fmpy import platform, platform_tuple, sharedLibraryExtension

    for plat in (platform, platform_tuple):
        where = Path(folder) / "binaries" / plat
        for lib in sorted(where.glob(f"*{sharedLibraryExtension}")) if where.is_dir() else ():
            why = truncated_library(lib)
            if why:
                return f"{lib.relative_to(folder).as_posix()}: {why}"
    return None


def make_fmu_slaves(components: Sequence) -> list[Slave]:
    """One slave per scenario component (not yet instantiated): an :class:`FmuSlave` for an
    FMI 2.0 FMU, a :class:`~ckc_fmu.cosim.slave3.Fmu3Slave` for an FMI 3.0 one."""
    from .slave3 import Fmu3Slave

    return [(Fmu3Slave if c.fmi_version.startswith("3.") else FmuSlave)(c.name, c.fmu, c.guid)
            for c in components]
