"""The plan of a run: one value slot per moved value, the feedthrough order, and the call
groups of each algorithm (built once per run; the loop then does no allocation).

Every value the master moves lives in one flat array (one slot per output, plus one per
recorded unconnected input); a get call writes into it in place.

* **Gauss-Seidel**: at each communication point t_k the outputs that depend on no input
  (the plant's, the path's: valid after the previous doStep) are read first; then the
  direct-feedthrough components (the controller), in the order of the connection graph,
  get their inputs of time t_k and are read, so their outputs see same-instant inputs:
  zero added delay. Then every remaining input is set and every component steps
  t_k -> t_{k+1}. A cycle of direct-feedthrough dependencies is an algebraic loop, which
  the master reports instead of running.
* **Jacobi**: at t_k every output is read (a feedthrough output with the inputs set at
  t_{k-1}), then every input is set from those values and all components step: one
  communication step of delay on each feedthrough path.
"""
from __future__ import annotations

from ctypes import c_double, c_uint
from dataclasses import dataclass
from typing import Callable, Mapping, Optional, Sequence

import numpy as np

from ...core.errors import RunError
from ..fmi import Slave
from ..scenario import Component, Scenario


class AlgebraicLoopError(RunError):
    """Direct-feedthrough outputs that depend on each other through connections."""


@dataclass
class Group:
    """One get or set call of a slave's reals, bound when the group is built: ``call`` (the
    slave's ``get_real`` or ``set_real``), a vr array, its length, a value buffer (for gets,
    and for sets whose sources are consecutive slots: a view into the value slots; for other
    sets: its own buffer plus the slot indices ``src`` to gather into it); ``who`` and
    ``what`` (the instance, the C function) name it in an error message."""

    call: Callable[[object, int, object], int]
    vr: object
    n: int
    buf: object
    who: str
    what: str
    src: Optional[np.ndarray] = None
    npbuf: Optional[np.ndarray] = None

    def entry(self) -> tuple:
        """(call, vr, n, buf, src, npbuf, group): the loop's unpacking of a call (a plain tuple)."""
        return (self.call, self.vr, self.n, self.buf, self.src, self.npbuf, self)


#: (evaluate, before_step) call lists of an algorithm, for the slaves by instance name
CallLists = tuple[list[Group], list[Group]]


def _vr_array(vrs: Sequence[int]):
    return (c_uint * len(vrs))(*vrs)


