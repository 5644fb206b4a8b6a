"""``ckc-fmu robot-server``: the robot I/O server that backs the HardwarePlant FMU."""
from __future__ import annotations

import argparse
import importlib
import json
import logging
import math
import signal
import sys

from ..core.errors import InputError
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
                    help="default watchdog time in s: no command for this long sets the forces to zero (default 1)")
    ap.add_argument("--drop-rate", type=float, default=0.0,
                    help="fault injection: drop this fraction of received and of sent datagrams (default 0)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the fault-injection RNG (default 0)")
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


def run(args: argparse.Namespace) -> int:
    from ..hardware.server import RobotServer

    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO, stream=sys.stderr,
                        format="robot-server: %(levelname)s: %(message)s")
    if not (0 <= args.port < 65536):
        raise InputError(f"--port {args.port}: expected 0..65535")
    if args.duration is not None and not (args.duration > 0.0 and math.isfinite(args.duration)):
        raise InputError(f"--duration {args.duration}: expected a positive finite time in s")
    if args.stats:
        output_file(args.stats, "--stats")
    driver = make_driver(args.backend, args.profile, args.param)
    modes = ("lockstep", "realtime") if args.timing == "any" else (args.timing,)
    try:
        server = RobotServer(driver, host=args.host, port=args.port, watchdog=args.watchdog, modes=modes,
                             drop_rate=args.drop_rate, seed=args.seed)
    except OSError as exc:
        raise InputError(f"--host {args.host} --port {args.port}: cannot bind ({exc})") from None
    except ValueError as exc:
        raise InputError(str(exc)) from None

    def _stop(signum, frame):
        server.stop()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    host, port = server.address
    print(f"robot-server listening on {host}:{port} (backend {driver.name}, timing {', '.join(modes)}, "
          f"watchdog {args.watchdog:g} s)", flush=True)
    try:
        server.serve(duration=args.duration)
    finally:
        stats = server.stats()
        if args.stats:
            try:
                with open(args.stats, "w") as fh:
                    json.dump(stats, fh, indent=1)
            except OSError as exc:
                raise InputError(f"--stats {args.stats}: cannot write the counters ({exc.strerror or exc})") from None
        if not args.quiet:
            print("robot-server stopped: " + ", ".join(f"{k} {v}" for k, v in stats.items()
                                                       if isinstance(v, int)), flush=True)
    return 0
