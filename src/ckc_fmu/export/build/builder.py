"""One FMI version's build as data, and the build steps every version shares.

A :class:`Builder` names what makes its version's FMUs (its FMI library, its glue, the tables it
builds, the modules of its build) and supplies the two steps that differ between versions:
``run_library`` (the library's build of the staged tree) and ``complete`` (the model
description completed from the table). :meth:`Builder.build_one` runs the steps in order:

1. **Check** whether the FMU in the output folder is the build of the current inputs
   (:func:`.inputs.build_inputs`): a stamp beside it answers with a few stat calls, else the
   hash recorded in the FMU does (:mod:`.stamp`). If it is, it is kept.
2. **Stage** the self-contained source tree (:func:`.staging.stage`).
3. **Build** it with the version's library (``run_library``).
4. **Complete** the library's FMU (:func:`write_completed`): its ``modelDescription.xml``
   through ``complete``, the build record (``resources/ckc_build.json``) added; then each of
   the version's post-build :class:`Step` (the native-host shim).
5. **Validate** it (:func:`.validation.validate_fmu`) before it replaces the old FMU, and
   stamp it.

Each version's module (:mod:`.v2`, :mod:`.v3`) defines its ``BUILDER``; :mod:`.versions` keeps
the table of them. A variant of a version's build (another folder, one more post-build step)
is ``dataclasses.replace(builder, subdir=..., steps=(*builder.steps, step), modules=...)``.
"""
from __future__ import annotations

import dataclasses
import functools
import importlib
import importlib.metadata
import json
import tempfile
import zipfile
from pathlib import Path
from typing import Callable, Iterable, Optional

from ... import __version__
from ...core.errors import InputError
from ...core.interfaces import Interface
from ..archive import validated_replace
from . import stamp
from .folder import default_build_dir
from .inputs import BUILD_INFO, build_inputs, recorded_hash
from .staging import Staged, stage
from .validation import validate_fmu

#: the modules (paths in the package folder) of the build steps every version runs: with the
#: version's own module, the ``modules`` of its builder (inputs of all its FMUs)
SHARED_MODULES = ("export/build/builder.py", "export/build/staging.py", "export/build/stamp.py",
                  "export/build/inputs.py", "export/build/description.py", "export/build/validation.py",
                  "export/archive.py")


@dataclasses.dataclass(frozen=True)
class Step:
    """A post-build step applied to the completed FMU before it is validated.

    inputs : () -> (files, values)   what the step adds to the build's inputs (files: paths in
                                     the package folder; values: {name: str})
    apply : (fmu path) -> None       rewrites the FMU in place
    """

    inputs: Callable[[], tuple[list[str], dict[str, str]]]
    apply: Callable[[Path], object]


def native_step(flavour: str) -> Step:
    """The native-host shim step of one FMI version's builds (:mod:`ckc_fmu.export.nativehost`;
    ``flavour`` names its :class:`~ckc_fmu.export.nativehost.Flavour`, ``"FMI2"`` or ``"FMI3"``):
    the FMU loads in non-Python FMI hosts too (a warning when it cannot be made to)."""
    def inputs() -> tuple[list[str], dict[str, str]]:
        from .. import nativehost

        return nativehost.shim_inputs(getattr(nativehost, flavour))

    def apply(fmu: Path) -> None:
        from .. import nativehost

        nativehost.make_native_loadable(fmu, flavour=getattr(nativehost, flavour))

    return Step(inputs, apply)


