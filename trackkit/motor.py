"""Motor electrics: supply, tether, bulk capacitor, MOSFET PWM and the DC motor, matched to the propeller.

One model shared by the simulator (:mod:`sim2d.thrusters`), ``trackkit bseries``
and ``trackkit dyno``.

DC motor (:class:`DCMotor`, robot ``[motor]``)
    ``V_a = I R + K_e ω`` and ``Q = K_t (I − I_0)`` with ``K_t = K_e`` (SI: N·m/A
    = V·s/rad), winding resistance ``R`` and the no-load current ``I_0`` that
    stands for friction and iron losses (a torque ``K_t I_0``). At a fixed
    armature voltage this is a straight torque–speed line, zero-speed torque
    ``K_t (V_a / R − I_0)`` and slope ``K_t K_e / R``, so the torque match with
    the B-series propeller is :func:`trackkit.propeller.solve_line_points`.
    Power balance: ``V_a I = ω Q + I² R + ω K_t I_0``. Winding inductance is
    neglected (electrical time constant of a coreless motor: tens of µs).
MOSFET PWM (averaging)
    A low-side MOSFET (IRLB8721, on-resistance in series with the winding)
    switches the motor across the bus at duty ``d``; a freewheel path carries
    the armature current in the off-time. The current is assumed *continuous*
    (it does not fall to zero within a PWM period), so the mean armature
    voltage is ``d V_bus`` (the diode drop in the off-time is neglected) and the
    bus supplies the mean current ``d I``. The current cannot reverse (no
    regeneration): when the back-EMF exceeds ``d V_bus`` the motor coasts and the
    propeller freewheels (the winding then draws ``(V − K_e ω)/R`` clipped to
    ``0..I_0``). Discontinuous conduction (small duty, light load) would raise
    the mean voltage toward the back-EMF; the model ignores it.
Supply and tether (:class:`Supply`, robot ``[supply]`` and ``[tether]``)
    A laboratory supply (paper: 12–20 V) feeds the robot through the tether's
    two conductors (loop resistance ``2 L r`` with ``r`` per metre of one
    conductor); the bus (the 1000 µF bulk capacitor at the tether terminal) also
    feeds the logic's buck converter (a constant power). The capacitor's time
    constant with the tether, ``R_t C`` (≈ 0.7 ms), is far below the 10 ms loop
    tick, so the bus is quasi-static: ``V_bus = V_s − R_t (Σ d_k I_k + P_logic /
    V_bus)``, the two motors sagging it together (:class:`Bus`). The capacitor
    only smooths the PWM ripple (:meth:`Supply.ripple_v`). An optional current
    limit turns the supply constant-current above it.
Calibration (:func:`fit_motor`) and the simulator's table (:class:`DriveTable`)
    See their docstrings and ``docs/dyno.md`` ("Motor electrics").

Examples
--------
>>> from trackkit.config import load_robot
>>> robot = load_robot()
>>> m = DCMotor.from_config(robot.motor)
>>> round(m.stall_current_a(4.75), 2), round(m.no_load_rpm(3.7))
(3.29, 65799)
>>> op = bollard(robot.propeller, m, 4.753)
>>> round(op.thrust_gf, 1), round(op.current_a, 2)
(79.3, 2.96)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from trackkit.errors import FieldError, InputError
from trackkit.propeller import (
    G_M_S2,
    RHO_WATER_KG_M3,
    OperatingPoint,
    PropellerLike,
    bollard_point,
    kt_kq,
    solve_line_points,
    sweep_rows,
)

TWO_PI = 2.0 * math.pi


# ----------------------------------------------------------------------------- motor
@dataclass(frozen=True)
class TorqueLine:
    """A straight torque–speed line (the :class:`trackkit.propeller.MotorLike` contract)."""

    stall_torque_mNm: float
    no_load_rpm: float


@dataclass(frozen=True)
class DCMotor:
    """A permanent-magnet DC motor: ``V = I R + K_e ω``, ``Q = K_t (I − I_0)``, ``K_t = K_e``.

    Attributes
    ----------
    kt_nm_per_a : float
        Torque constant (= back-EMF constant in V·s/rad).
    resistance_ohm : float
        Armature resistance: winding plus the MOSFET's on-resistance.
    no_load_current_a : float
        Current at no load (friction and iron losses, as a torque ``K_t I_0``).

    Examples
    --------
    >>> m = DCMotor(5e-4, 1.5, 0.1)
    >>> round(m.stall_current_a(3.0), 3), round(m.torque_line(3.0).stall_torque_mNm, 4)
    (2.0, 0.95)
    """

    kt_nm_per_a: float
    resistance_ohm: float
    no_load_current_a: float = 0.0

    def __post_init__(self) -> None:
        if not self.kt_nm_per_a > 0:
            raise FieldError("DCMotor", "kt_nm_per_a", f"expected kt > 0, found {self.kt_nm_per_a!r}")
        if not self.resistance_ohm > 0:
            raise FieldError(
                "DCMotor", "resistance_ohm", f"expected a resistance > 0, found {self.resistance_ohm!r}"
            )
        if not self.no_load_current_a >= 0:
            raise FieldError(
                "DCMotor", "no_load_current_a", f"expected a current >= 0, found {self.no_load_current_a!r}"
            )

    @classmethod
    def from_config(cls, motor: Any, *, switch_resistance_ohm: float = 0.0) -> DCMotor:
        """From a robot ``[motor]`` (``kt_mNm_per_a``, ``winding_resistance_ohm``, ``no_load_current_a``)."""
        kt_mnm_per_a = getattr(motor, "kt_mNm_per_a", None)
        resistance_ohm = getattr(motor, "winding_resistance_ohm", None)
        if kt_mnm_per_a is None or resistance_ohm is None:
            raise InputError(
                "robot [motor]: expected kt_mNm_per_a and winding_resistance_ohm (the electrical "
                "model), found them missing"
            )
        i0 = getattr(motor, "no_load_current_a", None) or 0.0
        return cls(kt_mnm_per_a / 1000.0, resistance_ohm + switch_resistance_ohm, i0)

    @classmethod
    def nominal(cls, motor: Any) -> DCMotor:
        """The ideal motor (``I_0 = 0``) whose line at ``motor.voltage_v`` is the nominal one.

        ``K_e = V / ω_0`` and ``R = K_t V / Q_stall``: the paper's 1.8 mN·m / 45 krpm
        at the rated 3.7 V. On a bus at that voltage, duty ``d`` gives the line
        ``d Q_stall − Q_stall n / n_0`` of :func:`trackkit.propeller.solve_operating_points`.

        Examples
        --------
        >>> from trackkit.config import load_robot
        >>> m = DCMotor.nominal(load_robot().motor)
        >>> round(m.torque_line(3.7).stall_torque_mNm, 6), round(m.torque_line(3.7).no_load_rpm)
        (1.8, 45000)
        """
        v = float(motor.voltage_v)
        kt = v / (float(motor.no_load_rpm) * TWO_PI / 60.0)
        return cls(kt, kt * v / (float(motor.stall_torque_mNm) / 1000.0), 0.0)

    def stall_current_a(self, voltage_v: float) -> float:
        """``V / R``."""
        return voltage_v / self.resistance_ohm

    def no_load_rpm(self, voltage_v: float) -> float:
        """``(V − I_0 R) / K_e`` in rpm (0 below ``I_0 R``)."""
        return (
            max(voltage_v - self.no_load_current_a * self.resistance_ohm, 0.0)
            / self.kt_nm_per_a
            * 60
            / TWO_PI
        )

    def torque_line(self, voltage_v: float) -> TorqueLine:
        """The torque–speed line at armature voltage ``voltage_v`` (stall torque, no-load speed)."""
        stall_nm = self.kt_nm_per_a * (voltage_v / self.resistance_ohm - self.no_load_current_a)
        return TorqueLine(stall_nm * 1000.0, self.no_load_rpm(voltage_v))

    def line_coefficients(self, voltage_v: Any) -> tuple[Any, float]:
        """Zero-speed torque (N·m) and slope (N·m per rev/s) of the line, for ``solve_line_points``."""
        kt, r = self.kt_nm_per_a, self.resistance_ohm
        return kt * (np.asarray(voltage_v, dtype=float) / r - self.no_load_current_a), kt * kt * TWO_PI / r

    def current_a(self, torque_nm: Any) -> Any:
        """Armature current delivering shaft torque ``torque_nm``: ``Q / K_t + I_0``."""
        return np.asarray(torque_nm, dtype=float) / self.kt_nm_per_a + self.no_load_current_a


# ----------------------------------------------------------------------------- operating points
@dataclass(frozen=True)
class ElectricalPoint:
    """A torque-matched bollard point with its electrics: the model's current, power and efficiencies."""

    voltage_v: float
    rpm: float
    torque_mNm: float
    thrust_gf: float
    current_a: float
    power_w: float
    reynolds: float
    warnings: tuple[str, ...] = ()
    point: OperatingPoint | None = None

    @property
    def thrust_gf_per_a(self) -> float:
        return self.thrust_gf / self.current_a if self.current_a > 0 else math.nan

    @property
    def thrust_gf_per_w(self) -> float:
        return self.thrust_gf / self.power_w if self.power_w > 0 else math.nan

    def to_dict(self) -> dict[str, float]:
        """``voltage_v, rpm, torque_mNm, thrust_gf, current_a, power_w, thrust_gf_per_a, thrust_gf_per_w``."""
        return {
            "voltage_v": self.voltage_v,
            "rpm": self.rpm,
            "torque_mNm": self.torque_mNm,
            "thrust_gf": self.thrust_gf,
            "current_a": self.current_a,
            "power_w": self.power_w,
            "thrust_gf_per_a": self.thrust_gf_per_a,
            "thrust_gf_per_w": self.thrust_gf_per_w,
        }


