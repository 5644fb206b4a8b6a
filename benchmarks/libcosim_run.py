"""libcosim end to end on an exported SSP (the other side of ``bench_master.py``'s comparison):
``python benchmarks/libcosim_run.py SYSTEM.ssp STOP OUT_DIR``.

Loads the archive with libcosimpy (the Open Simulation Platform's C++ engine), adds a file
observer that writes every variable of every component to CSV files in OUT_DIR (what
``ckc-fmu run`` writes as results.csv), and simulates to STOP seconds: load + simulate +
observer, as a user of libcosim runs it.
"""
import sys

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver


def main(archive: str, stop: float, out_dir: str) -> int:
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(archive)
    observer = CosimObserver.create_to_dir(out_dir)
    if not execution.add_observer(observer):
        raise SystemExit("libcosim: cannot add the file observer")
    if not execution.simulate_until(int(round(stop * 1e9))):
        raise SystemExit(f"libcosim: the simulation to {stop} s failed")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], float(sys.argv[2]), sys.argv[3]))
