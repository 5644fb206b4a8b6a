"""The report's Fig. 2 controller: cartesian errors -> J^-1 -> PD -> actuator forces, sampled.

At each sample instant the controller reads the measured link lengths (the LVDT signals),
computes the measured gripper position by forward kinematics, the measured velocity by a
backward difference of the measured positions (as the report's data acquisition did),
maps the cartesian position and velocity errors to joint errors through J^-1 of the
measured configuration and holds

    F = P J^-1 (p_d - p) + D J^-1 (v_d - v)    [+ G(l) with gravity feed-forward]

until the next sample (zero-order hold). P = diag(kp1, kp2) [N/m], D = diag(kd1, kd2) [N s/m].

Timing semantics of :class:`CartesianPD` (the FMU inherits them):

* Sample instants are ``t_k = t0 + k * T`` (T = ``sample_period``), counted by an integer k.
* :meth:`CartesianPD.output` is called at a communication point t with the inputs present
  at that point. If a sample instant lies in ``(t_prev_sample, t]`` (within a relative
  tolerance of 1e-9 T) the law samples *now*, with these inputs: the force then uses the
  measurement of time t (zero added delay when the master sets the inputs of time t
  before reading the outputs). Otherwise the held force is returned.
* Velocity: ``v = (p_now - p_prev) / (t_now - t_prev)`` over the actual times of the two
  latest samples. At the first sample there is no previous one and v = 0.
* If the communication step is longer than T, the controller can only sample at
  communication points: one sample per point, the difference quotient uses the real
  interval, and :attr:`CartesianPD.missed_samples` counts the instants it could not take.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Optional

from .dynamics import _gravity
from .errors import NonFiniteError, ParameterError
from .gain_schedule import schedule_from_parameters
from .kinematics import check_lengths, forward_checked, jacobian_checked
from .params import REPORT_GAINS, RobotParams

#: gains(l1, l2) -> (kp1, kp2, kd1, kd2): a gain schedule over the measured configuration.
GainSchedule = Callable[[float, float], tuple[float, float, float, float]]

#: the CartesianPD parameters that give the gain schedule's design poles (per-axis wn [rad/s], zeta [1])
SCHEDULE_POLES = ("schedule_wn1", "schedule_wn2", "schedule_zeta1", "schedule_zeta2")


@dataclass(frozen=True)
class PDGains:
    """Diagonal PD gains: kp1, kp2 [N/m], kd1, kd2 [N s/m]. Defaults: the report's."""

    kp1: float = REPORT_GAINS[0]
    kp2: float = REPORT_GAINS[1]
    kd1: float = REPORT_GAINS[2]
    kd2: float = REPORT_GAINS[3]

    def __post_init__(self) -> None:
        for name in ("kp1", "kp2", "kd1", "kd2"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ParameterError(f"gain {name} must be a finite non-negative number, got {v!r}")
        object.__setattr__(self, "_tuple", (self.kp1, self.kp2, self.kd1, self.kd2))  # read at every sample

    def astuple(self) -> tuple[float, float, float, float]:
        return self._tuple


def pd_force(p: RobotParams, gains: tuple[float, float, float, float],
             x_d: float, y_d: float, vx_d: float, vy_d: float,
             x: float, y: float, vx: float, vy: float, l1: float, l2: float,
             gravity_feedforward: bool = False) -> tuple[float, float]:
    """Forces F1, F2 [N] of the Fig. 2 law for one sample.

    x_d, y_d, x, y : float [m]; vx_d, vy_d, vx, vy : float [m/s]; l1, l2 : float [m] (the
    measured configuration, whose J^-1 maps the cartesian errors to joint errors).
    """
    return _pd_force(p, gains, x_d, y_d, vx_d, vy_d, x, y, vx, vy, l1, l2,
                     check_lengths(l1, l2, p, stroke=False), gravity_feedforward)


def _pd_force(p: RobotParams, gains: tuple[float, float, float, float],
              x_d: float, y_d: float, vx_d: float, vy_d: float,
              x: float, y: float, vx: float, vy: float, l1: float, l2: float, q: float,
              gravity_feedforward: bool) -> tuple[float, float]:
    """:func:`pd_force` for a configuration already checked, whose q [m^2] is known."""
    j11, j12, j21, j22 = jacobian_checked(l1, l2, q, p.d)
    det = j11 * j22 - j12 * j21   # = -2 l1 l2 / q
    ex, ey = x_d - x, y_d - y
    evx, evy = vx_d - vx, vy_d - vy
    kp1, kp2, kd1, kd2 = gains
    f1 = kp1 * (j22 * ex - j12 * ey) / det + kd1 * (j22 * evx - j12 * evy) / det
    f2 = kp2 * (-j21 * ex + j11 * ey) / det + kd2 * (-j21 * evx + j11 * evy) / det
    if gravity_feedforward:
        g1, g2 = _gravity(l1, l2, q, p.d, p.m1, p.m, p.lm, p.g)
        f1 += g1
        f2 += g2
    return (f1, f2)


class CartesianPD:
    """The sampled Fig. 2 controller with its hold and differentiation state.

    p : RobotParams; gains : PDGains; sample_period : float [s];
    force_limit : float [N] (each |Fi| is clipped to it; 0 means no limit);
    gravity_feedforward : bool (add G(l) of the measured configuration, off in the report);
    schedule : optional GainSchedule replacing the fixed gains by gains(l1, l2) at each sample.
    """

    def __init__(self, p: RobotParams, gains: PDGains = PDGains(), sample_period: float = 1e-3,
                 force_limit: float = 0.0, gravity_feedforward: bool = False,
                 schedule: Optional[GainSchedule] = None, t0: float = 0.0) -> None:
        if not (isinstance(sample_period, (int, float)) and sample_period > 0.0 and math.isfinite(sample_period)):
            raise ParameterError(f"sample_period must be a positive finite time in s, got {sample_period!r}")
        if not (isinstance(force_limit, (int, float)) and force_limit >= 0.0):
            raise ParameterError(f"force_limit must be >= 0 N (0 = no limit), got {force_limit!r}")
        self.p = p
        self.gains = gains
        self.sample_period = float(sample_period)
        self.force_limit = float(force_limit)
        self.gravity_feedforward = bool(gravity_feedforward)
        self.schedule = schedule
        self.reset(t0)

    @classmethod
    def from_parameters(cls, v: Mapping[str, Any], t0: float = 0.0) -> "CartesianPD":
        """The law of the CartesianPD FMU's parameters v (every parameter of its interface table).

        v maps each name of the table to its value: the robot constants, kp1, kp2, kd1, kd2,
        sample_period, force_limit, gravity_feedforward, gain_schedule and the schedule's
        design poles schedule_wn1, schedule_wn2, schedule_zeta1, schedule_zeta2 (all four NaN:
        the poles of the fixed gains at home). The FMU and the reference simulation both build
        their law here, so the two honour the same parameters.
        """
        robot = RobotParams.from_parameters(v)
        gains = PDGains(v["kp1"], v["kp2"], v["kd1"], v["kd2"])
        poles = tuple(v[n] for n in SCHEDULE_POLES)   # read even when unused: a bad key fails here
        schedule = schedule_from_parameters(robot, gains.astuple(), *poles) if v["gain_schedule"] else None
        return cls(robot, gains, v["sample_period"], v["force_limit"], v["gravity_feedforward"],
                   schedule=schedule, t0=t0)

    def reset(self, t0: float = 0.0) -> None:
        """Forget all samples; the first sample instant is t0 [s]."""
        self.t0 = float(t0)
        self.k_next = 0            # index of the next sample instant t0 + k T
        self.samples = 0           # samples taken
        self.missed_samples = 0    # sample instants skipped because communication steps were longer than T
        self.t_last = math.nan     # time of the latest sample [s]
        self.x = math.nan          # measured position at the latest sample [m]
        self.y = math.nan
        self.vx = 0.0              # measured velocity at the latest sample [m/s]
        self.vy = 0.0
        self.f1 = 0.0              # held forces [N]
        self.f2 = 0.0

    def due(self, t: float) -> bool:
        """True if a sample instant lies at or before t [s] and has not been taken."""
        return t >= self.t0 + (self.k_next - 1e-9) * self.sample_period

    def output(self, t: float, x_d: float, y_d: float, vx_d: float, vy_d: float,
               l1: float, l2: float) -> tuple[float, float]:
        """Held forces (F1, F2) [N] at communication point t [s], sampling first if one is due."""
        if self.due(t):
            self.sample(t, x_d, y_d, vx_d, vy_d, l1, l2)
        return (self.f1, self.f2)

    def sample(self, t: float, x_d: float, y_d: float, vx_d: float, vy_d: float, l1: float, l2: float) -> None:
        """Take one sample at time t [s] from the measured l1, l2 [m] and the set-point."""
        p = self.p
        q = check_lengths(l1, l2, p, stroke=False)  # typed error naming the configuration
        x, y = forward_checked(l1, l2, q, p.d)
        if self.samples:
            dt = t - self.t_last
            vx, vy = (x - self.x) / dt, (y - self.y) / dt
        else:
            vx = vy = 0.0
        schedule = self.schedule
        gains = schedule(l1, l2) if schedule is not None else self.gains.astuple()
        f1, f2 = _pd_force(p, gains, x_d, y_d, vx_d, vy_d, x, y, vx, vy, l1, l2, q, self.gravity_feedforward)
        if not (math.isfinite(f1) and math.isfinite(f2)):
            raise NonFiniteError(f"controller force is not finite at t={t:.6g} s: F1={f1!r} N, F2={f2!r} N "
                                 f"(inputs x_d={x_d!r}, y_d={y_d!r}, vx_d={vx_d!r}, vy_d={vy_d!r}, l1={l1!r}, l2={l2!r})")
        lim = self.force_limit
        if lim > 0.0:
            f1 = min(lim, max(-lim, f1))
            f2 = min(lim, max(-lim, f2))
        k_now = math.floor((t - self.t0) / self.sample_period + 1e-9)
        if k_now > self.k_next:
            self.missed_samples += k_now - self.k_next
        self.k_next = k_now + 1
        self.samples += 1
        self.t_last, self.x, self.y, self.vx, self.vy = t, x, y, vx, vy
        self.f1, self.f2 = f1, f2

    def get_state(self) -> tuple:
        """Everything that determines future outputs (for FMU state save/restore)."""
        return (self.t0, self.k_next, self.samples, self.missed_samples, self.t_last,
                self.x, self.y, self.vx, self.vy, self.f1, self.f2)

    def set_state(self, state: tuple) -> None:
        (self.t0, self.k_next, self.samples, self.missed_samples, self.t_last,
         self.x, self.y, self.vx, self.vy, self.f1, self.f2) = state