def bollard(
    propeller: PropellerLike,
    motor: DCMotor,
    voltage_v: float,
    *,
    rho_kg_m3: float = RHO_WATER_KG_M3,
    reynolds_correction: bool = False,
) -> ElectricalPoint:
    """The bollard (J = 0) point of ``propeller`` on ``motor`` at terminal voltage ``voltage_v`` (duty 1).

    Examples
    --------
    >>> from trackkit.config import Propeller
    >>> op = bollard(Propeller(3, 20.0, 0.6, 0.4), DCMotor(5.14e-4, 1.45, 0.11), 4.75)
    >>> op.current_a * op.voltage_v == op.power_w
    True
    """
    if not (math.isfinite(voltage_v) and voltage_v > 0):
        raise InputError(f"motor: expected a positive voltage in V, found {voltage_v!r}")
    op = bollard_point(
        propeller, motor.torque_line(voltage_v), rho_kg_m3=rho_kg_m3, reynolds_correction=reynolds_correction
    )
    current = float(motor.current_a(op.torque_mNm / 1000.0))
    return ElectricalPoint(
        voltage_v=float(voltage_v),
        rpm=op.rpm,
        torque_mNm=op.torque_mNm,
        thrust_gf=op.thrust_gf,
        current_a=current,
        power_w=current * float(voltage_v),
        reynolds=op.reynolds,
        warnings=op.warnings,
        point=op,
    )


