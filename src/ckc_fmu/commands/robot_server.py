"""``ckc-fmu robot-server``: the robot I/O server that backs the HardwarePlant FMU."""
from __future__ import annotations

import argparse
import importlib
import json
import logging
import math
import signal
import sys

from ..core.errors import InputError, RunError
from ..hardware.envelope import DEFAULT_MAX_FORCE, DEFAULT_MAX_SPEED, DEFAULT_STROKE_MARGIN
from .common import output_file


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser(
        "robot-server", help="the robot I/O server that backs HardwarePlant (emulator or a lab driver)",
        description="Serve a robot over the UDP robot I/O protocol (docs/protocol.md): the bundled emulator "
                    "(profiles 'ideal' = exactly the CkcPlant model, 'lab' = drive dynamics, friction, backlash, "
                    "LVDT noise; docs/hardware.md) or a data-acquisition driver class. Prints "
                    "'robot-server listening on HOST:PORT' once ready; stops on SIGTERM/SIGINT.")
    ap.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: loopback only)")
    ap.add_argument("--port", type=int, default=50870, help="UDP port (default 50870; 0 = pick a free port)")
    ap.add_argument("--backend", default="emulator",
                    help="'emulator' (default) or MODULE:CLASS of a RobotDriver subclass (no-argument constructor)")
    ap.add_argument("--profile", choices=("ideal", "lab"), default="ideal", help="emulator profile (default ideal)")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="override an emulator profile value, e.g. max_step=5e-4, coulomb=0.008,0.010 (repeatable)")
    ap.add_argument("--timing", choices=("any", "lockstep", "realtime"), default="any",
                    help="timing modes offered to clients (default any)")
    ap.add_argument("--watchdog", type=float, default=1.0,
                    help="watchdog time in s: a session silent for this long has its forces set to zero; the "
                         "default, and a cap no client can raise (default 1)")
    ap.add_argument("--drop-rate", type=float, default=0.0,
                    help="fault injection: drop this fraction of received and of sent datagrams (default 0)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the fault-injection RNG (default 0)")
    ap.add_argument("--key-file", metavar="FILE",
                    help="pre-shared key (>= 16 bytes): authenticate every datagram with HMAC-SHA256 "
                         "(docs/protocol.md); required to bind a non-loopback --host")
    ap.add_argument("--max-force", type=float, default=DEFAULT_MAX_FORCE, metavar="N",
                    help=f"safety envelope: saturate commanded forces to +-N newtons (default {DEFAULT_MAX_FORCE:g})")
    ap.add_argument("--stroke", metavar="MIN,MAX",
                    help=f"safety envelope: soft stroke limits in m; leaving them stops the robot (default: "
                         f"{1e3 * DEFAULT_STROKE_MARGIN:g} mm inside the robot's end stops)")
    ap.add_argument("--max-speed", type=float, default=DEFAULT_MAX_SPEED, metavar="V",
                    help=f"safety envelope: a link rate above V m/s stops the robot (default {DEFAULT_MAX_SPEED:g})")
    ap.add_argument("--rt-priority", type=int, default=0, metavar="N",
                    help="run the server at SCHED_FIFO priority N with locked memory (1..99; default 0: off); "
                         "if the OS refuses, one warning and the server runs on")
    ap.add_argument("--cpus", metavar="LIST", help="pin the server to these CPUs, e.g. 1 or 0-1 (default: any)")
    ap.add_argument("--duration", type=float, default=None, help="stop after this many seconds (default: run until stopped)")
    ap.add_argument("--stats", metavar="FILE", help="write the server's counters as JSON to FILE on exit")
    ap.add_argument("--quiet", action="store_true", help="log only warnings and errors")
    ap.set_defaults(func=run)


def _parse_value(text: str):
    parts = [s.strip() for s in text.split(",")]
    out = []
    for s in parts:
        if s.lower() in ("true", "false"):
            out.append(s.lower() == "true")
            continue
        try:
            out.append(int(s))
        except ValueError:
            out.append(float(s))
    return out[0] if len(out) == 1 else tuple(out)


def make_driver(backend: str, profile: str, params: list[str]):
    """The driver named by ``--backend`` (InputError naming the option on failure)."""
    if backend == "emulator":
        from ..hardware.emulator import make_emulator
        overrides = {}
        for item in params:
            name, sep, value = item.partition("=")
            if not sep:
                raise InputError(f"--param {item!r}: expected NAME=VALUE")
            try:
                overrides[name.strip()] = _parse_value(value)
            except ValueError:
                raise InputError(f"--param {item!r}: {value!r} is not a number or a comma-separated pair") from None
        try:
            return make_emulator(profile, **overrides)
        except (ValueError, TypeError) as exc:
            raise InputError(f"--param: {exc}") from None
    if params:
        raise InputError("--param applies to the emulator backend only")
    module, sep, cls = backend.partition(":")
    if not sep:
        raise InputError(f"--backend {backend!r}: expected 'emulator' or MODULE:CLASS")
    try:
        driver = getattr(importlib.import_module(module), cls)()
    except Exception as exc:
        raise InputError(f"--backend {backend!r}: cannot create the driver ({type(exc).__name__}: {exc})") from None
    from ..hardware.driver import RobotDriver
    if not isinstance(driver, RobotDriver):
        raise InputError(f"--backend {backend!r}: {cls} is not a ckc_fmu.hardware.driver.RobotDriver")
    return driver


