"""The parameters of a run, apart from the code that uses them: the simulator's settings and the
troopers' potential field (Renzaglia & Martinelli, SSRR 2010, eqs. (1)-(7)), with the leader's
detection radius. Light to import (no numeric stack), so that the command line can show every
default in its help at once.
"""

from __future__ import annotations

from dataclasses import field, make_dataclass
from typing import Any

from .errors import ScenarioError
from .schema import KINEMATICS, SIM_SETTINGS, STRATEGY_PARAMETERS, check_value

FIELD_PARAMETERS = tuple(p for p in STRATEGY_PARAMETERS if p.group == "field")

__all__ = ["SimConfig", "FieldParams", "R_LEAD", "KINEMATICS", "V_FOV_DEFAULT", "parse_sensor", "sensor_spec"]

R_LEAD = 6.0  # m: the leader detection radius r_lead of section III-C (the paper gives no value)


V_FOV_DEFAULT = 60.0  # degrees: a MAV cone's vertical field of view when a spec gives only the horizontal one


def parse_sensor(text: str, vertical: bool = False) -> Any:
    """The field of view [degrees] of a sensor spec: ``omni`` (360) or ``cone:DEGREES``; with
    ``vertical`` (a MAV's sensor in 3-D), ``(horizontal, vertical)`` from ``omni`` (360, 180),
    ``cone:H`` (H, :data:`V_FOV_DEFAULT`) or ``cone:HxV``.

    >>> parse_sensor("omni"), parse_sensor("cone:90"), parse_sensor("cone:90x45", vertical=True)
    (360.0, 90.0, (90.0, 45.0))
    """
    usage = ("expected omni, cone:H or cone:HxV (degrees: 0 < H <= 360, 0 < V <= 180), e.g. cone:90x60" if vertical
             else "expected omni or cone:DEGREES with 0 < DEGREES <= 360, e.g. cone:90")
    if not isinstance(text, str):
        raise ScenarioError(f"sensor = {text!r}: {usage}")
    kind, _, angle = text.strip().partition(":")
    if kind == "omni" and not angle:
        return (360.0, 180.0) if vertical else 360.0
    if kind != "cone":
        raise ScenarioError(f"sensor = {text!r}: unknown sensor; {usage}")
    h_text, x, v_text = angle.partition("x")
    if x and not vertical:
        raise ScenarioError(f"sensor = {text!r}: a vertical field of view is for 3-D scenes only; {usage}")
    angles = []
    for part, top in ((h_text, 360.0), *(((v_text, 180.0),) if x else ())):
        try:
            fov = float(part)
        except ValueError:
            raise ScenarioError(f"sensor = {text!r}: the angle {part!r} is not a number; {usage}") from None
        if not 0.0 < fov <= top:
            raise ScenarioError(f"sensor = {text!r}: the angle must be in (0, {top:g}] degrees; {usage}")
        angles.append(fov)
    if not vertical:
        return angles[0]
    return angles[0], angles[1] if x else V_FOV_DEFAULT


def sensor_spec(fov: float) -> str:
    """The spec :func:`parse_sensor` reads back: ``omni`` or ``cone:DEGREES``."""
    return "omni" if fov >= 360.0 else f"cone:{fov:g}"


class _SimChecks:
    """The checks of :class:`SimConfig` that span settings; each one alone is checked against
    its declaration in :data:`troopers.schema.SETTINGS`."""

    def __post_init__(self) -> None:
        for s in SIM_SETTINGS:
            object.__setattr__(self, s.name, check_value(s, getattr(self, s.name)))
        parse_sensor(self.sensor, vertical="x" in self.sensor)  # the spec reads (a 3-D one may give a vertical field)
        if self.dt > self.t_max:
            raise ScenarioError(f"dt = {self.dt} is longer than t_max = {self.t_max}")
        if self.v_max * self.dt > self.sensor_range:
            raise ScenarioError(
                f"dt = {self.dt} s: at v_max = {self.v_max} m/s a robot moves {self.v_max * self.dt:g} m in a step, "
                f"farther than it senses (sensor_range = {self.sensor_range} m); use dt <= "
                f"{self.sensor_range / self.v_max:g} s")

    @property
    def sensor_fov(self) -> float:
        """The sensor's horizontal field of view [degrees]: 360 omnidirectional, less a cone
        about the heading (:mod:`troopers.sensing`)."""
        return float(parse_sensor(self.sensor, vertical=True)[0])


#: Simulator settings: the fields are those of :data:`troopers.schema.SETTINGS` marked ``sim``
#: (names, defaults, units and what each allows: ``docs/parameters.md``); every value is checked
#: when built. ``SimConfig(sensor_range=2.5, t_max=60.0)``.
SimConfig = make_dataclass(
    "SimConfig", [(s.name, Any, field(default=s.default)) for s in SIM_SETTINGS], bases=(_SimChecks,), frozen=True,
    namespace={"__module__": __name__, "__doc__": "Simulator settings (see :data:`troopers.schema.SETTINGS`); "
               "every value is checked when built."})


class _FieldChecks:
    """The check of :class:`FieldParams` that spans parameters; each alone is checked against its
    declaration in :data:`troopers.schema.STRATEGY_PARAMETERS`."""

    def __post_init__(self) -> None:
        for p in FIELD_PARAMETERS:
            object.__setattr__(self, p.name, check_value(p, getattr(self, p.name)))
        if self.rho0_obs >= self.rho0_rob:
            raise ScenarioError(
                f"rho0_obs = {self.rho0_obs} m must be smaller than rho0_rob = {self.rho0_rob} m "
                "(the paper's condition (4): obstacle repulsion only avoids collisions)"
            )

    @property
    def damping(self) -> float:
        """The coefficient ``c`` of ``dv/dt = F - c v``: ``nu``, or ``-nu`` as eq. (7) is printed."""
        return -self.nu if self.damping_as_printed else self.nu


#: The troopers' potential field (Renzaglia & Martinelli, SSRR 2010, eqs. (1)-(7)): the
#: parameters of :data:`troopers.schema.STRATEGY_PARAMETERS` in its ``field`` group (the paper
#: gives no values; the defaults explore its 10 m x 10 m scenes collision-free, and each one's
#: unit and reason are in ``docs/parameters.md``), checked when built.
FieldParams = make_dataclass(
    "FieldParams", [(p.name, Any, field(default=p.default)) for p in FIELD_PARAMETERS], bases=(_FieldChecks,),
    frozen=True, namespace={"__module__": __name__, "__doc__": "The potential field's parameters (eqs. (1)-(7); "
                            "see :data:`troopers.schema.STRATEGY_PARAMETERS`), checked when built."})