def with_electrics(row: dict[str, Any], motor: DCMotor, voltage_v: float) -> dict[str, Any]:
    """A bollard row (``thrust_gf``, ``torque_mNm``) with the model's electrics appended.

    Adds ``voltage_v, current_a, power_w, thrust_gf_per_a, thrust_gf_per_w``
    (current from the shaft torque, ``Q / K_t + I_0``; power ``V I``).

    Examples
    --------
    >>> r = with_electrics({"thrust_gf": 50.0, "torque_mNm": 1.0}, DCMotor(5e-4, 1.5, 0.1), 4.0)
    >>> r["current_a"], r["power_w"], r["thrust_gf_per_a"]
    (2.1, 8.4, 23.80952380952381)
    """
    current = float(motor.current_a(row["torque_mNm"] / 1000.0))
    power = current * voltage_v
    return {
        **row,
        "voltage_v": float(voltage_v),
        "current_a": current,
        "power_w": power,
        "thrust_gf_per_a": row["thrust_gf"] / current if current > 0 else math.nan,
        "thrust_gf_per_w": row["thrust_gf"] / power if power > 0 else math.nan,
    }


def sweep(
    diameters_mm: Any,
    *,
    motor: DCMotor,
    voltage_v: float,
    blades: tuple[int, ...] = (2, 3),
    pitch_ratio: float = 0.6,
    area_ratio: float = 0.40,
    rho_kg_m3: float = RHO_WATER_KG_M3,
    reynolds_correction: bool = False,
) -> list[dict[str, Any]]:
    """Thrust-vs-diameter rows (:func:`trackkit.propeller.sweep_rows`) at ``voltage_v``, with the electrics.

    Examples
    --------
    >>> rows = sweep([20.0], motor=DCMotor.nominal(type("M", (), {"voltage_v": 3.7,
    ...     "no_load_rpm": 45000.0, "stall_torque_mNm": 1.8})), voltage_v=3.7)
    >>> [(r["blades"], round(r["thrust_gf"], 1), round(r["current_a"], 2)) for r in rows]
    [(2, 76.7, 1.84), (3, 78.6, 1.85)]
    """
    rows = sweep_rows(
        np.asarray(diameters_mm, dtype=float),
        blades=blades,
        pitch_ratio=pitch_ratio,
        area_ratio=area_ratio,
        motor=motor.torque_line(voltage_v),
        rho_kg_m3=rho_kg_m3,
        reynolds_correction=reynolds_correction,
    )
    return [with_electrics(r, motor, voltage_v) for r in rows]


