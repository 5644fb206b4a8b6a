"""A run folder is written as a whole or not at all, and nothing a run recorded is lost
(issue 20): two runs into one --out, SIGTERM (as SIGINT) mid-run, a signal or SIGKILL while
the outputs are written, `--with-server` stopped by a signal, an output that cannot be
written. ``ckc-fmu run`` as a user runs it (``python -m ckc_fmu``, a subprocess); every wait
polls for the condition it needs, with a generous deadline."""
from __future__ import annotations

import hashlib
import json
import os
import re
import select
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SC = ROOT / "scenarios"
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
DEADLINE = 120.0  # [s] for anything that waits on a run (FMU loading on a loaded 2-core machine)


def cli(*args) -> list[str]:
    return [sys.executable, "-m", "ckc_fmu", *map(str, args)]


def start(*args, cwd: Path) -> subprocess.Popen:
    """A ckc-fmu command in the background, with SIGINT as a terminal's foreground process has it
    (a suite started in a shell's background inherits SIGINT ignored, and Python keeps that)."""
    return subprocess.Popen(cli(*args), cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def until(condition, what: str, timeout: float = DEADLINE, every: float = 0.05):
    """Poll ``condition()`` until it returns something true; fail naming ``what`` at the deadline."""
    end = time.monotonic() + timeout
    while True:
        got = condition()
        if got:
            return got
        assert time.monotonic() < end, f"timed out after {timeout:g} s waiting for {what}"
        time.sleep(every)


def stepping(proc: subprocess.Popen, t_min: float = 0.2) -> bytes:
    """Read the run's stderr until its progress bar shows t >= t_min (the FMUs are loaded and
    the loop is stepping); returns what was read."""
    seen, end = b"", time.monotonic() + DEADLINE
    while not [t for t in re.findall(rb"t = +([0-9.]+) /", seen) if float(t) >= t_min]:
        assert proc.poll() is None, f"the run ended early ({proc.returncode}): {seen.decode(errors='replace')}"
        assert time.monotonic() < end, seen.decode(errors="replace")
        if select.select([proc.stderr], [], [], 0.5)[0]:
            seen += os.read(proc.stderr.fileno(), 4096)
    return seen


def read_folder(out: Path) -> tuple[dict, list[str]]:
    """(metrics.json, results.csv's lines) of a run folder."""
    return json.loads((out / "metrics.json").read_text()), (out / "results.csv").read_text().splitlines()


def assert_whole(out: Path, stop: float, completed: bool = True) -> dict:
    """The folder holds one run's whole result: every results.csv line has the header's field
    count, the times are t_k = k h without a gap, metrics.json is that run's (its stop time,
    its row count and the digest of this very results.csv)."""
    info, lines = read_folder(out)
    fields = {len(line.split(",")) for line in lines}
    assert len(fields) == 1, f"lines with {sorted(fields)} fields"
    data = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1, ndmin=2)
    assert info["stop_s"] == stop and info["completed"] is completed
    assert info["recorded_rows"] == data.shape[0] == len(lines) - 1
    assert info["results_sha256"] == hashlib.sha256((out / "results.csv").read_bytes()).hexdigest()
    assert data[:, 0] == pytest.approx(np.arange(data.shape[0]) * info["step_s"], abs=1e-9)
    if completed:
        assert data[-1, 0] == pytest.approx(stop)
    return info


