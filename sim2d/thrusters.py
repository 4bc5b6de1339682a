"""Thrust sources for the two stacked thrusters: an interface and its implementations.

The simulator asks a :class:`ThrustSource` for the thrust of one thruster at an
advance speed and a duty, twice per physics step, so a call must be cheap. The
default, :class:`ElectricThrusters`, is the B-series propeller on the electrical
motor model of :mod:`trackkit.motor`: the supply through the tether and the
bulk capacitor, MOSFET PWM (mean armature voltage ``d V_bus``) and the DC motor,
torque-matched to the propeller at the advance ratio J = Va/(nD) with no speed
clamp. The two motors share the bus, so a source may also offer ``pair()``: a
fresh per-simulation callable ``(va_top, d_top, va_bot, d_bot) -> (T_top, T_bot)``
that sags the bus under both loads (:class:`trackkit.motor.Bus`).
``[supply] thrust_model = "nominal"`` (the default until the simulator is
re-tuned to the electrics) puts the paper's nominal motor line on an ideal bus
at the rated 3.7 V through the same code (duty scales 3.7 V; no sag).
:class:`ConstantThrust` gives a fixed thrust whenever the duty is positive, for
closed-form tests.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from trackkit.config import Robot
from trackkit.motor import Bus, DriveTable, drive_table, robot_drive


class ThrustSource(Protocol):
    """Thrust of one thruster in newtons at advance speed ``Va`` (m/s) and duty (0..1)."""

    def thrust_n(self, advance_speed_m_s: float, duty: float) -> float: ...


PairThrust = Callable[[float, float, float, float], tuple[float, float]]
"""``(va_top, d_top, va_bot, d_bot) -> (thrust_top_n, thrust_bot_n)`` on the shared bus."""


@dataclass(frozen=True)
class ConstantThrust:
    """``thrust`` newtons whenever ``duty > 0`` (independent of speed and duty level).

    Examples
    --------
    >>> ConstantThrust(0.1).thrust_n(2.0, 0.5), ConstantThrust(0.1).thrust_n(0.0, 0.0)
    (0.1, 0.0)
    """

    thrust: float

    def thrust_n(self, advance_speed_m_s: float, duty: float) -> float:
        return self.thrust if duty > 0 else 0.0


class ElectricThrusters:
    """The robot's two thrusters on its supply, tether, MOSFETs and motors (:mod:`trackkit.motor`).

    ``thrust_n``, ``rpm``, ``torque_nm`` and ``current_a`` describe one
    thruster running alone on the bus (the other off); :meth:`pair` gives the
    shared-bus callable the simulator uses.

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> th = ElectricThrusters(load_robot(overrides={"supply.thrust_model": "electric"}))
    >>> alone = th.thrust_n(0.0, 1.0)
    >>> both = th.pair()(0.0, 1.0, 0.0, 1.0)
    >>> both[0] == both[1] < alone  # two motors sag the bus further
    True
    """

    def __init__(self, robot: Robot, *, table: DriveTable | None = None):
        self.supply = robot_drive(robot)[0]
        self.table = table if table is not None else drive_table(robot)
        self._last_key: tuple[float, float] | None = None
        self._last = (0.0, 0.0, 0.0)

    def bus(self) -> Bus:
        """A fresh bus (its Newton solve warm-starts from its own last call)."""
        return Bus(self.supply, self.table)

    def pair(self) -> PairThrust:
        """The two thrusters on one fresh shared bus (one per simulation, for determinism)."""
        return self.bus().pair_n

    def _alone(self, advance_speed_m_s: float, duty: float) -> tuple[float, float, float]:
        """Thrust, mean armature voltage and current of one thruster alone on a fresh bus.

        The last call is remembered (``thrust_n`` then ``torque_nm`` at the same
        point solve once); a fresh bus each time keeps the result a pure function.
        """
        key = (advance_speed_m_s, duty)
        if key != self._last_key:
            bus = self.bus()
            thrust, _ = bus.pair_n(advance_speed_m_s, duty, 0.0, 0.0)
            self._last_key, self._last = key, (thrust, duty * bus.voltage_v, bus.currents_a[0])
        return self._last

    def thrust_n(self, advance_speed_m_s: float, duty: float) -> float:
        """Thrust in newtons (one thruster alone on the bus)."""
        return self._alone(advance_speed_m_s, duty)[0] if duty > 0 else 0.0

    def rpm(self, advance_speed_m_s: float, duty: float) -> float:
        """Shaft speed in rpm (alone on the bus)."""
        return self.table.value("rpm", self._alone(advance_speed_m_s, duty)[1], advance_speed_m_s)

    def torque_nm(self, advance_speed_m_s: float, duty: float) -> float:
        """Shaft torque in N·m (the reaction torque on the body; alone on the bus)."""
        return self.table.value("torque_nm", self._alone(advance_speed_m_s, duty)[1], advance_speed_m_s)

    def current_a(self, advance_speed_m_s: float, duty: float) -> float:
        """Armature current in A (alone on the bus; the bus supplies ``duty`` times it)."""
        return self._alone(advance_speed_m_s, duty)[2]

    @property
    def motor_slope_nm_s(self) -> float:
        """Slope of the motor's torque–speed line, ``K_t K_e / R`` (N·m per rad/s), at any duty."""
        m = self.table.motor
        return m.kt_nm_per_a**2 / m.resistance_ohm


def propeller_thrust(robot: Robot) -> ElectricThrusters:
    """The thrusters of ``robot`` in water (:class:`ElectricThrusters`; the table is cached).

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> tm = propeller_thrust(load_robot())
    >>> tm.thrust_n(0.0, 1.0) > tm.thrust_n(2.0, 1.0) > 0
    True
    """
    return ElectricThrusters(robot)