def advance_curves(
    propeller: PropellerLike,
    motor: DCMotor,
    voltage_v: float,
    advance_speed_m_s: Any,
    duties: Sequence[float] = (1.0, 0.5, 0.24),
    *,
    rho_kg_m3: float = RHO_WATER_KG_M3,
) -> dict[str, dict[str, np.ndarray]]:
    """Thrust (gf) and current (A) against advance speed at each duty, on a stiff bus at ``voltage_v``.

    The mean armature voltage is ``d V`` (PWM averaging); keys ``"duty 24%"``
    etc., each ``{"thrust_gf", "current_a"}``.

    Examples
    --------
    >>> from trackkit.config import Propeller
    >>> c = advance_curves(Propeller(3, 20.0, 0.6, 0.4), DCMotor(5e-4, 1.5, 0.1), 4.8, [0.0, 1.0])
    >>> list(c), bool(c["duty 100%"]["thrust_gf"][0] > c["duty 100%"]["thrust_gf"][1])
    (['duty 100%', 'duty 50%', 'duty 24%'], True)
    """
    out = {}
    for duty in duties:
        sol = operating_points(propeller, motor, duty * voltage_v, advance_speed_m_s, rho_kg_m3=rho_kg_m3)
        out[f"duty {duty:.0%}"] = {
            "thrust_gf": sol["thrust_n"] / G_M_S2 * 1000,
            "current_a": sol["current_a"],
        }
    return out


def choose_motor(motor_config: Any, which: str) -> DCMotor:
    """``"nominal"``: the paper's line as an ideal motor (:meth:`DCMotor.nominal`); ``"fitted"``: the fit."""
    if which == "nominal":
        return DCMotor.nominal(motor_config)
    if which == "fitted":
        return DCMotor.from_config(motor_config)
    raise InputError(f"expected 'nominal' or 'fitted', found {which!r}", param="which")


def operating_points(
    propeller: PropellerLike,
    motor: DCMotor,
    armature_voltage_v: Any,
    advance_speed_m_s: Any,
    *,
    rho_kg_m3: float = RHO_WATER_KG_M3,
) -> dict[str, np.ndarray]:
    """Torque-matched points at mean armature voltages and advance speeds (broadcast), any ``Va``.

    Returns
    -------
    dict of ndarray
        ``rpm, torque_nm, thrust_n, j, current_a``. When the propeller freewheels
        the current is ``(V − K_e ω) / R`` clipped to ``0..I_0`` (continuous at
        the no-load speed; no reverse current).

    Examples
    --------
    >>> from trackkit.config import Propeller
    >>> s = operating_points(Propeller(3, 20.0, 0.6, 0.4), DCMotor(5.14e-4, 1.45, 0.11), 3.7, [0.0, 30.0])
    >>> bool(s["thrust_n"][0] > 0 > s["thrust_n"][1]), float(s["current_a"][1])
    (True, 0.0)
    """
    q0, slope = motor.line_coefficients(armature_voltage_v)
    sol = solve_line_points(advance_speed_m_s, q0, slope, propeller=propeller, rho_kg_m3=rho_kg_m3)
    powered = sol["torque_nm"] > 0
    # freewheeling (flow faster than the no-load speed allows): the winding still draws
    # (V - Ke w) / R, between 0 (no reverse current) and I0 (at the no-load speed): continuous
    omega = sol["rpm"] * TWO_PI / 60.0
    volts = np.broadcast_to(np.asarray(armature_voltage_v, dtype=float), omega.shape)
    coasting = np.clip(
        (volts - motor.kt_nm_per_a * omega) / motor.resistance_ohm, 0.0, motor.no_load_current_a
    )
    sol["current_a"] = np.where(powered, motor.current_a(sol["torque_nm"]), coasting)
    return sol


# ----------------------------------------------------------------------------- calibration
@dataclass(frozen=True)
class MotorFit:
    """The electrical constants fitted to bench runs, and the runs they came from."""

    kt_nm_per_a: float
    resistance_ohm: float
    no_load_current_a: float
    runs_kt: tuple[str, ...]
    runs_r: tuple[str, ...]

    @property
    def motor(self) -> DCMotor:
        return DCMotor(self.kt_nm_per_a, self.resistance_ohm, self.no_load_current_a)


def shaft_from_thrust(
    thrust_gf: float,
    *,
    blades: int,
    diameter_mm: float,
    pitch_ratio: float,
    area_ratio: float,
    rho_kg_m3: float = RHO_WATER_KG_M3,
) -> tuple[float, float]:
    """Shaft speed (rad/s) and torque (N·m) that give a measured bollard thrust, by the B-series at J = 0.

    Examples
    --------
    >>> w, q = shaft_from_thrust(78.6, blades=3, diameter_mm=20, pitch_ratio=0.6, area_ratio=0.4)
    >>> round(w * 60 / TWO_PI), round(q * 1e3, 3)
    (8729, 1.452)
    """
    kt, kq = kt_kq(0.0, blades=blades, pitch_ratio=pitch_ratio, area_ratio=area_ratio)
    d_m = diameter_mm / 1000.0
    n = math.sqrt(max(thrust_gf, 0.0) / 1000.0 * G_M_S2 / (float(kt) * rho_kg_m3 * d_m**4))
    return TWO_PI * n, float(kq) * rho_kg_m3 * n * n * d_m**5