@dataclasses.dataclass(frozen=True)
class Builder:
    """How the FMUs of one FMI version are built.

    fmi : int               the major version (the key of :data:`.versions.BUILDERS`)
    version : str           the model description's ``fmiVersion`` ("2.0")
    library : str           the distribution (and package) of the FMI library that builds them
    install_hint : str      the one-line message when ``library`` is missing
    glue : str              the version's glue under ``fmus/``, vendored as ``fmu_glue.py``
    subdir : str            the sub-folder of a build folder the builds go to ("" for the folder)
    modules : tuple         this build's modules (paths in the package folder): inputs of its FMUs
    tables : () -> {name: Interface}   the tables it builds
    run_library : (Staged, folder, Interface) -> (raw FMU, script module)
        the library's build of the staged tree; the folder is the build's temporary one (the
        stage is its ``stage/``), where it may write
    complete : (xml, Interface) -> xml   the library's model description completed from the table
    steps : tuple of Step   applied in order to the completed FMU
    importable : bool       whether :meth:`require` imports the library (not only finds it)
    label : str             the version in messages ("" for the default version)
    """

    fmi: int
    version: str
    library: str
    install_hint: str
    glue: str
    subdir: str
    modules: tuple[str, ...]
    tables: Callable[[], dict[str, Interface]]
    run_library: Callable[[Staged, Path, Interface], tuple[Path, str]]
    complete: Callable[[bytes, Interface], bytes]
    steps: tuple[Step, ...] = ()
    importable: bool = False
    label: str = ""

    # -- where and whether --------------------------------------------------------------

    def require(self) -> str:
        """The installed library's version; InputError with :attr:`install_hint` when it is missing."""
        return _library_version(self.library, self.install_hint, self.importable)

    def available(self) -> bool:
        """Whether this version can be built here (its library is installed)."""
        try:
            self.require()
        except InputError:
            return False
        return True

    def folder(self, out_dir: Optional[Path] = None) -> Path:
        """The folder of this version's builds in build folder ``out_dir`` (default: the default one)."""
        return Path(out_dir or default_build_dir()) / self.subdir

    def inputs(self, interface: Interface) -> stamp.BuildInputs:
        """Everything this version's FMU of ``interface`` is made from (:func:`.inputs.build_inputs`)."""
        return build_inputs(interface, self.glue, self.library, self.modules, self.steps)

    def is_up_to_date(self, interface: Interface, target: Path) -> bool:
        """Whether the FMU at ``target`` is the build of the current inputs: by its stamp when no
        input was touched (a few stat calls), else exactly by the hash (and then stamped)."""
        self.require()
        return stamp.is_up_to_date(self.inputs(interface), Path(target), recorded_hash)

    # -- building -----------------------------------------------------------------------

    def build_one(self, interface: Interface, out_dir: Optional[Path] = None,
                  force: bool = False) -> tuple[Path, bool]:
        """Build the FMU of ``interface`` into :meth:`folder` of ``out_dir``; (path, built), built
        False when it was up to date (kept)."""
        version = self.require()
        folder = self.folder(out_dir)
        target = folder / f"{interface.model_name}.fmu"
        inputs = self.inputs(interface)
        if not force and stamp.is_up_to_date(inputs, target, recorded_hash):
            return target, False
        snap = stamp.snapshot(inputs)  # before the sources are read
        digest = stamp.digest(inputs)
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix=f"ckc_fmu_build{self.fmi}_") as tmp:
            staged_in = Path(tmp) / "stage"
            staged_in.mkdir()
            staged = stage(interface, digest, staged_in, self.glue, self.library)
            raw, script_module = self.run_library(staged, Path(tmp), interface)
            info = {"model": interface.model_name, "fmi": self.version, "hash": digest,
                    "core_package": staged.package, "script_module": script_module,
                    self.library: version, "ckc_fmu": __version__}
            with validated_replace(target, lambda f: validate_fmu(f, interface),
                                   f"{self.named(interface.model_name)}: the built FMU is not valid") as partial:
                write_completed(raw, partial, lambda xml: self.complete(xml, interface), info)
                for step in self.steps:
                    step.apply(partial)
        stamp.write_stamp(inputs, target, digest, snap)
        return target, True

    def build_all(self, out_dir: Optional[Path] = None, force: bool = False,
                  names: Optional[Iterable[str]] = None) -> dict[str, Path]:
        """Build the FMUs (every table of :attr:`tables`, or ``names``) into :meth:`folder` of
        ``out_dir``; up-to-date FMUs are kept. Returns model name -> .fmu path."""
        known = self.tables()
        selected = list(known) if names is None else list(names)
        unknown = [n for n in selected if n not in known]
        if unknown:
            raise InputError(f"unknown FMU(s) {', '.join(unknown)}; known: {', '.join(known)}")
        return {n: self.build_one(known[n], out_dir, force)[0] for n in selected}

    def named(self, model: str) -> str:
        """``model`` with the version for messages: "CkcPlant", "CkcPlant (FMI 3.0)"."""
        return f"{model} ({self.label})" if self.label else model


@functools.lru_cache(maxsize=None)
def _library_version(library: str, hint: str, importable: bool) -> str:
    """The installed version of ``library`` (imported too when ``importable``); InputError
    ``hint`` when it is missing. Not the imported module's version: once an FMU has been loaded
    in this process, that name is the copy embedded in the FMU's resources, without the
    binaries a build needs. Only a success is remembered."""
    try:
        version = importlib.metadata.version(library)
        if importable:
            importlib.import_module(library)
    except ImportError:  # PackageNotFoundError is an ImportError
        raise InputError(hint) from None
    return version


def write_completed(raw: Path, dest: Path, complete: Callable[[bytes], bytes], info: dict) -> None:
    """Copy the library's FMU ``raw`` to ``dest`` with its model description passed through
    ``complete(xml) -> xml`` and the build record ``info`` added."""
    with zipfile.ZipFile(raw) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = complete(data)
            zout.writestr(item.filename, data)
        zout.writestr(BUILD_INFO, json.dumps(info, indent=1))
