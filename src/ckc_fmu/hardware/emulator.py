"""The emulator backend of the robot I/O server: a simulated robot behind the driver interface.

Two profiles (``docs/hardware.md`` documents and justifies every value):

``ideal``
    exactly the CkcPlant model: :func:`ckc_fmu.core.dynamics.make_rhs` integrated by
    :func:`ckc_fmu.core.integrator.advance` with the same ``max_step`` semantics (a step h is cut
    into ``ceil(h / max_step)`` RK4 sub-steps, force held). In lock-step it reproduces
    CkcPlant bit for bit; the reading is the exact state.
``lab``
    the report's evaluation (b): per actuator a DC motor in a voltage-mode amplifier
    (armature inductance, back-EMF), a ball screw (lead, reflected rotor inertia, viscous
    and Coulomb friction), backlash between nut and link with a finite axial stiffness,
    non-identical actuators, and LVDTs read by a data-acquisition system at a set rate
    with noise, offsets and quantization. All values are fields of :class:`LabProfile`.

Timing: in lock-step the server calls :meth:`Emulator.step` once per command. In real
time the physics follows the wall clock: every call catches the model up to ``clock()``
in ticks of ``1/sample_rate`` (the force changes at the tick after the command arrives;
the reading is the latest tick's sample). The clock starts at the session's first command
(until then the emulated robot is held still, as on its brakes). One catch-up computes at most
:data:`MAX_CATCH_UP` of physics and spends at most :data:`CATCH_UP_BUDGET` of wall-clock time:
on a CPU that cannot keep up the robot's time falls behind the wall clock (counted in ``lag``,
warned once) rather than the server's replies.
"""
from __future__ import annotations

import logging
import math
import random
import time as _time
from dataclasses import dataclass, fields, replace
from typing import Callable, Optional

from ..core.dynamics import make_rhs
from ..core.errors import CkcError
from ..core.integrator import advance, substeps
from ..core.params import REPORT, RobotParams
from .driver import DriverFault, Reading, RobotDriver

log = logging.getLogger("ckc_fmu.hardware.emulator")

MAX_CATCH_UP = 0.05     #: [s] of real-time physics one catch-up computes at most (the rest is given up, as lag)
CATCH_UP_BUDGET = 5e-3  #: [s] of wall-clock time one catch-up spends at most before giving the rest up


# --------------------------------------------------------------------------------------------
# profiles

@dataclass(frozen=True)
class IdealProfile:
    """The CkcPlant model. max_step [s], coriolis (bool), sample_rate [Hz] (real-time tick),
    l0 [m] and v0 [m/s]: initial lengths (None = home) and rates."""

    max_step: float = 1e-3
    coriolis: bool = True
    sample_rate: float = 1000.0
    l0: Optional[tuple[float, float]] = None
    v0: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("max_step", "sample_rate"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0.0 and math.isfinite(v)):
                raise ValueError(f"ideal profile {name} must be a positive finite number, got {v!r}")