def fit_motor(runs: Sequence[dict[str, Any]], *, resistance_from: Sequence[str] | None = None) -> MotorFit:
    """Fit ``K_t = K_e``, ``I_0`` and ``R`` to bench runs (thrust, current, voltage per propeller).

    Each run (``file, blades, diameter_mm, pitch_ratio, area_ratio, thrust_gf,
    current_a, voltage_v``) gives, through the B-series at J = 0, the shaft
    speed ω and torque Q that make its measured thrust. Then

    1. ``K_t`` and ``I_0``: the least-squares line ``I = I_0 + Q / K_t`` over all runs;
    2. ``R``: least squares of ``V − K_e ω = I R`` over the runs named in
       ``resistance_from`` (default: all).

    Examples
    --------
    >>> m = DCMotor(5e-4, 1.5, 0.1)
    >>> from trackkit.config import Propeller
    >>> runs = []
    >>> for z, d, v in ((3, 20.0, 4.8), (2, 15.0, 4.9), (3, 30.0, 4.7)):
    ...     op = bollard(Propeller(z, d, 0.6, 0.4), m, v)
    ...     runs.append(dict(file=f"{z}{d}", blades=z, diameter_mm=d, pitch_ratio=0.6, area_ratio=0.4,
    ...                      thrust_gf=op.thrust_gf, current_a=op.current_a, voltage_v=v))
    >>> f = fit_motor(runs)
    >>> round(f.kt_nm_per_a * 1e4, 4), round(f.resistance_ohm, 4), round(f.no_load_current_a, 4)
    (5.0, 1.5, 0.1)
    """
    if len(runs) < 2:
        raise InputError(f"motor fit: expected at least two runs, found {len(runs)}")
    shaft = [
        shaft_from_thrust(
            float(r["thrust_gf"]),
            blades=int(r["blades"]),
            diameter_mm=float(r["diameter_mm"]),
            pitch_ratio=float(r["pitch_ratio"]),
            area_ratio=float(r["area_ratio"]),
        )
        for r in runs
    ]
    omega = np.array([s[0] for s in shaft])
    torque = np.array([s[1] for s in shaft])
    current = np.array([float(r["current_a"]) for r in runs])
    voltage = np.array([float(r["voltage_v"]) for r in runs])
    if np.ptp(torque) <= 0 or not np.all(np.isfinite(current)):
        raise InputError("motor fit: expected runs at different shaft torques with finite currents")
    slope, i0 = np.polyfit(torque, current, 1)
    if not slope > 0:
        raise InputError(
            f"motor fit: expected the current to rise with torque, found slope {slope:.3g} A/(N·m)"
        )
    kt = 1.0 / float(slope)
    names = [str(r["file"]) for r in runs]
    use = np.array([resistance_from is None or n in resistance_from for n in names])
    if not use.any():
        raise InputError(f"motor fit: expected runs named {list(resistance_from or [])}, found {names}")
    r_ohm = float(np.sum((voltage[use] - kt * omega[use]) * current[use]) / np.sum(current[use] ** 2))
    return MotorFit(
        kt, r_ohm, max(float(i0), 0.0), tuple(names), tuple(n for n, u in zip(names, use, strict=True) if u)
    )


# ----------------------------------------------------------------------------- supply
#: Resistance of one 30 AWG annealed-copper conductor at 20 °C (ASTM B258 wire table: 0.2546 mm, 338.6 Ω/km).
COPPER_30AWG_OHM_PER_M = 0.3386


