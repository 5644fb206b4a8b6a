"""``ckc-fmu animate RUN_DIR``: the mechanism moving, from a run folder (GIF, or MP4 with ffmpeg).

Exit status 0 on success; 2 for bad input (not a run folder, a CSV without the plant's
columns, an output that cannot be written, an unknown suffix), one line naming the path.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..core.errors import InputError
from .common import output_file


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("animate", help="animate a run: the mechanism moving (GIF, or MP4 with ffmpeg)",
                        description="Draw the mechanism of a run folder (written by 'ckc-fmu run') to scale, "
                                    "frame by frame from results.csv, with the robot constants and the path "
                                    "recorded with the run: actuators shaded by the stroke they use, force "
                                    "arrows, the desired path and the travelled trace, and a millimetre zoom "
                                    "on the gripper. See docs/viewer.md.")
    ap.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (results.csv + metrics.json)")
    ap.add_argument("-o", "--out", metavar="FILE",
                    help="output file, .gif (pillow) or .mp4 (needs ffmpeg on the PATH); "
                         "default RUN_DIR/animation.gif")
    ap.add_argument("--fps", type=float, default=25.0, metavar="N", help="frames per second of playback "
                    "(default 25; at most 50 for a GIF)")
    ap.add_argument("--speed", type=float, default=1.0, metavar="X",
                    help="simulated seconds per played second (default 1: real time; 0.1: ten times slower)")
    ap.add_argument("--trail", type=float, default=None, metavar="S",
                    help="show the last S seconds of the travelled trace (default: all of it)")
    ap.set_defaults(func=run)


def writable(path: Path, option: str) -> Path:
    """``path`` as a file that can be written (its folder created); InputError naming ``option`` otherwise."""
    path = output_file(path, option)
    target = path if path.exists() else path.parent
    if not os.access(target, os.W_OK):
        raise InputError(f"{option} {path}: cannot be written (permission denied)")
    return path


def run(args: argparse.Namespace) -> int:
    from ..analysis import animate, rundir
    from ..export.build.versions import resolve_model

    out = Path(args.out) if args.out else Path(args.run_dir) / "animation.gif"
    if args.trail is not None and not args.trail >= 0:
        raise InputError(f"--trail {args.trail!r}: expected a duration >= 0 s")
    animate.format_of(out)
    run_ = rundir.load(args.run_dir, resolve_model)
    writable(out, "-o")
    a = animate.animate(run_, out, fps=args.fps, speed=args.speed, trail=args.trail)
    played = a.frames * a.delay_ms / 1000.0
    print(f"ckc-fmu animate: wrote {a.path} ({a.format}, {a.frames} frame{'s' if a.frames != 1 else ''} of {a.delay_ms:g} ms = {played:.2f} s, "
          f"{a.size[0]}x{a.size[1]} px, {a.path.stat().st_size / 1e6:.2f} MB)")
    print(f"  robot constants and path from {run_.source}")
    if a.kinematics_gap > 1e-6:
        print(f"  note: the drawn gripper (forward kinematics of the recorded l1, l2) is up to "
              f"{a.kinematics_gap * 1e3:.3g} mm from the recorded x, y: these constants are not quite the plant's")
    return 0
