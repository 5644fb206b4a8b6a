"""What every FMI version's slave shares: extraction through the cache, the truncated-library
check, the load failure's message, checked calls, reset, terminate and free.

A version module (:mod:`.v2`, :mod:`.v3`) derives its slave from :class:`FmuInstance`, names
its C functions in :attr:`FmuInstance.calls` and adds what differs: loading and instantiating
through fmpy, the experiment times, start values, entering initialization and the pre-bound
hot calls (see :class:`~ckc_fmu.cosim.fmi.Slave`).
"""
from __future__ import annotations

import os
import re
from ctypes import c_char_p, c_uint
from pathlib import Path
from typing import Callable, NamedTuple, Optional

from ...core.errors import RunError
from .log import OK, ROUTES, LogSink, failed, status_name


class CallNames(NamedTuple):
    """The C functions of one FMI version behind the slave's verbs (named in error messages)."""

    instantiate: str
    get_real: str
    set_real: str
    do_step: str
    exit_initialization_mode: str
    reset: str
    terminate: str
    free: str


class FmuInstance:
    """One co-simulation FMU instance through fmpy, loaded from the extraction cache
    (:mod:`ckc_fmu.cosim.fmucache`; unzipped once per FMU file, not per run) or, with
    ``private_extraction``, from its own unzipped copy (removed by :meth:`free`)."""

    #: the version's C function names (set by each version's class)
    calls: CallNames

    def __init__(self, name: str, fmu: Path, guid: str, *, private_extraction: bool = False) -> None:
        self.name = name
        self.fmu = Path(fmu)
        self.guid = guid
        self.private_extraction = private_extraction
        self._fmu = None          # fmpy's FMU2Slave / FMU3Slave once loaded
        self._raw: dict = {}      # fmpy's raw C functions by name
        self._unzipped: Optional[str] = None
        self._extraction = None
        self._instantiated = False

    # -- loading ---------------------------------------------------------------------------

    def _extract(self) -> tuple[str, str]:
        """(unzip folder, model identifier): the shared cached extraction, or a private one."""
        from ..fmucache import extraction, private_extraction

        if not self.private_extraction:
            try:
                self._extraction = extraction(self.fmu)
                return str(self._extraction.folder), self._extraction.model_identifier
            except OSError:  # no writable cache folder (a read-only home): extract privately
                pass
        self._unzipped, model_identifier = private_extraction(self.fmu)
        return self._unzipped, model_identifier

    def _load(self, folder: str, load: Callable[[], object]) -> None:
        """``self._fmu = load()`` (fmpy loading the binary of the extraction ``folder``) after the
        truncated-library check; RunError in one line when the binary cannot be loaded."""
        try:
            why = _check_libraries(folder)
            if why:
                raise OSError(why)
            self._fmu = load()
        except Exception as exc:  # noqa: BLE001 - fmpy raises a bare Exception for a missing or bad binary
            reason = " ".join(str(exc).replace(folder.rstrip("/") + "/", "").split())
            # fmpy: "Failed to load shared library P. P: why" / "Cannot find shared library P."
            reason = re.sub(r"^Failed to load shared library (\S+)\. \1: ", r"\1: ", reason)
            reason = re.sub(r"^Cannot find shared library (\S+)\.$", r"\1 is missing", reason)
            raise RunError(f"{self.name}: cannot load the binary of {self.fmu}: {reason} (a failed load)") from None

    def _instantiated_by(self, instantiate: Callable[[], None], log: LogSink) -> None:
        """Run fmpy's instantiate; RunError with the FMU's latest messages if it fails. Then the
        raw C functions are at hand for :meth:`_call`."""
        try:
            instantiate()
        except Exception as exc:
            msgs = log.last(self.name, OK)
            raise RunError(f"{self.name}: {self.calls.instantiate} failed ({exc})"
                           + (f": {' / '.join(msgs)}" if msgs else ""))
        self._instantiated = True
        self._raw = self._fmu._functions

    # -- checked calls -----------------------------------------------------------------------

    def _call(self, fname: str, *args) -> None:
        status = self._raw[fname](self._fmu.component, *args)
        if failed(status):
            raise RunError(f"{self.name}: {fname} returned {status_name(status)}")

    def _set_value(self, setters: dict, kind: str, vr: int, value, *n_values: int) -> None:
        """One start value through the setter of its type (``setters``: type -> (C function,
        ctypes element type)); ``n_values``: the element count argument of FMI 3.0's setters."""
        if kind not in setters:
            raise RunError(f"{self.name}: cannot set a {kind} variable")
        fname, ctype = setters[kind]
        if ctype is c_char_p:
            value = str(value).encode("utf-8")
        elif kind == "Boolean":
            value = bool(value)
        self._call(fname, (c_uint * 1)(vr), 1, (ctype * 1)(value), *n_values)

    # -- the verbs every version has alike ---------------------------------------------------

    def exit_initialization_mode(self) -> None:
        self._call(self.calls.exit_initialization_mode)

    def reset(self, log: LogSink) -> None:
        """Back to the state right after instantiation (fmi2Reset, FMI 2.0 4.2.1; fmi3Reset), for
        another run on the same instance; its messages go to ``log`` from now on."""
        ROUTES[self.name] = log
        self._call(self.calls.reset)

    def terminate(self) -> None:
        self._call(self.calls.terminate)

    def free(self) -> None:
        """Free the instance, unload the library, remove a private unzipped copy or let go of
        the cached one (idempotent)."""
        import shutil

        try:
            if self._fmu is not None:
                if self._instantiated:
                    self._raw[self.calls.free](self._fmu.component)
                    self._instantiated = False
                try:
                    self._fmu.freeLibrary()
                except Exception:
                    pass
                self._fmu = None
        finally:
            if ROUTES.get(self.name) is not None:
                ROUTES.pop(self.name, None)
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