@dataclass(frozen=True)
class Supply:
    """The supply, the tether's loop resistance, the bulk capacitor and the logic's load.

    A laboratory supply is constant-voltage up to ``current_limit_a`` (None: no
    limit), then constant-current: its voltage folds back (see the real
    RCbenchmark 1520 log in tests/test_motor.py).

    Examples
    --------
    >>> s = Supply(voltage_v=16.0, tether_resistance_ohm=0.677, capacitor_uf=1000.0)
    >>> round(s.time_constant_ms, 3)
    0.677
    """

    voltage_v: float
    tether_resistance_ohm: float
    capacitor_uf: float = 1000.0
    logic_power_w: float = 0.0
    pwm_hz: float = 20000.0
    current_limit_a: float | None = None

    def __post_init__(self) -> None:
        for name, ok, want in (
            ("voltage_v", self.voltage_v > 0, "a positive voltage"),
            ("tether_resistance_ohm", self.tether_resistance_ohm >= 0, "a resistance >= 0"),
            ("capacitor_uf", self.capacitor_uf > 0, "a positive capacitance"),
            ("pwm_hz", self.pwm_hz > 0, "a positive frequency"),
            ("logic_power_w", self.logic_power_w >= 0, "a power >= 0"),
            (
                "current_limit_a",
                self.current_limit_a is None or self.current_limit_a > 0,
                "a positive current",
            ),
        ):
            if not ok:
                raise FieldError("Supply", name, f"expected {want}, found {getattr(self, name)!r}")

    @classmethod
    def from_robot(cls, robot: Any) -> Supply:
        """From ``robot.supply`` and ``robot.tether`` (loop resistance = conductors × length × Ω/m)."""
        s, t = robot.supply, robot.tether
        return cls(
            voltage_v=s.voltage_v,
            tether_resistance_ohm=t.conductors * t.length_m * t.resistance_ohm_per_m,
            capacitor_uf=s.capacitor_uf,
            logic_power_w=s.logic_power_w,
            pwm_hz=s.pwm_hz,
            current_limit_a=s.current_limit_a,
        )

    @property
    def time_constant_ms(self) -> float:
        """``R_t C`` of the tether and the bulk capacitor."""
        return self.tether_resistance_ohm * self.capacitor_uf * 1e-3

    def ripple_v(self, armature_current_a: float, duty: float) -> float:
        """Peak-to-peak PWM ripple on the capacitor, ``I d (1 − d) / (f C)`` (the tether gives the mean)."""
        return armature_current_a * duty * (1.0 - duty) / (self.pwm_hz * self.capacitor_uf * 1e-6)


# ----------------------------------------------------------------------------- fast table
class DriveTable:
    """Thrust, current, speed and torque of one thruster vs mean armature voltage and advance speed.

    Tabulates :func:`operating_points` on a grid (``0..voltage_max_v`` by
    ``0..va_max_m_s``) and interpolates bilinearly (about a microsecond per
    call); above ``va_max_m_s`` it solves the torque match exactly (no clamp).

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> robot = load_robot()
    >>> t = DriveTable(robot.propeller, DCMotor.from_config(robot.motor), voltage_max_v=20.0)
    >>> thrust, current, _, _ = t.lookup(4.753, 0.0)
    >>> round(thrust / G_M_S2 * 1000, 1), round(current, 2)
    (79.3, 2.96)
    >>> t.lookup(4.753, 40.0)[0] < 0  # freewheeling drag far beyond the grid
    True
    """

    def __init__(
        self,
        propeller: PropellerLike,
        motor: DCMotor,
        *,
        voltage_max_v: float,
        va_max_m_s: float = 8.0,
        rho_kg_m3: float = RHO_WATER_KG_M3,
        n_voltage: int = 201,
        n_va: int = 321,
    ):
        if not (voltage_max_v > 0 and va_max_m_s > 0 and n_voltage >= 2 and n_va >= 2):
            raise InputError(
                f"DriveTable: expected positive ranges and grids of >= 2 points, found "
                f"{voltage_max_v}, {va_max_m_s}, {n_voltage}, {n_va}"
            )
        self.propeller, self.motor, self.rho_kg_m3 = propeller, motor, rho_kg_m3
        self.voltage_max_v, self.va_max_m_s = float(voltage_max_v), float(va_max_m_s)
        self.voltage_grid_v = np.linspace(0.0, voltage_max_v, n_voltage)
        self.va_grid_m_s = np.linspace(0.0, va_max_m_s, n_va)
        sol = operating_points(
            propeller, motor, self.voltage_grid_v[:, None], self.va_grid_m_s[None, :], rho_kg_m3=rho_kg_m3
        )
        self._thrust = sol["thrust_n"].tolist()
        self._current = sol["current_a"].tolist()
        self._rpm = sol["rpm"].tolist()
        self._torque = sol["torque_nm"].tolist()
        self._nv, self._nva = n_voltage - 1, n_va - 1
        self._v_step = voltage_max_v / self._nv
        self._va_step = va_max_m_s / self._nva
        self._inv_v = 1.0 / self._v_step
        self._inv_va = 1.0 / self._va_step

    def _exact(self, voltage_v: float, va: float) -> tuple[float, float, float, float]:
        dv = 1e-3
        sol = operating_points(
            self.propeller, self.motor, [voltage_v, voltage_v + dv], va, rho_kg_m3=self.rho_kg_m3
        )
        t, i = sol["thrust_n"], sol["current_a"]
        return float(t[0]), float(i[0]), float(t[1] - t[0]) / dv, float(i[1] - i[0]) / dv

    def lookup(self, voltage_v: float, advance_speed_m_s: float) -> tuple[float, float, float, float]:
        """``(thrust_n, current_a, dthrust_dv, dcurrent_dv)`` at a mean armature voltage and advance speed.

        Voltage is clipped to the grid (``0..voltage_max_v``); ``Va < 0`` is
        treated as 0, ``Va`` above the grid is solved exactly.
        """
        if advance_speed_m_s > self.va_max_m_s:
            return self._exact(min(max(voltage_v, 0.0), self.voltage_max_v), advance_speed_m_s)
        x = voltage_v * self._inv_v if voltage_v > 0.0 else 0.0
        i = int(x)
        if i >= self._nv:
            i = self._nv - 1
            if x > self._nv:
                x = self._nv
        y = advance_speed_m_s * self._inv_va if advance_speed_m_s > 0.0 else 0.0
        k = int(y)
        if k >= self._nva:
            k = self._nva - 1
        fx = x - i
        fy = y - k
        t0 = self._thrust[i]
        t1 = self._thrust[i + 1]
        c0 = self._current[i]
        c1 = self._current[i + 1]
        a = t0[k]
        ta = a + (t0[k + 1] - a) * fy
        a = t1[k]
        tb = a + (t1[k + 1] - a) * fy
        a = c0[k]
        ca = a + (c0[k + 1] - a) * fy
        a = c1[k]
        cb = a + (c1[k + 1] - a) * fy
        inv = self._inv_v
        return ta + (tb - ta) * fx, ca + (cb - ca) * fx, (tb - ta) * inv, (cb - ca) * inv

    def value(self, name: str, voltage_v: float, advance_speed_m_s: float) -> float:
        """Bilinear value of ``"rpm"`` or ``"torque_nm"`` (for the rotor lag; exact beyond the grid)."""
        if advance_speed_m_s > self.va_max_m_s:
            sol = operating_points(
                self.propeller, self.motor, voltage_v, advance_speed_m_s, rho_kg_m3=self.rho_kg_m3
            )
            return float(sol[name])
        table = self._rpm if name == "rpm" else self._torque
        x = min(max(voltage_v, 0.0), self.voltage_max_v) / self._v_step
        y = max(advance_speed_m_s, 0.0) / self._va_step
        i, k = min(int(x), self._nv - 1), min(int(y), self._nva - 1)
        fx, fy = x - i, y - k
        a = table[i][k] + (table[i][k + 1] - table[i][k]) * fy
        b = table[i + 1][k] + (table[i + 1][k + 1] - table[i + 1][k]) * fy
        return a + (b - a) * fx


