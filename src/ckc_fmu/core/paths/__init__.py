"""Desired cartesian trajectories: the report's line, sinusoid and circle at constant path speed.

A :class:`PathSpec` (plain data) holds one curve and the fields every path shares; a
:class:`Trajectory` validates it against a robot (:class:`~ckc_fmu.core.params.RobotParams`),
precomputes everything and then answers :meth:`Trajectory.evaluate` (desired position and
velocity at time t) with pure-float maths, cheap enough to run every 1 ms communication
step inside an FMU.

==================  =============================================================================
module              holds
==================  =============================================================================
:mod:`.curve`       the :class:`Curve` protocol (``kind``, ``closed``, check, place, continue) and
                    the :class:`Shape` protocol (a placed curve by arc length)
:mod:`.line`        :class:`Line`: y = -x - 42 (cm)
:mod:`.sinusoid`    :class:`Sinusoid`: y = 2.5 sin(2x - 50) - 82.5 (cm, rad)
:mod:`.circle`      :class:`Circle`: (x - 13.5)^2 + (y + 33)^2 = 14 (in)
:mod:`.spec`        :class:`PathSpec`, the registry ``_CURVES`` (kind -> curve class), ``KINDS``
:mod:`.trajectory`  :class:`Trajectory`: approach, constant speed, hold at the end
==================  =============================================================================

The three paths (MODEL.md, printed equations with their default unit readings)
------------------------------------------------------------------------------

=========  ==================================  =====================================================
kind       printed equation                    default reading (alternatives: ``*_unit`` fields)
=========  ==================================  =====================================================
line       y = -x - 42                         cm: the line y = -x - 0.42 m; the robot's home lies
                                               0.33 mm (vertically; 0.23 mm normally) off it
sinusoid   y = 2.5 sin(2x - 50) - 82.5         cm, argument in rad: y = 0.025 sin(200 x - 50) - 0.825
                                               (period pi cm); alternative angle unit: deg
circle     (x - 13.5)^2 + (y + 33)^2 = 14      in: centre (0.3429, -0.8382) m, radius sqrt(14) in
                                               = 0.09504 m; alternative: cm (out of the stroke)
=========  ==================================  =====================================================

Each curve module says where its path starts (arc length s = 0) and how far it goes;
``direction`` = +1 travels towards increasing x (line, sinusoid) or counter-clockwise
(circle), -1 the other way. Constant path speed is an arc-length parametrisation: closed
form for the line and the circle, tabulated quadrature inverted by Newton's method for the
sinusoid (evaluate costs ~7 us per call for the sinusoid, under 1 us for the line and the
circle).

Fields are named like the PathGenerator's parameters: ``PathSpec.of("circle", laps=2)``,
``PathSpec.from_parameters(values)`` (the FMU's, the analyses' and the run folders' one
constructor), ``spec.parameters()``.

Imports only the standard library, numpy (only for the vectorised
:meth:`Trajectory.distance_to_curve` / plots) and package modules by relative import, so
that it can be vendored into FMUs under another package name.
"""
from .circle import Circle
from .curve import Curve, Shape
from .line import Line
from .sinusoid import Sinusoid
from .spec import KINDS, PathSpec, parameter_names
from .trajectory import START_TOLERANCE, Trajectory

__all__ = ["PathSpec", "Trajectory", "KINDS", "START_TOLERANCE", "Curve", "Shape", "Line", "Sinusoid",
           "Circle", "parameter_names"]
