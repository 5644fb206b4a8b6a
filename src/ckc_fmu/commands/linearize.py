"""``ckc-fmu linearize [--at L1,L2] [--json]``: A, B, C of the linearized plant."""
from __future__ import annotations

import argparse
import json

from ..core.errors import InputError
from .common import parse_floats


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("linearize", help="A, B, C of the linearized plant at a configuration (default home)",
                        description="Linearize the manipulator dynamics (eqs. 12-15) about a configuration "
                                    "held still by gravity compensation; print A, B, C.")
    ap.add_argument("--at", metavar="L1,L2", help="link lengths in metres (default: home, 0.838,0.859)")
    ap.add_argument("--json", action="store_true", help="print {'at': [l1, l2], 'A': ..., 'B': ..., 'C': ...}")
    ap.set_defaults(func=run)


def format_matrix(name: str, m) -> str:
    rows = [" ".join(f"{v:10.4f}" for v in row) for row in m]
    pad = " " * (len(name) + 3)
    return "\n".join((f"{name} = [" if i == 0 else pad) + r + ("]" if i == len(rows) - 1 else "")
                     for i, r in enumerate(rows))


def run(args: argparse.Namespace) -> int:
    from ..core.kinematics import forward
    from ..analysis.linearize import linearize
    from ..core.params import REPORT

    p = REPORT
    l1, l2 = parse_floats(args.at, 2, "--at", "L1,L2 in metres") if args.at else p.home
    try:
        x, y = forward(l1, l2, p)
        a, b, c = linearize(l1, l2, p)
    except ValueError as exc:
        raise InputError(f"--at {l1:g},{l2:g}: {exc}") from None
    if args.json:
        print(json.dumps({"at": [l1, l2], "A": a.tolist(), "B": b.tolist(), "C": c.tolist()}))
        return 0
    print(f"Linearization at l1 = {l1:.4f} m, l2 = {l2:.4f} m (gripper x = {x:.5f} m, y = {y:.5f} m)")
    print("state z = (l1, l2, l1dot, l2dot) [m, m/s], input F = (F1, F2) [N], output W = (l1, l2) [m]\n")
    for name, m in (("A", a), ("B", b), ("C", c)):
        print(format_matrix(name, m) + "\n")
    return 0