def make_envelope(args: argparse.Namespace, params):
    """The safety envelope of ``--max-force``, ``--stroke``, ``--max-speed`` (InputError naming the option)."""
    from ..hardware.envelope import Envelope
    env = Envelope.default(params)
    lo, hi = env.stroke_min, env.stroke_max
    if args.stroke:
        try:
            lo, hi = (float(x) for x in args.stroke.split(","))
        except ValueError:
            raise InputError(f"--stroke {args.stroke!r}: expected MIN,MAX in m, e.g. 0.71,1.09") from None
    try:
        return Envelope(args.max_force, lo, hi, args.max_speed)
    except ValueError as exc:
        raise InputError(f"--max-force / --stroke / --max-speed: {exc}") from None


def load_server_key(path):
    """The key of ``--key-file`` (None without one; InputError naming the file)."""
    if not path:
        return None
    from ..hardware.auth import KeyFileError, load_key
    try:
        return load_key(path, warn=lambda text: print(f"robot-server: warning: {text}", file=sys.stderr, flush=True))
    except KeyFileError as exc:
        raise InputError(f"--key-file: {exc}") from None


def scheduling(args: argparse.Namespace):
    """The checked ``--rt-priority`` and ``--cpus`` (InputError naming them)."""
    from ..hardware.realtime import check_priority, parse_cpus
    try:
        return check_priority(args.rt_priority), (parse_cpus(args.cpus) if args.cpus else None)
    except ValueError as exc:
        raise InputError(f"--rt-priority / --cpus: {exc}") from None


def apply_scheduling(priority: int, cpus) -> None:
    """Ask the OS for the scheduling; one warning on stderr for what it refuses."""
    from ..hardware.realtime import apply_rt_priority
    for warning in apply_rt_priority(priority, cpus):
        print(f"robot-server: warning: {warning}", file=sys.stderr, flush=True)


def _write_stats(args: argparse.Namespace, stats: dict) -> None:
    if args.stats:
        try:
            with open(args.stats, "w") as fh:
                json.dump(stats, fh, indent=1)
        except OSError as exc:
            raise InputError(f"--stats {args.stats}: cannot write the counters ({exc.strerror or exc})") from None
    if not args.quiet:
        print("robot-server stopped: " + ", ".join(f"{k} {v}" for k, v in stats.items()
                                                   if isinstance(v, int) and not isinstance(v, bool)), flush=True)


def run(args: argparse.Namespace) -> int:
    from ..hardware.envelope import describe
    from ..hardware.realtime import current_policy
    from ..hardware.driver import DriverFault
    from ..hardware.config import ServerConfig
    from ..hardware.server import RobotServer

    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO, stream=sys.stderr,
                        format="robot-server: %(levelname)s: %(message)s")
    if not (0 <= args.port < 65536):
        raise InputError(f"--port {args.port}: expected 0..65535")
    if args.duration is not None and not (args.duration > 0.0 and math.isfinite(args.duration)):
        raise InputError(f"--duration {args.duration}: expected a positive finite time in s")
    if args.stats:
        output_file(args.stats, "--stats")
    key = load_server_key(args.key_file)
    priority, cpus = scheduling(args)
    driver = make_driver(args.backend, args.profile, args.param)
    envelope = make_envelope(args, driver.params)
    modes = ("lockstep", "realtime") if args.timing == "any" else (args.timing,)
    try:
        server = RobotServer(driver, ServerConfig(host=args.host, port=args.port, watchdog=args.watchdog, modes=modes,
                                                  drop_rate=args.drop_rate, seed=args.seed, key=key,
                                                  envelope=envelope))
    except ValueError as exc:
        raise InputError(str(exc)) from None
    try:
        server.open()
    except OSError as exc:
        raise InputError(f"--host {args.host} --port {args.port}: cannot bind ({exc})") from None
    except DriverFault as exc:
        raise RunError(f"backend {driver.name}: cannot open the robot's I/O: {exc}") from None

    def _stop(signum, frame):
        server.stop()

    try:
        with server:
            signal.signal(signal.SIGTERM, _stop)
            signal.signal(signal.SIGINT, _stop)
            apply_scheduling(priority, cpus)
            host, port = server.address
            print(f"robot-server listening on {host}:{port} (backend {driver.name}, timing {', '.join(modes)}, "
                  f"watchdog {args.watchdog:g} s (cap), {'authenticated' if key else 'unauthenticated'}; envelope: "
                  f"{describe(envelope)}; scheduling {current_policy()})", flush=True)
            server.serve(duration=args.duration)
    finally:
        stats = server.stats()
        stats["scheduling"] = current_policy()
        _write_stats(args, stats)
    return 0