@dataclass(frozen=True)
class LabProfile:
    """Drive, transmission and sensor assumptions of the ``lab`` profile (per actuator: 2-tuples).

    Electrical (voltage-mode amplifier, permanent-magnet DC motor):
    torque_constant [N m/A] (= back-EMF constant [V s/rad] in SI), resistance [ohm],
    inductance [H], force_limit [N] (command clip: the amplifier's voltage limit).
    The driver scales a force command into a voltage with actuator 1's nominal constants,
    so a different actuator 2 turns the same command into a different force.

    Mechanical: lead [m/rev] of the ball screw, rotor_inertia [kg m^2] (motor rotor + screw
    + coupling, reflected to the nut as ``J (2 pi / lead)^2``), efficiency [1], viscous
    [N m s/rad] and coulomb [N m] friction at the motor shaft, friction_smoothing [m/s]
    (Coulomb friction is ``Fc tanh(v / smoothing)``), backlash [m] (total play between nut
    and link), stiffness [N/m] and contact_damping [N s/m] of the nut-link contact.

    Sensors: lvdt_noise [m] (1 sigma, Gaussian), lvdt_span [m] and adc_bits (quantization
    step ``span / 2**bits``), lvdt_offset [m] (calibration error), daq_rate [Hz] (the
    data-acquisition rate), rate_window [s] (l_dot is the difference quotient of the
    samples this far apart).

    Numerics: max_step [s] (RK4 sub-step), seed (the sensor-noise RNG).
    Initial state: l0 [m] (None = home); the drive starts in contact, holding gravity.
    """

    torque_constant: tuple[float, float] = (0.043, 0.040)
    resistance: tuple[float, float] = (2.0, 2.0)
    inductance: tuple[float, float] = (2.0e-3, 2.0e-3)
    force_limit: tuple[float, float] = (300.0, 300.0)
    lead: tuple[float, float] = (5.08e-3, 5.08e-3)
    rotor_inertia: tuple[float, float] = (2.1e-5, 2.1e-5)
    efficiency: tuple[float, float] = (0.9, 0.9)
    viscous: tuple[float, float] = (1.0e-5, 1.0e-5)
    coulomb: tuple[float, float] = (0.008, 0.010)
    friction_smoothing: float = 2e-4
    backlash: tuple[float, float] = (0.10e-3, 0.15e-3)
    stiffness: tuple[float, float] = (2.0e6, 2.0e6)
    contact_damping: tuple[float, float] = (400.0, 400.0)
    lvdt_noise: tuple[float, float] = (0.03e-3, 0.03e-3)
    lvdt_span: float = 0.4
    adc_bits: int = 12
    lvdt_offset: tuple[float, float] = (0.0, 0.0)
    daq_rate: float = 1000.0
    rate_window: float = 0.05
    max_step: float = 2e-4
    seed: int = 0
    l0: Optional[tuple[float, float]] = None

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("l0",) and v is None:
                continue
            vals = v if isinstance(v, tuple) else (v,)
            if f.name in ("seed", "adc_bits"):
                if not all(isinstance(x, int) and x >= 0 for x in vals):
                    raise ValueError(f"lab profile {f.name} must be a non-negative integer, got {v!r}")
                continue
            if isinstance(v, tuple) and len(v) != 2:
                raise ValueError(f"lab profile {f.name} needs one value per actuator (2), got {v!r}")
            if not all(isinstance(x, (int, float)) and math.isfinite(x) for x in vals):
                raise ValueError(f"lab profile {f.name} must be finite numbers, got {v!r}")
            positive = f.name in ("torque_constant", "resistance", "inductance", "force_limit", "lead",
                                  "rotor_inertia", "efficiency", "friction_smoothing", "stiffness",
                                  "lvdt_span", "daq_rate", "max_step")
            if positive and not all(x > 0 for x in vals):
                raise ValueError(f"lab profile {f.name} must be positive, got {v!r}")
            if f.name not in ("lvdt_offset",) and not all(x >= 0 for x in vals):
                raise ValueError(f"lab profile {f.name} must be non-negative, got {v!r}")

    # derived per-actuator quantities --------------------------------------------------------
    def ratio(self, i: int) -> float:
        """Transmission ratio r = 2 pi / lead [rad/m]."""
        return 2.0 * math.pi / self.lead[i]

    def reflected_mass(self, i: int) -> float:
        """Rotor inertia reflected to the nut, J r^2 [kg]."""
        return self.rotor_inertia[i] * self.ratio(i) ** 2

    def back_emf_damping(self, i: int) -> float:
        """Viscous damping of the voltage-mode drive, eta K^2 r^2 / R [N s/m]."""
        return self.efficiency[i] * self.torque_constant[i] ** 2 * self.ratio(i) ** 2 / self.resistance[i]

    def viscous_damping(self, i: int) -> float:
        """Mechanical viscous friction reflected to the nut, b r^2 [N s/m]."""
        return self.viscous[i] * self.ratio(i) ** 2

    def coulomb_force(self, i: int) -> float:
        """Coulomb friction reflected to the nut, tau_c r [N]."""
        return self.coulomb[i] * self.ratio(i)

    def command_gain(self, i: int) -> float:
        """Force produced per newton commanded (driver scaled with actuator 1's constants) [1]."""
        k0, r0, e0, p0 = self.torque_constant[0], self.resistance[0], self.efficiency[0], self.ratio(0)
        return (self.efficiency[i] * self.torque_constant[i] * self.ratio(i) / self.resistance[i]) / (e0 * k0 * p0 / r0)

    def electrical_time_constant(self, i: int) -> float:
        """L / R [s]."""
        return self.inductance[i] / self.resistance[i]

    def resolution(self) -> float:
        """LVDT quantization step [m]."""
        return self.lvdt_span / (2 ** self.adc_bits)