def test_a_second_run_into_a_folder_in_use_is_refused_and_the_folder_holds_one_whole_result(tmp_path):
    out = tmp_path / "X"
    first = start("run", SC / "line.toml", "--out", out, "--no-plots", "--realtime", "--stop", 4, cwd=tmp_path)
    try:
        stepping(first)   # paced: it holds the folder for about 4 s more
        second = subprocess.run(cli("run", SC / "line.toml", "--out", out, "--no-plots", "--stop", 1), cwd=tmp_path,
                                capture_output=True, text=True, timeout=DEADLINE, env=ENV)
        assert first.poll() is None, "the first run ended before the second was refused: no overlap tested"
        assert second.returncode == 1, second.stderr
        assert f"{out} is in use by another run (pid {first.pid})" in second.stderr
        assert "Traceback" not in second.stderr and len(second.stderr.strip().splitlines()) == 1, second.stderr
        first.communicate(timeout=DEADLINE)
        assert first.returncode == 0
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert_whole(out, stop=4.0)
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "results.csv"]  # no lock, no staging left


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_sigterm_mid_run_keeps_every_recorded_row_as_sigint_does(tmp_path, sig):
    """Both signals: stop at the next communication point, write every row recorded, say what
    was kept (rows, up to which time), exit 130."""
    out = tmp_path / "X"
    proc = start("run", "line", "--out", out, "--no-plots", "--realtime", cwd=tmp_path)
    seen = stepping(proc)
    proc.send_signal(sig)
    _, rest = proc.communicate(timeout=DEADLINE)
    err = (seen + rest).decode(errors="replace")
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    name = "Ctrl-C" if sig == signal.SIGINT else "SIGTERM"
    info = assert_whole(out, stop=8.0, completed=False)
    assert info["error"] == f"interrupted ({name})"
    rows = info["recorded_rows"]
    data = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1)
    assert 200 <= rows < 8001 and np.isfinite(data).all()
    kept = re.search(rf"interrupted \({name}\): kept (\d+) recorded rows, t = 0 \.\. ([0-9.]+) s,", err)
    assert kept, err
    assert int(kept.group(1)) == rows and float(kept.group(2)) == pytest.approx(data[-1, 0], abs=5e-7)


def _rewrite_started(out: Path, before: os.stat_result, proc: subprocess.Popen):
    """True once the second run starts writing into ``out``: its staging folder exists, or
    results.csv changed in place (as before the fix), or the run ended."""
    if proc.poll() is not None or any(p.name.endswith(".partial") for p in out.iterdir()):
        return True
    try:
        now = os.stat(out / "results.csv")
    except FileNotFoundError:
        return True
    return (now.st_ino, now.st_size, now.st_mtime_ns) != (before.st_ino, before.st_size, before.st_mtime_ns)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_a_signal_while_the_outputs_are_written_leaves_a_whole_result(tmp_path, sig):
    """A complete result, then a second run into the same folder signalled as soon as it starts
    writing. SIGKILL: the folder holds the first result, byte for byte (or, had the second
    finished, its own whole one). SIGTERM: the writing finishes, the folder holds the second
    run's whole result, the run exits 130 saying so."""
    out = tmp_path / "X"
    first = subprocess.run(cli("run", "line", "--out", out, "--no-plots", "--stop", 2), cwd=tmp_path,
                           capture_output=True, text=True, timeout=DEADLINE, env=ENV)
    assert first.returncode == 0, first.stderr
    earlier = {n: (out / n).read_bytes() for n in ("results.csv", "metrics.json")}
    before = os.stat(out / "results.csv")
    second = start("run", "line", "--out", out, "--stop", 3, "--quiet", cwd=tmp_path)  # with plots: a long write
    until(lambda: _rewrite_started(out, before, second), "the second run to start writing", every=0.001)
    second.send_signal(sig)
    _, err = second.communicate(timeout=DEADLINE)
    err = err.decode(errors="replace")
    assert "Traceback" not in err
    if sig == signal.SIGKILL:
        now = {n: (out / n).read_bytes() for n in ("results.csv", "metrics.json")}
        if now != earlier:
            assert_whole(out, stop=3.0)
        else:
            assert_whole(out, stop=2.0)
    else:
        assert second.returncode == 130, err
        assert "interrupted (SIGTERM) while writing the outputs: the run had completed" in err, err
        assert_whole(out, stop=3.0)
    assert not list(out.glob(".*.tmp"))


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        kids += [int(k) for k in (task / "children").read_text().split()]
    return kids


