"""The path's definition as plain data: a :class:`PathSpec` holds one curve of the
registry :data:`_CURVES` and the fields every path shares (speed, direction, start point,
approach time). Its constructors take the PathGenerator's parameter names.

Adding a path shape: one module with its curve class (the :class:`~.curve.Curve`
protocol), one entry in :data:`_CURVES`, and the interface-table rows of its new parameters.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any, Mapping

from ..errors import ParameterError
from .circle import Circle
from .curve import Curve
from .line import Line
from .sinusoid import Sinusoid

#: kind (the PathGenerator's ``kind`` parameter) -> curve class
_CURVES: dict[str, type] = {"line": Line, "sinusoid": Sinusoid, "circle": Circle}
#: The path kinds.
KINDS: tuple[str, ...] = tuple(_CURVES)


@dataclass(frozen=True)
class PathSpec:
    """Definition of a desired path (plain data; validated by :class:`~.trajectory.Trajectory`).

    curve : the curve (:class:`~.line.Line`, :class:`~.sinusoid.Sinusoid`,
        :class:`~.circle.Circle`) with its own fields (unit readings, length or laps, path start).
    speed : float [m/s], constant path speed along the curve (the report's 1.7 cm/s).
    direction : int, +1 / -1: line and sinusoid towards increasing / decreasing x; circle
        counter-clockwise / clockwise.
    start_x, start_y : float [m] or None, the robot's start point (None or NaN: home, by
        forward kinematics of ``RobotParams.home``).
    approach_time : float [s], duration T of the approach blend (>= 0; 0 only when the start
        point lies on the path start).

    Every field, the curve's included, is named like the PathGenerator parameter it comes
    from (:meth:`of`, :meth:`from_parameters`, :meth:`parameters`).
    """

    curve: Curve = Line()
    speed: float = 0.017
    direction: int = 1
    start_x: float | None = None
    start_y: float | None = None
    approach_time: float = 2.0

    @property
    def kind(self) -> str:
        """The curve's kind (``"line"``, ``"sinusoid"``, ``"circle"``)."""
        return self.curve.kind

    @classmethod
    def of(cls, kind: str = "line", **values: Any) -> "PathSpec":
        """The spec of a path kind with some fields changed, by parameter name (the shared
        fields and that kind's curve fields); ParameterError naming an unknown kind or a field
        the kind does not have."""
        curve_class = _curve_class(kind)
        own = {f.name for f in fields(curve_class)}
        shared = _shared_names()
        for name in values:
            if name not in own and name not in shared:
                users = [k for k, c in _CURVES.items() if name in {f.name for f in fields(c)}]
                why = f"it is a parameter of the {' and '.join(users)} path" if users else "no path has it"
                raise ParameterError(f"PathSpec.{name} is not a parameter of the {kind} path ({why})")
        curve = curve_class(**{n: v for n, v in values.items() if n in own})
        return cls(curve, **{n: v for n, v in values.items() if n in shared})

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> "PathSpec":
        """The spec of a PathGenerator's parameter values by their table names, as the FMU
        builds it: ``kind`` picks the curve, which reads its own parameters (the other kinds'
        are not read); a name missing or None takes its default, NaN in an optional field
        (default None) means None, and an integral float ``direction`` becomes an int.
        ParameterError for an unknown kind."""
        kind = values.get("kind")
        curve_class = _curve_class("line" if kind is None else kind)
        names = {f.name for f in fields(curve_class)} | _shared_names()
        picked = {}
        for f in (*fields(cls), *fields(curve_class)):
            v = values.get(f.name)
            if f.name not in names or v is None:
                continue
            if f.default is None and isinstance(v, float) and v != v:
                continue  # NaN: the default
            if f.name == "direction" and isinstance(v, float) and v.is_integer():
                v = int(v)
            picked[f.name] = v
        return cls.of(curve_class.kind, **picked)

    def parameters(self) -> dict[str, Any]:
        """The PathGenerator parameters this spec sets: kind, the shared fields and the curve's."""
        out = {"kind": self.kind}
        for f in fields(self):
            if f.name != "curve":
                out[f.name] = getattr(self, f.name)
        out.update((f.name, getattr(self.curve, f.name)) for f in fields(self.curve))
        return out

    def continued(self, by: float) -> "PathSpec":
        """The same path travelled ``by`` [m] further (an open curve; a closed one is unchanged)."""
        return replace(self, curve=self.curve.continued(by))


def _curve_class(kind: object) -> type:
    try:
        return _CURVES[kind]  # type: ignore[index]
    except (KeyError, TypeError):
        raise ParameterError(f"PathSpec.kind must be one of {', '.join(KINDS)}; got {kind!r}") from None


def _shared_names() -> set[str]:
    return {f.name for f in fields(PathSpec) if f.name != "curve"}


def parameter_names() -> tuple[str, ...]:
    """Every PathGenerator parameter a PathSpec reads: kind, the shared fields, each curve's fields."""
    out = ["kind"] + [f.name for f in fields(PathSpec) if f.name != "curve"]
    for c in _CURVES.values():
        out += [f.name for f in fields(c) if f.name not in out]
    return tuple(out)