PROFILES = ("ideal", "lab")


# --------------------------------------------------------------------------------------------
# models: reset(), t, advance(h, f1, f2), reading()

def _wrap(exc: Exception, t: float) -> DriverFault:
    return DriverFault(f"emulated robot fault at t={t:.6g} s: {exc}")


class IdealModel:
    """CkcPlant's model: state z = (l1, l2, l1_dot, l2_dot), RK4 via integrator.advance."""

    def __init__(self, p: RobotParams = REPORT, profile: IdealProfile = IdealProfile()) -> None:
        self.p, self.profile = p, profile
        self.rhs = make_rhs(p, profile.coriolis)
        self.reset()

    def reset(self) -> None:
        l0 = self.profile.l0 or self.p.home
        self.z = (float(l0[0]), float(l0[1]), float(self.profile.v0[0]), float(self.profile.v0[1]))
        self.t = 0.0
        self.n = 0

    def advance(self, h: float, f1: float, f2: float) -> None:
        try:
            self.z = advance(self.rhs, self.z, f1, f2, h, self.profile.max_step)
        except (CkcError, ValueError, ArithmeticError) as exc:
            raise _wrap(exc, self.t) from None
        self.n += 1
        self.t += h

    def reading(self) -> Reading:
        return Reading(self.t, *self.z)