def _gone(pid: int) -> bool:
    """The process ``pid`` no longer runs (no such process, or a zombie nobody reaped yet)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return True
    return stat.rsplit(")", 1)[1].split()[0] in ("Z", "X")


def _port_free(port: int) -> bool:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))
        return True
    except OSError:
        return False
    finally:
        s.close()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_with_server_stops_its_server_when_the_run_is_signalled(tmp_path, sig):
    """SIGTERM: the run stops as for Ctrl-C, with the server's counters in metrics.json, and the
    server is gone; SIGKILL of the run (no exit path runs at all): the server goes too."""
    out = tmp_path / "X"
    proc = start("run", SC / "line_hardware.toml", "--with-server", "--realtime", "--out", out, "--no-plots",
                 cwd=tmp_path)
    server = None
    try:
        seen = stepping(proc)
        servers = [k for k in _children(proc.pid) if b"robot-server" in Path(f"/proc/{k}/cmdline").read_bytes()]
        assert len(servers) == 1, servers
        server = servers[0]
        line = until(lambda: select.select([proc.stdout], [], [], 0)[0] and proc.stdout.readline(),
                     "the server's address")
        port = int(re.search(rb"local robot server \(ideal\) on 127\.0\.0\.1:(\d+)", line).group(1))
        proc.send_signal(sig)
        _, rest = proc.communicate(timeout=DEADLINE)
        until(lambda: _gone(server), f"the robot server (pid {server}) to end", timeout=60)
        until(lambda: _port_free(port), f"the server's port {port} to be free", timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if server is not None and not _gone(server):
            os.kill(server, signal.SIGKILL)
    if sig == signal.SIGTERM:
        err = (seen + rest).decode(errors="replace")
        assert proc.returncode == 130 and "Traceback" not in err, err
        info = assert_whole(out, stop=8.0, completed=False)
        assert info["error"] == "interrupted (SIGTERM)" and info["robot_server"]["commands"] >= 200


def test_ctrl_c_at_a_terminal_stops_the_run_not_its_server_first(tmp_path):
    """A terminal's Ctrl-C is SIGINT to the whole foreground process group. The server runs in a
    session of its own, so only the run gets it: the run stops as for Ctrl-C (exit 130, every row
    kept), then stops the server, whose counters are in metrics.json."""
    out = tmp_path / "X"
    proc = subprocess.Popen(cli("run", SC / "line_hardware.toml", "--with-server", "--realtime", "--out", out,
                                "--no-plots"), cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=ENV, start_new_session=True)   # the run leads a process group, as in a shell
    server = None
    try:
        seen = stepping(proc)
        servers = [k for k in _children(proc.pid) if b"robot-server" in Path(f"/proc/{k}/cmdline").read_bytes()]
        assert len(servers) == 1, servers
        server = servers[0]
        assert os.getpgid(server) != os.getpgid(proc.pid)
        os.killpg(proc.pid, signal.SIGINT)
        _, rest = proc.communicate(timeout=DEADLINE)
        until(lambda: _gone(server), f"the robot server (pid {server}) to end", timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if server is not None and not _gone(server):
            os.kill(server, signal.SIGKILL)
    err = (seen + rest).decode(errors="replace")
    assert proc.returncode == 130 and "Traceback" not in err, err
    info = assert_whole(out, stop=8.0, completed=False)
    assert info["error"] == "interrupted (Ctrl-C)" and info["robot_server"]["commands"] >= 200


def test_results_csv_taken_by_a_folder_is_one_line_exit_1_and_the_run_is_kept(tmp_path):
    out = tmp_path / "X"
    (out / "results.csv").mkdir(parents=True)
    p = subprocess.run(cli("run", "line", "--out", out, "--no-plots", "--stop", 0.5), cwd=tmp_path,
                       capture_output=True, text=True, timeout=DEADLINE, env=ENV)
    assert p.returncode == 1, p.stderr
    assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert f"cannot write {out / 'results.csv'}: Is a directory" in p.stderr
    kept = re.search(r"this run's outputs are kept in (\S+) ", p.stderr)
    assert kept, p.stderr
    staged = Path(kept.group(1))   # what the run recorded is not lost
    assert staged.parent == out and (out / "results.csv").is_dir() and not (out / "metrics.json").exists()
    assert assert_whole(staged, stop=0.5)["recorded_rows"] == 501


def test_a_full_disk_is_one_line_exit_1_and_the_earlier_result_stays(tmp_path):
    """A 160 kB tmpfs (a private mount namespace, as root): a 0.2 s run fits, the 1 s run after
    it does not (No space left on device); the first result stays whole."""
    if os.geteuid() != 0 or not shutil.which("unshare"):
        pytest.skip("needs root and unshare(1) to mount a small tmpfs")
    disk, saved = tmp_path / "disk", tmp_path / "saved"
    disk.mkdir()
    run = " ".join(cli("run", "line", "--out", disk / "X", "--no-plots"))
    script = (f"mount -t tmpfs -o size=160k tmpfs {disk} || exit 99\n"
              f"{run} --stop 0.2 > {tmp_path}/first.log 2>&1 || exit 98\n"
              f"{run} --stop 1 > /dev/null 2> {tmp_path}/second.err\n"
              f"echo $? > {tmp_path}/second.rc\n"
              f"cp -a {disk}/X {saved}\n")
    r = subprocess.run(["unshare", "--mount", "--propagation", "private", "sh", "-c", script], cwd=tmp_path,
                       capture_output=True, text=True, timeout=2 * DEADLINE, env=ENV)
    if r.returncode == 99:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    assert r.returncode == 0, (r.stderr, (tmp_path / "first.log").read_text())
    err = (tmp_path / "second.err").read_text()
    assert (tmp_path / "second.rc").read_text().strip() == "1", err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert f"cannot write {disk / 'X' / 'results.csv'}: No space left on device" in err
    assert assert_whole(saved, stop=0.2)["recorded_rows"] == 201
    assert sorted(p.name for p in saved.iterdir()) == ["metrics.json", "results.csv"]


def test_run_folder_lock_staging_and_commit(tmp_path):
    """In process: a held folder refuses a second holder naming this pid; a commit replaces
    the earlier run's results.csv and metrics.json, removes its outputs this run did not write
    (a plot) and leaves no lock and no staging folder behind."""
    from ckc_fmu.core.errors import RunError
    from ckc_fmu.cosim.results import RunFolder, write_csv

    out = tmp_path / "X"
    out.mkdir()
    for name, text in (("results.csv", "time\n0\n"), ("metrics.json", "{}\n"), ("path_xy.png", "old"),
                       ("notes.txt", "the user's")):
        (out / name).write_text(text)
    with RunFolder(out) as folder:
        with pytest.raises(RunError, match=rf"{re.escape(str(out))} is in use by another run \(pid {os.getpid()}\)"):
            RunFolder(out).__enter__()
        folder.write("results.csv", lambda p: write_csv(p, ("time", "a.x"), np.array([[0.0, 1.5], [0.1, 2.5]])))
        folder.write("metrics.json", lambda p: p.write_text('{"recorded_rows": 2}\n'))
        assert (out / "results.csv").read_text() == "time\n0\n"   # nothing in place before the commit
        assert folder.commit(stale=("results.csv", "metrics.json", "path_xy.png")) == ["results.csv", "metrics.json"]
    assert (out / "results.csv").read_text() == "time,a.x\n0,1.5\n0.1,2.5\n"
    assert json.loads((out / "metrics.json").read_text()) == {"recorded_rows": 2}
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "notes.txt", "results.csv"]
    with RunFolder(out):   # free again
        pass
