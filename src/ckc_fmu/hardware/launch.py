"""Start and stop a local robot I/O server subprocess for one run (``ckc-fmu run --with-server``).

    with local_server(profile="ideal") as srv:
        ...  # srv.host, srv.port; HardwarePlant parameters host/port point at it
    srv.stats   # the server's counters after it stopped (dict)

The server binds 127.0.0.1 on an ephemeral port; the context waits (bounded) for its
"listening on" line, and on exit stops it with SIGTERM (SIGKILL after a grace period) on
every path, exceptions and interrupts included. Should this process die without running its
exit path (SIGKILL), the kernel sends the server SIGTERM (Linux ``PR_SET_PDEATHSIG``, set by
a small launcher that then executes the server; it fires when the thread that started the
server ends, so start it from a thread that outlives it, as ``run --with-server`` does).
"""
from __future__ import annotations

import json
import os
import re
import select
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Optional, Sequence

from .auth import KeyFileError, load_key

_READY = re.compile(r"listening on ([0-9.]+):(\d+)")


class LaunchError(RuntimeError):
    """The local server did not start (the message carries its output)."""


@dataclass
class ServerProcess:
    host: str
    port: int
    process: subprocess.Popen
    stats_path: str
    stats: dict = field(default_factory=dict)
    log: str = ""

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"

    def kill(self) -> None:
        """Kill the server at once (SIGKILL; for fault tests)."""
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(5)


def server_command(profile: str = "ideal", args: Sequence[str] = ()) -> list[str]:
    return [sys.executable, "-m", "ckc_fmu", "robot-server", "--host", "127.0.0.1", "--port", "0",
            "--profile", profile, "--quiet", *args]


#: run as ``python -c _WITH_PARENT PARENT_PID CMD...``: SIGTERM when the parent dies
#: (prctl(PR_SET_PDEATHSIG) = 1; it survives the exec), exit at once if the parent already
#: died before the prctl, then become CMD
_WITH_PARENT = ("import ctypes, os, signal, sys\n"
                "if ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM) != 0: sys.exit(70)\n"
                "if os.getppid() != int(sys.argv[1]): sys.exit(0)\n"
                "os.execv(sys.argv[2], sys.argv[2:])\n")


def _tied_to_this_process(cmd: list[str]) -> list[str]:
    """``cmd`` behind the launcher that stops it when this process dies (Linux; elsewhere ``cmd``)."""
    if not sys.platform.startswith("linux"):
        return cmd
    return [sys.executable, "-c", _WITH_PARENT, str(os.getpid()), *cmd]