class LabModel:
    """Two drive trains and two links: state (l1, l2, v1, v2, s1, s2, w1, w2, Fm1, Fm2).

    l, v: link length [m] and rate [m/s] (the load); s, w: nut position [m] and rate [m/s]
    (the drive side, s = l when the backlash gap is centred); Fm: motor force at the nut [N].

        m1 l''  = Fk - G(l) - H(l, l')
        mr s''  = Fm - (b r^2 + 0) s' - Fc tanh(s'/vs) - Fk
        tau Fm' = g Fcmd - b_emf s' - Fm
        Fk      = k dz(s - l) + c (s' - l')  while in contact (dead zone of width backlash)
    """

    def __init__(self, p: RobotParams = REPORT, profile: LabProfile = LabProfile()) -> None:
        self.p, self.profile = p, profile
        pr = profile
        self._mr = tuple(pr.reflected_mass(i) for i in (0, 1))
        self._bv = tuple(pr.viscous_damping(i) for i in (0, 1))
        self._be = tuple(pr.back_emf_damping(i) for i in (0, 1))
        self._fc = tuple(pr.coulomb_force(i) for i in (0, 1))
        self._gain = tuple(pr.command_gain(i) for i in (0, 1))
        self._tau = tuple(pr.electrical_time_constant(i) for i in (0, 1))
        self._half = tuple(0.5 * b for b in pr.backlash)
        self._rhs_plant = make_rhs(p, True)  # link side: m1 l'' = F - G - H with F = Fk
        self._dt_daq = 1.0 / pr.daq_rate
        self._window = max(1, int(round(pr.rate_window * pr.daq_rate)))
        self._q = pr.resolution()
        self.reset()

    def reset(self) -> None:
        pr, p = self.profile, self.p
        l0 = pr.l0 or p.home
        l1, l2 = float(l0[0]), float(l0[1])
        # start in contact, the nut holding gravity: the link pulls the nut by G (G < 0 extends)
        _, _, a1, a2 = self._rhs_plant(l1, l2, 0.0, 0.0, 0.0, 0.0)
        g1, g2 = -a1 * p.m1, -a2 * p.m1          # G(l) [N]
        s1 = l1 + math.copysign(self._half[0] + abs(g1) / pr.stiffness[0], g1) if g1 else l1
        s2 = l2 + math.copysign(self._half[1] + abs(g2) / pr.stiffness[1], g2) if g2 else l2
        self.x = [l1, l2, 0.0, 0.0, s1, s2, 0.0, 0.0, g1, g2]
        self.t = 0.0
        self.n_daq = 0
        self.rng = random.Random(pr.seed)
        self.history: list[tuple[float, float, float]] = []
        self._sample()

    # -- physics --------------------------------------------------------------------------
    def _deriv(self, x: list, c1: float, c2: float) -> list:
        l1, l2, v1, v2, s1, s2, w1, w2, fm1, fm2 = x
        out = [v1, v2, 0.0, 0.0, w1, w2, 0.0, 0.0, 0.0, 0.0]
        fk = [0.0, 0.0]
        for i, (l, v, s, w) in enumerate(((l1, v1, s1, w1), (l2, v2, s2, w2))):
            e = s - l
            half = self._half[i]
            if e > half:
                f = self.profile.stiffness[i] * (e - half) + self.profile.contact_damping[i] * (w - v)
                fk[i] = f if f > 0.0 else 0.0
            elif e < -half:
                f = self.profile.stiffness[i] * (e + half) + self.profile.contact_damping[i] * (w - v)
                fk[i] = f if f < 0.0 else 0.0
        _, _, a1, a2 = self._rhs_plant(l1, l2, v1, v2, fk[0], fk[1])
        out[2], out[3] = a1, a2
        vs = self.profile.friction_smoothing
        for i, (w, fm, cmd) in enumerate(((w1, fm1, c1), (w2, fm2, c2))):
            friction = self._bv[i] * w + self._fc[i] * math.tanh(w / vs)
            out[6 + i] = (fm - friction - fk[i]) / self._mr[i]
            out[8 + i] = (self._gain[i] * cmd - self._be[i] * w - fm) / self._tau[i]
        return out

    def _rk4(self, h: float, c1: float, c2: float) -> None:
        n = substeps(h, self.profile.max_step)
        dt = h / n
        x = self.x
        d = self._deriv
        for _ in range(n):
            k1 = d(x, c1, c2)
            k2 = d([a + 0.5 * dt * b for a, b in zip(x, k1)], c1, c2)
            k3 = d([a + 0.5 * dt * b for a, b in zip(x, k2)], c1, c2)
            k4 = d([a + dt * b for a, b in zip(x, k3)], c1, c2)
            x = [a + dt / 6.0 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
        if not all(math.isfinite(a) for a in x):
            raise DriverFault(f"emulated robot state became non-finite at t={self.t:.6g} s")
        self.x = x
        p = self.p
        for i in (0, 1):
            if not (p.l_min <= x[i] <= p.l_max):
                raise DriverFault(f"end stop: l{i + 1} = {x[i]:.6g} m left the stroke [{p.l_min:g}, {p.l_max:g}] m "
                                  f"at t={self.t:.6g} s (limit switch opened the amplifiers)")

    def advance(self, h: float, f1: float, f2: float) -> None:
        if not (math.isfinite(f1) and math.isfinite(f2)):
            raise DriverFault(f"force command is not finite: F1={f1!r} N, F2={f2!r} N")
        lim = self.profile.force_limit
        c1 = min(lim[0], max(-lim[0], f1))
        c2 = min(lim[1], max(-lim[1], f2))
        t_end = self.t + h
        try:
            while True:
                t_daq = (self.n_daq + 1) * self._dt_daq
                if t_daq <= t_end + 1e-9 * self._dt_daq:
                    if t_daq > self.t:
                        self._rk4(t_daq - self.t, c1, c2)
                    self.t = t_daq
                    self.n_daq += 1
                    self._sample()
                else:
                    if t_end > self.t:
                        self._rk4(t_end - self.t, c1, c2)
                    self.t = t_end
                    break
        except DriverFault:
            raise
        except (CkcError, ValueError, ArithmeticError) as exc:
            raise _wrap(exc, self.t) from None

    # -- sensors ----------------------------------------------------------------------------
    def _sample(self) -> None:
        pr, q = self.profile, self._q
        m = []
        for i in (0, 1):
            raw = self.x[i] + pr.lvdt_offset[i] + (self.rng.gauss(0.0, pr.lvdt_noise[i]) if pr.lvdt_noise[i] else 0.0)
            m.append(round(raw / q) * q)
        self.history.append((self.n_daq * self._dt_daq, m[0], m[1]))
        if len(self.history) > self._window + 1:
            del self.history[0]

    def reading(self) -> Reading:
        t, l1, l2 = self.history[-1]
        t0, a1, a2 = self.history[0]
        if t > t0:
            r1, r2 = (l1 - a1) / (t - t0), (l2 - a2) / (t - t0)
        else:
            r1 = r2 = 0.0
        return Reading(t, l1, l2, r1, r2)


# --------------------------------------------------------------------------------------------
# the driver

class Emulator(RobotDriver):
    """A simulated robot implementing :class:`~ckc_fmu.hardware.driver.RobotDriver`.

    model : IdealModel | LabModel; clock : wall clock [s] for real-time mode.
    """

    lockstep = True

    def __init__(self, model, name: str, clock: Callable[[], float] = _time.monotonic) -> None:
        self.model = model
        self.name = name
        self.params = model.p
        self.max_step = model.profile.max_step
        self.sample_rate = getattr(model.profile, "sample_rate", None) or getattr(model.profile, "daq_rate")
        self.clock = clock
        self.realtime = False
        self.f1 = self.f2 = 0.0
        self._wall0: Optional[float] = None
        self._tick = 1.0 / self.sample_rate
        self._ticks = 0
        self.lag = 0.0              # [s] wall-clock time the real-time physics gave up (could not keep up)
        self.overruns = 0           # catch-ups that gave up time

    def reset(self) -> bool:
        self.model.reset()
        self.f1 = self.f2 = 0.0
        self._wall0 = None
        self._ticks = 0
        return True

    def begin(self, realtime: bool) -> None:
        self.realtime = bool(realtime)
        self._wall0 = None
        self.lag, self.overruns = 0.0, 0

    def time(self) -> float:
        return self.model.t

    def _catch_up(self) -> None:
        if not self.realtime or self._wall0 is None:
            return
        start = self.clock()
        target = int((start - self._wall0) / self._tick)
        limit = max(1, int(round(MAX_CATCH_UP / self._tick)))
        if target - self._ticks > limit:
            self._give_up(target - self._ticks - limit)
            target = self._ticks + limit
        while self._ticks < target:
            self.model.advance(self._tick, self.f1, self.f2)
            self._ticks += 1
            if self._ticks < target and self.clock() - start > CATCH_UP_BUDGET:
                self._give_up(target - self._ticks)
                break

    def _give_up(self, ticks: int) -> None:
        """The physics cannot keep up with the wall clock (a starved CPU): let the robot's time fall
        behind by ``ticks`` instead of stalling every reply of the server behind an ever longer
        catch-up; counted in :attr:`lag` and :attr:`overruns`, warned once per session."""
        self._wall0 += ticks * self._tick
        self.lag += ticks * self._tick
        if not self.overruns:
            log.warning("%s: the real-time physics fell %.3g s behind the wall clock (the CPU cannot keep up); "
                        "the emulated robot's time lags the wall clock from here on", self.name, ticks * self._tick)
        self.overruns += 1

    def read(self) -> Reading:
        self._catch_up()
        return self.model.reading()

    def write(self, f1: float, f2: float) -> None:
        if self.realtime and self._wall0 is None:
            self._wall0 = self.clock()   # the session's clock starts with its first command
        self._catch_up()
        self.f1, self.f2 = float(f1), float(f2)

    def step(self, h: float) -> None:
        self.model.advance(h, self.f1, self.f2)

    def poll(self) -> None:
        self._catch_up()

    def close(self) -> None:
        self.f1 = self.f2 = 0.0


def _coerce(template, name: str, value):
    cur = getattr(template, name)
    if isinstance(cur, tuple) or (cur is None and name in ("l0", "v0")):
        if isinstance(value, (int, float)):
            return (float(value), float(value))
        return tuple(float(v) for v in value)
    if isinstance(cur, bool):
        return bool(value)
    if isinstance(cur, int):
        return int(value)
    return float(value)


def make_profile(profile: str, **overrides):
    """The profile dataclass ``'ideal'`` or ``'lab'`` with fields replaced by ``overrides``."""
    base = {"ideal": IdealProfile(), "lab": LabProfile()}.get(profile)
    if base is None:
        raise ValueError(f"unknown emulator profile {profile!r}; known: {', '.join(PROFILES)}")
    names = {f.name for f in fields(base)}
    bad = sorted(set(overrides) - names)
    if bad:
        raise ValueError(f"emulator profile {profile!r} has no parameter(s) {', '.join(bad)}; "
                         f"known: {', '.join(sorted(names))}")
    return replace(base, **{k: _coerce(base, k, v) for k, v in overrides.items()})


def make_emulator(profile: str = "ideal", p: RobotParams = REPORT,
                  clock: Callable[[], float] = _time.monotonic, **overrides) -> Emulator:
    """An :class:`Emulator` of profile ``'ideal'`` or ``'lab'`` (fields overridable by keyword)."""
    prof = make_profile(profile, **overrides)
    model = IdealModel(p, prof) if profile == "ideal" else LabModel(p, prof)
    return Emulator(model, f"emulator/{profile}", clock)
