"""``ckc-fmu validate [DIR]``: fmpy's validation (plus the house checks) of every built FMU.

An FMU that cannot be validated is a problem of that FMU, never a traceback: an archive the
extraction cache would refuse (no zip, a member outside its folder, a zip bomb: see
:func:`~ckc_fmu.cosim.fmucache.check_archive`) is its only problem; and every shared library
of this platform's binaries must load (in a child process: a truncated library can crash the
one that loads it) and the FMI binary must export the entry points the master calls.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from .build import BUILD_DIR_HELP


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("validate", help="validate the built FMUs (zero problems expected)",
                        description="Validate every *.fmu in DIR and in DIR/fmi3 (where 'ckc-fmu build "
                                    "--fmi 3 --out DIR' puts the FMI 3.0 builds) with fmpy's validation and the house checks "
                                    "(unit on every Real, descriptions, explicit variabilities, model version, "
                                    "DefaultExperiment, ports and output dependencies of the interface table; the "
                                    "binaries of this platform load). "
                                    "Exits 1 and lists the problems if there are any.")
    ap.add_argument("dir", metavar="DIR", nargs="?", type=Path,
                    help=f"folder of FMUs (default: where 'ckc-fmu build' builds, {BUILD_DIR_HELP})")
    ap.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    folder, fmus = _fmus(args.dir)
    results = {p.relative_to(folder).as_posix(): fmu_problems(p) for p in fmus}
    bad = 0
    for name, problems in results.items():
        print(f"{name}: {'ok' if not problems else f'{len(problems)} problem(s)'}")
        for p in problems:
            print(f"  - {p}")
        bad += len(problems)
    if bad:
        print(f"{bad} problem(s) in {sum(1 for p in results.values() if p)} of {len(results)} FMU(s)")
        return 1
    print(f"{len(results)} FMU(s) valid")
    return 0


def _fmus(directory) -> tuple[Path, list[Path]]:
    """The folder (default: the build folder) and its ``*.fmu`` files, the FMI 2 builds then
    the FMI 3 ones of its ``fmi3/``; InputError if there are none, naming the build to run."""
    from ..core.errors import InputError
    from ..export.build.folder import default_build_dir
    from ..export.build.versions import BUILDERS

    given = directory is not None
    directory = Path(directory or default_build_dir())
    build = "ckc-fmu build" + (f" --out {directory}" if given else "")
    both = f"'{build}' (FMI 2.0) or '{build.replace('build', 'build --fmi 3', 1)}' (FMI 3.0, into fmi3/)"
    if not directory.is_dir():
        raise InputError(f"FMU folder {directory} does not exist (build the FMUs with {both})")
    folders = list(dict.fromkeys(directory / b.subdir for b in BUILDERS.values()))  # each version's builds
    fmus = [f for folder in folders for f in sorted(folder.glob("*.fmu"))]
    if not fmus:
        raise InputError(f"no *.fmu files in {' or '.join(map(str, folders))} (build them with {both})")
    return directory, fmus


def fmu_problems(path: Path) -> list[str]:
    """The problems of one FMU (empty when valid): the archive, the validation, the binaries."""
    from ..cosim.fmucache import ArchiveError, check_archive
    from ..export.build.validation import validate_fmu

    try:
        check_archive(path)
    except ArchiveError as exc:
        return [str(exc).removeprefix(f"{path}: ")]
    try:
        problems = list(validate_fmu(path))
    except Exception as exc:  # noqa: BLE001 - whatever stops the validation is this FMU's problem
        problems = [f"cannot be validated: {type(exc).__name__}: {exc}"]
    return problems + binary_problems(path)


#: run in a child process: load each library given, then look up the entry points in the first
_LOAD = """import ctypes, sys
libs, names = sys.argv[1].split("\\n"), sys.argv[2].split(",")
for lib in libs:
    try:
        loaded = ctypes.CDLL(lib)
    except OSError as exc:
        print(lib.rsplit("/", 1)[-1] + ": cannot load it: " + " ".join(str(exc).replace(lib, "").split()).strip(": "))
        sys.exit(3)
    if lib == libs[0]:
        missing = [n for n in names if n and not hasattr(loaded, n)]
        if missing:
            print(lib.rsplit("/", 1)[-1] + ": no " + ", ".join(missing))
            sys.exit(4)
"""

#: entry points the master calls, by FMI version and interface
_ENTRY_POINTS = {("2", "cs"): "fmi2Instantiate,fmi2DoStep,fmi2GetReal,fmi2SetReal,fmi2FreeInstance",
                 ("2", "me"): "fmi2Instantiate,fmi2GetDerivatives,fmi2FreeInstance",
                 ("3", "cs"): "fmi3InstantiateCoSimulation,fmi3DoStep,fmi3GetFloat64,fmi3FreeInstance",
                 ("3", "me"): "fmi3InstantiateModelExchange,fmi3GetContinuousStateDerivatives,fmi3FreeInstance"}


def binary_problems(path: Path) -> list[str]:
    """This platform's binary of each interface the FMU declares is there, loads (with every
    other shared library beside it) and exports the entry points; [] if the description is
    unreadable (the validation has said so)."""
    import fmpy
    from fmpy import read_model_description

    from ..cosim.fmucache import unzip

    try:
        md = read_model_description(str(path), validate=False)
    except Exception:  # noqa: BLE001 - reported by the validation
        return []
    from ..core.fmitypes import major

    version = str(major(md.fmiVersion))
    # (FMI 3.0 names its binaries' folder by platform tuple, FMI 2.0 by fmpy's platform name)
    folder = f"binaries/{fmpy.platform_tuple if version == '3' else fmpy.platform}/"
    interfaces = {kind: x.modelIdentifier for kind, x in (("cs", md.coSimulation), ("me", md.modelExchange)) if x}
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
    problems = []
    with tempfile.TemporaryDirectory(prefix="ckc-fmu-validate-") as tmp:
        unzip(path, Path(tmp))
        for kind, identifier in sorted(interfaces.items()):
            binary = f"{folder}{identifier}{fmpy.sharedLibraryExtension}"
            if binary not in names:
                problems.append(f"no binary for this platform: {binary} is missing (it cannot be loaded here)")
                continue
            others = sorted(n for n in names if n.startswith(folder) and n.endswith(fmpy.sharedLibraryExtension)
                            and n != binary)
            problems += _load_problems([str(Path(tmp, n)) for n in [binary, *others]], _ENTRY_POINTS[version, kind])
    return sorted(set(problems), key=problems.index)


def _load_problems(libraries: list[str], entry_points: str) -> list[str]:
    try:
        r = subprocess.run([sys.executable, "-c", _LOAD, "\n".join(libraries), entry_points],
                           capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        return [f"{Path(libraries[0]).name}: loading it did not end within 120 s"]
    if r.returncode < 0:
        return [f"loading the binaries ({', '.join(Path(p).name for p in libraries)}) crashed (signal {-r.returncode})"]
    if r.returncode:
        text = (r.stdout.strip() or r.stderr.strip()).splitlines()
        return [f"binaries: {text[-1] if text else 'cannot load them'}"]
    return []