class Bus:
    """The shared bus of the robot's thrusters: bus voltage under load, thrust and current per motor.

    ``V_bus = V_s − R_t (Σ d_k I_k(d_k V_bus, Va_k) + P_logic / V_bus)`` is solved
    by Newton's method from the previous solution (warm start: one or two
    steps per physics step; fresh per simulation, so deterministic).

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> robot = load_robot()
    >>> robot = load_robot(overrides={"supply.thrust_model": "electric"})
    >>> bus = Bus(Supply.from_robot(robot), drive_table(robot))
    >>> (t1, t2) = bus.thrusts_n((0.0, 0.0), (1.0, 1.0))
    >>> bus.voltage_v < robot.supply.voltage_v and t1 == t2 > 0
    True
    """

    def __init__(self, supply: Supply, table: DriveTable, *, tolerance_v: float = 1e-3, max_iter: int = 8):
        self.supply, self.table = supply, table
        self.voltage_v = supply.voltage_v
        self.currents_a: tuple[float, ...] = ()
        self.current_limited = False
        self._tol, self._max_iter = tolerance_v, max_iter

    def thrusts_n(self, advance_speeds_m_s: Sequence[float], duties: Sequence[float]) -> tuple[float, ...]:
        """Thrust (N) of each of one or two thrusters at its advance speed and duty (0..1) on the bus.

        After the call, :attr:`voltage_v` is the bus voltage and :attr:`currents_a`
        the armature currents (the bus supplies ``d_k I_k`` to motor k).
        """
        pairs = [(float(va), float(d)) for va, d in zip(advance_speeds_m_s, duties, strict=True)]
        if not 1 <= len(pairs) <= 2:
            raise InputError(f"bus: expected one or two thrusters, found {len(pairs)}")
        if len(pairs) == 1:
            top = self.pair_n(pairs[0][0], pairs[0][1], 0.0, 0.0)[0]
            self.currents_a = self.currents_a[:1]
            return (top,)
        return self.pair_n(pairs[0][0], pairs[0][1], pairs[1][0], pairs[1][1])

    def pair_n(self, va_top: float, d_top: float, va_bot: float, d_bot: float) -> tuple[float, float]:
        """Thrust (N) of the two thrusters on the shared bus (the simulator's call, once per physics step).

        Newton on ``V − V_s + R_t load(V) = 0`` (constant voltage); when the
        load then exceeds the supply's ``current_limit_a``, Newton on
        ``load(V) = I_lim`` (constant current: the supply's voltage folds back).
        """
        supply = self.supply
        vs, rt, p_logic = supply.voltage_v, supply.tether_resistance_ohm, supply.logic_power_w
        lookup = self.table.lookup
        if rt == 0.0 and p_logic == 0.0 and supply.current_limit_a is None:  # an ideal bus: no sag
            p1 = lookup(d_top * vs, va_top) if d_top > 0.0 else (0.0, 0.0, 0.0, 0.0)
            p2 = lookup(d_bot * vs, va_bot) if d_bot > 0.0 else (0.0, 0.0, 0.0, 0.0)
            self.voltage_v, self.current_limited = vs, False
            self.currents_a = (p1[1], p2[1])
            return p1[0], p2[0]
        tol = self._tol
        p1 = p2 = (0.0, 0.0, 0.0, 0.0)

        def evaluate(v: float) -> tuple[float, float]:
            nonlocal p1, p2
            load, dload = p_logic / v, -p_logic / (v * v)
            if d_top > 0.0:
                p1 = lookup(d_top * v, va_top)
                load += d_top * p1[1]
                dload += d_top * d_top * p1[3]
            if d_bot > 0.0:
                p2 = lookup(d_bot * v, va_bot)
                load += d_bot * p2[1]
                dload += d_bot * d_bot * p2[3]
            return load, dload

        v = self.voltage_v
        step = 0.0
        load = 0.0
        for _ in range(self._max_iter):
            load, dload = evaluate(v)
            step = (v - vs + rt * load) / (1.0 + rt * dload)
            v -= step
            if -tol < step < tol:
                break
        limit = supply.current_limit_a
        self.current_limited = limit is not None and load > limit
        if limit is not None and self.current_limited:
            for _ in range(self._max_iter):
                load, dload = evaluate(v)
                step = (load - limit) / dload if dload > 1e-9 else 0.0
                step = min(step, 0.5 * v)  # keep the bus positive
                v -= step
                if -tol < step < tol:
                    break
        self.voltage_v = v
        # the last step is below the tolerance: correct each point linearly instead of a new lookup
        t1 = p1[0] - p1[2] * d_top * step if d_top > 0.0 else 0.0
        t2 = p2[0] - p2[2] * d_bot * step if d_bot > 0.0 else 0.0
        i1 = p1[1] - p1[3] * d_top * step if d_top > 0.0 else 0.0
        i2 = p2[1] - p2[3] * d_bot * step if d_bot > 0.0 else 0.0
        self.currents_a = (i1, i2)
        return t1, t2