@contextmanager
def local_server(profile: str = "ideal", args: Sequence[str] = (), start_timeout: float = 20.0,
                 stop_timeout: float = 5.0) -> Iterator[ServerProcess]:
    """Run ``ckc-fmu robot-server`` with ``--profile profile`` and extra ``args`` for the block."""
    fd, stats_path = tempfile.mkstemp(prefix="ckc-robot-server-", suffix=".json")
    os.close(fd)
    cmd = server_command(profile, [*args, "--stats", stats_path])
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    err_file = tempfile.TemporaryFile(mode="w+")
    # a session of its own: a terminal's Ctrl-C (SIGINT to the run's process group) reaches the
    # run only, which stops stepping, then stops the server here (its counters kept)
    proc = subprocess.Popen(_tied_to_this_process(cmd), stdout=subprocess.PIPE, stderr=err_file, text=True,
                            env=env, start_new_session=True)
    srv: Optional[ServerProcess] = None
    try:
        deadline = time.monotonic() + start_timeout
        line = ""
        while time.monotonic() < deadline:
            ready, _, _ = select.select([proc.stdout], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                break
            line = proc.stdout.readline()
            if not line:  # end of output: the server is exiting
                try:
                    proc.wait(stop_timeout)
                except subprocess.TimeoutExpired:
                    pass
                break
            m = _READY.search(line)
            if m:
                srv = ServerProcess(m.group(1), int(m.group(2)), proc, stats_path)
                break
        if srv is None:
            status = proc.poll()  # None: still running, but not ready in time
            proc.kill()
            out, _ = proc.communicate(timeout=stop_timeout)
            err_file.seek(0)
            err = err_file.read()
            what = (f"did not start within {start_timeout:g} s" if status is None
                    else f"exited with status {status} before it was ready")
            exc = LaunchError(f"local robot server {what} ({' '.join(cmd)}): {(line + out + err).strip()[-800:]}")
            exc.returncode = status
            raise exc
        yield srv
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(stop_timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(stop_timeout)
        if proc.stdout is not None:
            proc.stdout.close()
        err_file.seek(0)
        log_text = err_file.read()
        err_file.close()
        if srv is not None:
            try:
                with open(stats_path) as fh:
                    srv.stats = json.load(fh)
            except (OSError, ValueError):
                srv.stats = {}
            srv.log = log_text
        try:
            os.unlink(stats_path)
        except OSError:
            pass


#: at most this many of the local server's warning lines are repeated after the run
SHOWN_WARNINGS = 20


def server_warnings(log: str, most: int = SHOWN_WARNINGS) -> list[str]:
    """The warning and error lines of a local server's log (its refused clients, a step it
    cannot keep, a driver fault), at most ``most`` of them and a line counting the rest."""
    lines = [ln for ln in log.splitlines() if ln.startswith("robot-server: ") and
             ln.split(": ", 2)[1:2] and ln.split(": ", 2)[1] in ("WARNING", "ERROR", "CRITICAL")]
    if len(lines) > most:
        lines = lines[:most] + [f"robot-server: ({len(lines) - most} more warnings)"]
    return lines


@dataclass(frozen=True)
class ServerRun:
    """What ``ckc-fmu run --with-server`` needs, as typed values (no argparse Namespace).

    profile : the emulator profile (``ideal`` or ``lab``); server_args : extra
    ``robot-server`` arguments; load(sets) -> scenario : the validated scenario with extra
    ``--set`` values ((instance, parameter, value), ...) after the command line's;
    execute(scenario, stop_server) -> exit status : the run, which calls ``stop_server()``
    once the stepping has ended (on every path) and writes the dict it returns
    (``{"robot_server": counters}``) into ``metrics.json``.
    """

    profile: str
    load: Callable[[tuple], Any]
    execute: Callable[[Any, Callable[[], dict]], int]
    server_args: tuple[str, ...] = ()


def _key_file_option(args: Sequence[str]) -> Optional[str]:
    """The file of a ``--key-file`` among ``robot-server`` arguments (argparse's forms: ``--key-file K``,
    ``--key-file=K`` and the unambiguous abbreviations ``--key``, ``--k``, ...; the last one wins), or None."""
    found = None
    for i, arg in enumerate(args):
        name, eq, value = arg.partition("=")
        if len(name) >= 3 and "--key-file".startswith(name):
            if eq:
                found = value
            elif i + 1 < len(args):
                found = args[i + 1]
    return found


def key_settings(components: Sequence[Any], server_args: Sequence[str]) -> tuple[tuple, tuple[str, ...]]:
    """The one key of a ``--with-server`` run: (``--set`` values for the HardwarePlants, extra server arguments).

    A key is named once, in either place: a HardwarePlant's ``key_file`` (in the scenario or
    ``--set plant.key_file=K``) is given to the server as ``--key-file``, and a
    ``--server-arg=--key-file=K`` is given to every HardwarePlant that names none. Where both
    name one, each keeps its own (a deliberately wrong key is a test of the link). HardwarePlants
    that name different files are bad input: one server has one key. components: the scenario's
    HardwarePlant components (``name``, ``parameter(name, default)``). The key file is read by
    the server and by each FMU, each with :func:`~.auth.load_key`'s checks (a regular file,
    16..4096 bytes, a warning when group or others may read it).
    """
    from ..core.errors import InputError

    named = {c.name: str(c.parameter("key_file", "") or "").strip() for c in components}
    files = sorted({f for f in named.values() if f})
    if len(files) > 1:
        listed = ", ".join(f"{n}.key_file = {f!r}" for n, f in named.items() if f)
        raise InputError(f"--with-server: the HardwarePlant components name different key files ({listed}); "
                         f"the local robot server has one key: name the same file in each (or one)")
    server_key = _key_file_option(server_args)
    key = files[0] if files else server_key
    if key is None:
        return (), ()
    where = (", ".join(f"{n}.key_file" for n, f in named.items() if f == key) if files
             else "--server-arg=--key-file")
    try:
        load_key(key)
    except KeyFileError as exc:
        raise InputError(f"--with-server: {where}: {exc}") from None
    sets = tuple((n, "key_file", key) for n, f in named.items() if not f)
    return sets, (() if server_key is not None else ("--key-file", key))


def run_with_server(run: ServerRun) -> int:
    """``ckc-fmu run SCENARIO --with-server [PROFILE]``: the run inside :func:`local_server`.

    The scenario is loaded once to find its HardwarePlant components (none: InputError) and
    the key they name (:func:`key_settings`: one key serves the server and the FMUs), then
    again, after the server started, with every HardwarePlant's ``host`` and ``port`` set to
    the local server's. The server is stopped as soon as the stepping ends, and its
    counters (datagrams dropped, duplicates, watchdog trips, ...) go into ``metrics.json``
    under ``robot_server``, also when the run fails or is interrupted; it is stopped on
    every other path out too (an error before the run, an interrupt, SIGTERM).
    """
    from ..core.errors import InputError, RunError

    scenario = run.load(())
    plants = [c for c in scenario.components if c.model == "HardwarePlant"]
    targets = [c.name for c in plants]
    if not targets:
        raise InputError(f"--with-server: scenario {scenario.file or scenario.name} has no HardwarePlant "
                         f"component to connect to a local robot server")
    key_sets, key_args = key_settings(plants, run.server_args)
    try:
        cm = local_server(run.profile, [*run.server_args, *key_args])
        srv = cm.__enter__()
    except LaunchError as exc:
        if getattr(exc, "returncode", None) == 2:  # the server refused its arguments: bad input
            raise InputError(f"--with-server / --server-arg: {exc}") from None
        raise RunError(str(exc)) from None
    running = [True]

    def stop_server() -> dict:
        """Stop the server (the first call), say its warnings, return its counters for metrics.json."""
        if running[0]:
            running[0] = False
            cm.__exit__(None, None, None)
            said = server_warnings(srv.log)
            if said:
                print("\n".join(said), file=sys.stderr, flush=True)
        return {"robot_server": srv.stats}

    try:
        sets = (tuple((n, "host", srv.host) for n in targets) + tuple((n, "port", srv.port) for n in targets)
                + key_sets)
        print(f"ckc-fmu run: local robot server ({run.profile}) on {srv.address}", flush=True)
        return run.execute(run.load(sets), stop_server)
    finally:
        stop_server()
