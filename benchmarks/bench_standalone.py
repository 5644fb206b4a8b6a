"""Benchmark of standalone FMUs (not a test): ``python benchmarks/bench_standalone.py``.

For CkcPlant, PathGenerator and CartesianPD, built here into a temporary folder, plain
(``ckc-fmu build``: the shim starts the build-time interpreter) and standalone
(``ckc-fmu build --standalone``: the FMU's own runtime):

1. **size**: the FMU file (zip-compressed) [MB];
2. **instantiation in a C host**: the wall time of one process of the C importer
   (``tests/c/fmi2_host.c``, only ``PATH`` in its environment) that loads the FMU's binary,
   instantiates it, initializes it, takes one 1 ms step, terminates and frees it: loading
   libpython, starting the interpreter and importing the FMU's code are all in it. Each the
   median of ``--repeat`` interleaved runs (the machine is shared), in two cases:
   *warm*, the FMU unzipped once (the plain build's interpreter writes ``__pycache__`` there
   on the first run and reuses it; the standalone runtime writes no bytecode); *fresh*, the
   FMU unzipped anew before every run (what fmpy and most importers do), unzipping not timed.

Targets (issue 22): at most 10 MB per standalone FMU; instantiation at most 2x the plain FMU's.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HOST = ROOT / "tests" / "c" / "fmi2_host.c"
MODELS = ("CkcPlant", "PathGenerator", "CartesianPD")


def guid(folder: Path) -> str:
    from xml.etree import ElementTree

    return ElementTree.parse(folder / "modelDescription.xml").getroot().get("guid")


def one_run(host: Path, folder: Path, mid: str) -> float:
    args = [str(host), str(folder / "binaries" / "linux64" / f"{mid}.so"), (folder / "resources").as_uri(),
            guid(folder), "bench", "0.001", "1"]
    w0 = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True, env={"PATH": "/usr/bin:/bin", "LC_ALL": "C"})
    return time.perf_counter() - w0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=15, help="interleaved runs per case (default 15)")
    args = ap.parse_args()
    from ckc_fmu.export import nativehost
    from ckc_fmu.export.build.v2 import BUILDER
    from ckc_fmu.export.standalone import make_standalone

    cc = nativehost.find_compiler()
    with tempfile.TemporaryDirectory(prefix="ckc_bench_standalone_") as tmp:
        tmp = Path(tmp)
        host = tmp / "fmi2_host"
        subprocess.run([*cc.split(), "-std=c99", "-O1", str(HOST), "-o", str(host), "-ldl"], check=True)
        plain = BUILDER.build_all(tmp / "build", names=MODELS)
        alone = {n: make_standalone(p, fmi=2)[0] for n, p in plain.items()}
        print(f"Python {sys.version.split()[0]}, load average {os.getloadavg()[0]:.2f} (2 cores shared)")
        print(f"{'FMU':14} {'plain MB':>8} {'alone MB':>8} | {'warm plain':>10} {'warm alone':>10} {'ratio':>5} | "
              f"{'fresh plain':>11} {'fresh alone':>11} {'ratio':>5}")
        worst = 0.0
        for name in MODELS:
            times: dict[tuple[str, str], list[float]] = {}
            warm = {}
            for kind, fmu in (("plain", plain[name]), ("alone", alone[name])):
                warm[kind] = tmp / f"warm_{kind}_{name}"
                with zipfile.ZipFile(fmu) as z:
                    z.extractall(warm[kind])
                one_run(host, warm[kind], name)  # the plain build writes its __pycache__ here
            for _ in range(args.repeat):
                for kind, fmu in (("plain", plain[name]), ("alone", alone[name])):
                    times.setdefault(("warm", kind), []).append(one_run(host, warm[kind], name))
                    fresh = tmp / f"fresh_{kind}"
                    shutil.rmtree(fresh, ignore_errors=True)
                    with zipfile.ZipFile(fmu) as z:
                        z.extractall(fresh)
                    times.setdefault(("fresh", kind), []).append(one_run(host, fresh, name))
            med = {k: statistics.median(v) * 1e3 for k, v in times.items()}
            r_warm = med[("warm", "alone")] / med[("warm", "plain")]
            r_fresh = med[("fresh", "alone")] / med[("fresh", "plain")]
            worst = max(worst, r_warm, r_fresh)
            mb = {k: f.stat().st_size / 2 ** 20 for k, f in (("plain", plain[name]), ("alone", alone[name]))}
            print(f"{name:14} {mb['plain']:8.2f} {mb['alone']:8.2f} | {med[('warm', 'plain')]:8.1f}ms "
                  f"{med[('warm', 'alone')]:8.1f}ms {r_warm:5.2f} | {med[('fresh', 'plain')]:9.1f}ms "
                  f"{med[('fresh', 'alone')]:9.1f}ms {r_fresh:5.2f}")
        print(f"worst instantiation ratio standalone/plain: {worst:.2f} (target <= 2); "
              f"largest standalone FMU {max(f.stat().st_size for f in alone.values()) / 2 ** 20:.2f} MB "
              f"(target <= 10)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