def robot_drive(robot: Any) -> tuple[Supply, DCMotor]:
    """The supply and motor the simulator uses, by ``robot.supply.thrust_model``.

    ``"electric"``: the supply, tether, MOSFETs and the fitted motor constants.
    ``"nominal"``: the paper's nominal line on an ideal bus at the motor's rated
    voltage (no tether, no logic load), i.e. duty scales the rated voltage.

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> supply, motor = robot_drive(load_robot(overrides={"supply.thrust_model": "electric"}))
    >>> supply.voltage_v, round(supply.tether_resistance_ohm, 4)
    (16.0, 0.6772)
    """
    if robot.supply.thrust_model == "nominal":
        v = float(robot.motor.voltage_v)
        return Supply(voltage_v=v, tether_resistance_ohm=0.0, capacitor_uf=robot.supply.capacitor_uf), (
            DCMotor.nominal(robot.motor)
        )
    motor = DCMotor.from_config(robot.motor, switch_resistance_ohm=robot.supply.switch_resistance_ohm)
    return Supply.from_robot(robot), motor


def drive_table(robot: Any, *, rho_kg_m3: float | None = None) -> DriveTable:
    """The robot's propeller on its motor (:func:`robot_drive`), tabulated up to 1.05 × the supply voltage."""
    supply, motor = robot_drive(robot)
    rho = robot.hydro.rho_water_kg_m3 if rho_kg_m3 is None else rho_kg_m3
    return _drive_table(robot.propeller, motor, 1.05 * supply.voltage_v, rho)


_TABLES: dict[tuple, DriveTable] = {}


def _drive_table(propeller: Any, motor: DCMotor, voltage_max_v: float, rho: float) -> DriveTable:
    key = (propeller, motor, voltage_max_v, rho)
    if key not in _TABLES:
        if len(_TABLES) > 16:
            _TABLES.clear()
        _TABLES[key] = DriveTable(propeller, motor, voltage_max_v=voltage_max_v, rho_kg_m3=rho)
    return _TABLES[key]


__all__ = [
    "COPPER_30AWG_OHM_PER_M",
    "Bus",
    "DCMotor",
    "DriveTable",
    "ElectricalPoint",
    "MotorFit",
    "Supply",
    "TorqueLine",
    "advance_curves",
    "bollard",
    "choose_motor",
    "drive_table",
    "fit_motor",
    "operating_points",
    "robot_drive",
    "shaft_from_thrust",
    "sweep",
    "with_electrics",
]