class Plan:
    """Value slots and feedthrough order of one scenario (built once, before anything is instantiated).

    Constructing it decides everything the call lists need (value slots, connection sources,
    the feedthrough order; AlgebraicLoopError on a loop). :meth:`builder` picks an algorithm's
    call lists; build them once the slaves are instantiated (their hot calls exist then), any
    number of times.
    """

    def __init__(self, scenario: Scenario) -> None:
        comps = scenario.components
        self._components = {c.name: c for c in comps}
        self.slot: dict[tuple[str, str], int] = {}
        # outputs: per component, "early" (depend on no input) then "late" (feedthrough)
        self.early: dict[str, list[str]] = {}
        self.late: dict[str, list[str]] = {}
        for c in comps:
            outs = [v for v in c.outputs if v.type == "Real"]
            self.early[c.name] = [v.name for v in outs if v.depends == ()]
            self.late[c.name] = [v.name for v in outs if v.depends != ()]
            for vname in self.early[c.name] + self.late[c.name]:
                self.slot[(c.name, vname)] = len(self.slot)
        self.source = {conn.target: conn.source for conn in scenario.connections}
        # recorded unconnected inputs get a slot holding their (constant) value
        self.constants: list[tuple[int, float]] = []
        for inst, var in scenario.record:
            c = scenario.component(inst)
            info = c.variables[var]
            if info.causality == "input" and (inst, var) not in self.source and (inst, var) not in self.slot:
                self.slot[(inst, var)] = len(self.slot)
                self.constants.append((self.slot[(inst, var)], float(c.parameter(var, 0.0))))
        self.values = (c_double * max(1, len(self.slot)))()
        self.np_values = np.frombuffer(self.values, dtype=np.float64)
        for i, v in self.constants:
            self.values[i] = v
        self.order = self._feedthrough_order(comps)

    def rec_index(self, inst: str, var: str) -> int:
        if (inst, var) in self.source:
            return self.slot[self.source[(inst, var)]]
        return self.slot[(inst, var)]

    def _feedthrough_order(self, comps: Sequence[Component]) -> list[str]:
        """Components with feedthrough outputs, ordered so each one's feedthrough inputs come
        from early outputs or from components earlier in the list; AlgebraicLoopError otherwise.
        (Part of the constructor: needs ``late`` and ``source``, set before it.)"""
        ft = [c for c in comps if self.late[c.name]]
        ft_inputs = {c.name: self.ft_inputs(c) for c in ft}
        deps: dict[str, set[str]] = {}
        for c in ft:
            deps[c.name] = set()
            for inp in ft_inputs[c.name]:
                src = self.source.get((c.name, inp))
                if src and src[1] in self.late.get(src[0], ()):
                    deps[c.name].add(src[0])
        order: list[str] = []
        pending = dict(deps)
        while pending:
            ready = [n for n, d in pending.items() if d <= set(order)]
            if not ready:
                loop = " -> ".join(sorted(pending))
                pairs = [f"{c}.{i} <- {self.source[(c, i)][0]}.{self.source[(c, i)][1]}"
                         for c in sorted(pending) for i in ft_inputs[c]
                         if (c, i) in self.source and self.source[(c, i)][0] in pending]
                raise AlgebraicLoopError(
                    f"algebraic loop: the direct-feedthrough outputs of {loop} depend on each other "
                    f"through {', '.join(pairs)}; break it with a component whose outputs do not depend "
                    "on its inputs at the same instant")
            for n in ready:
                order.append(n)
                del pending[n]
        return order

    def ft_inputs(self, c: Component) -> list[str]:
        """Inputs some feedthrough output of c depends on (None dependencies: every input)."""
        names: list[str] = []
        inputs = [v.name for v in c.inputs if v.type == "Real"]
        for o in self.late[c.name]:
            dep = c.variables[o].depends
            for i in (inputs if dep is None else dep):
                if i not in names:
                    names.append(i)
        return names

    # -- call groups -----------------------------------------------------------------------

    def get_group(self, inst: str, slave: Slave, names: Sequence[str]) -> Optional[Group]:
        """The get call of the outputs ``names`` of component ``inst`` (run by ``slave``), or None."""
        if not names:
            return None
        comp_vars = self._components[inst].variables
        first = self.slot[(inst, names[0])]
        n = len(names)
        buf = (c_double * n).from_buffer(self.values, first * 8)
        return Group(slave.get_real, _vr_array([comp_vars[v].vr for v in names]), n, buf, slave.name,
                     slave.calls.get_real)

    def set_group(self, inst: str, slave: Slave, names: Sequence[str]) -> Optional[Group]:
        """The set call of the connected ones of the inputs ``names`` of ``inst``, or None."""
        names = [v for v in names if (inst, v) in self.source]
        if not names:
            return None
        comp_vars = self._components[inst].variables
        n = len(names)
        vr = _vr_array([comp_vars[v].vr for v in names])
        slots = [self.slot[self.source[(inst, v)]] for v in names]
        what = slave.calls.set_real
        if slots == list(range(slots[0], slots[0] + n)):  # the sources' slots in a row: set from them
            return Group(slave.set_real, vr, n, (c_double * n).from_buffer(self.values, slots[0] * 8), slave.name, what)
        buf = (c_double * n)()
        return Group(slave.set_real, vr, n, buf, slave.name, what, np.array(slots, dtype=np.intp),
                     np.frombuffer(buf, dtype=np.float64))

    def builder(self, algorithm: str) -> Callable[[Mapping[str, Slave]], CallLists]:
        """The call-list builder of ``algorithm`` (RunError for an unknown one): called with the
        instantiated slaves by instance name, it returns (evaluate, before_step): ``evaluate``
        brings the value slots to t_k; ``before_step`` sets the inputs that the evaluation did not set."""
        builders = {"gauss-seidel": self._gauss_seidel, "jacobi": self._jacobi}
        if algorithm not in builders:
            raise RunError(f"unknown algorithm {algorithm!r}")
        return builders[algorithm]

    def _gauss_seidel(self, slaves: Mapping[str, Slave]) -> CallLists:
        names = list(self._components)
        evaluate = [g for n in names if (g := self.get_group(n, slaves[n], self.early[n]))]
        before: list[Group] = []
        ft_set: dict[str, list[str]] = {}
        for n in self.order:
            ins = self.ft_inputs(self._components[n])
            ft_set[n] = ins
            if g := self.set_group(n, slaves[n], ins):
                evaluate.append(g)
            if g := self.get_group(n, slaves[n], self.late[n]):
                evaluate.append(g)
        for n in names:
            rest = [v.name for v in self._components[n].inputs if v.name not in ft_set.get(n, ())]
            if g := self.set_group(n, slaves[n], rest):
                before.append(g)
        return evaluate, before

    def _jacobi(self, slaves: Mapping[str, Slave]) -> CallLists:
        names = list(self._components)
        evaluate: list[Group] = []
        before: list[Group] = []
        for n in names:
            if g := self.get_group(n, slaves[n], self.early[n]):
                evaluate.append(g)
            if g := self.get_group(n, slaves[n], self.late[n]):
                evaluate.append(g)
        for n in names:
            if g := self.set_group(n, slaves[n], [v.name for v in self._components[n].inputs]):
                before.append(g)
        return evaluate, before


def plan_order(scenario: Scenario) -> list[str]:
    """The Gauss-Seidel order of the direct-feedthrough components (AlgebraicLoopError on a loop)."""
    return Plan(scenario).order
