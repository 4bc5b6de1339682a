"""Wageningen B-series propellers against a DC motor: open water, bollard and advance.

The open-water coefficients come from the Oosterveld & van Oossanen (1975)
regression (39 KT terms, 47 KQ terms), bundled in the package as
``trackkit/data/bseries_oo1975.toml`` (each term ``[C, s, t, u, v]``)::

    KT = Σ C · J^s · (P/D)^t · (AE/A0)^u · Z^v        (and the same for KQ)
    KT = T / (ρ n² D⁴),  KQ = Q / (ρ n² D⁵),  J = Va / (n D),  η0 = J KT / (2π KQ)

with ``n`` in rev/s. The optional Reynolds correction (``reynolds=`` above
2e6, the literature form with x = log10(Rn) − 0.301) is added to KT and KQ;
at or below 2e6 it is not applied (it vanishes there by construction).

Reynolds number at 0.75 R (:func:`reynolds_075r`) uses the B-series chord
``c(0.75R) = 2.073 (AE/A0) D / Z`` and the blade-section speed
``sqrt(Va² + (0.75 π n D)²)``, with ν = 1.0e-6 m²/s (fresh water near 20 °C).
The regression's basis is Rn ≈ 2e6; this robot's propellers run at a few 1e4,
so the model is an extrapolation there and every operating point carries a
warning when Rn < 2e5 (:data:`REYNOLDS_WARN_BELOW`).

Motor: a straight torque–speed line ``Q_m(n) = Q_stall (1 − n / n_0)``: the
paper's nominal 8520 line (robot config ``[motor]`` ``stall_torque_mNm``,
``no_load_rpm``), or the line of the electrical model at a given armature
voltage (:meth:`trackkit.motor.DCMotor.torque_line`; any object with those two
attributes). The operating point solves ``KQ(J) ρ n² D⁵ = Q_m(n)``; at J = 0
(bollard) it is the positive root of a quadratic, then ``T = KT ρ n² D⁴``.

In advance (:func:`solve_line_points`): at advance speed ``Va > 0`` the
propeller torque ``ρ D⁵ n² KQ(Va / (n D))`` rises monotonically with ``n``, so
the match has one root, found by bisection between the zero-torque speed
``n = Va / (D J_q0)`` (J_q0: where KQ = 0) and the line's no-load speed, at any
``Va`` (no clamp). When the flow is so fast that even the no-load speed gives
J > J_q0, the propeller freewheels at J = J_q0 (zero shaft torque) and its
thrust is ``KT(J_q0) ρ n² D⁴`` (negative: drag). ``Va < 0`` (flow from behind)
is outside the regression and is treated as ``Va = 0``.
:func:`solve_operating_points` scales the nominal line by duty
(``Q_m = d Q_stall − Q_stall n / n_0``); the simulator's thrust comes from the
electrical model instead (:class:`trackkit.motor.DriveTable`).

Examples
--------
>>> kt, kq = kt_kq(0.0, blades=3, pitch_ratio=0.6, area_ratio=0.40)
>>> round(float(kt), 5), round(float(kq), 6)
(0.22804, 0.021477)
>>> from trackkit.config import load_robot
>>> op = bollard_point(load_robot().propeller, load_robot().motor)
>>> round(op.thrust_gf, 1), round(op.rpm)
(78.6, 8727)
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from trackkit.bundled import bundled_path
from trackkit.constants import G_M_S2, RHO_WATER_KG_M3
from trackkit.errors import InputError

TABLE_PATH = bundled_path("data", "bseries_oo1975.toml")

NU_WATER_M2_S = 1.0e-6
"""Kinematic viscosity of fresh water near 20 °C."""
REYNOLDS_BASIS = 2.0e6
"""The regression's Reynolds basis; the correction applies above it."""
REYNOLDS_WARN_BELOW = 2.0e5
"""Operating points below this Rn(0.75R) (a decade under the basis) carry a warning."""


class MotorLike(Protocol):
    """Anything with the motor line of ``trackkit.config.Motor`` (read-only, as frozen dataclasses)."""

    @property
    def stall_torque_mNm(self) -> float: ...
    @property
    def no_load_rpm(self) -> float: ...


class PropellerLike(Protocol):
    """Anything with the fields of ``trackkit.config.Propeller`` (read-only, as frozen dataclasses)."""

    @property
    def blades(self) -> int: ...
    @property
    def diameter_mm(self) -> float: ...
    @property
    def pitch_ratio(self) -> float: ...
    @property
    def area_ratio(self) -> float: ...


# ----------------------------------------------------------------------------- the table
@dataclass(frozen=True)
class BSeriesTable:
    """The regression terms: ``kt``, ``kq`` of shape (n, 5) ``[C, s, t, u, v]``;
    ``dkt``, ``dkq`` of shape (n, 6) with the exponent ``w`` of x = log10(Rn) − 0.301."""

    kt: np.ndarray
    kq: np.ndarray
    dkt: np.ndarray
    dkq: np.ndarray


@lru_cache(maxsize=1)
def load_table(path: str | Path = TABLE_PATH) -> BSeriesTable:
    """Load the bundled coefficient table (cached).

    Examples
    --------
    >>> t = load_table()
    >>> t.kt.shape, t.kq.shape
    ((39, 5), (47, 5))
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        arrays = {
            key: np.array(data[section]["terms"], dtype=float)
            for key, section in (("kt", "kt"), ("kq", "kq"), ("dkt", "reynolds_dkt"), ("dkq", "reynolds_dkq"))
        }
    except (OSError, KeyError, tomllib.TOMLDecodeError, ValueError) as exc:
        raise InputError(f"{path}: expected the B-series coefficient table, found {exc}") from None
    return BSeriesTable(**arrays)


def _geometry_factor(terms: np.ndarray, pitch_ratio: float, area_ratio: float, blades: float) -> np.ndarray:
    """Per-term factor C · (P/D)^t · (AE/A0)^u · Z^v."""
    return terms[:, 0] * pitch_ratio ** terms[:, 2] * area_ratio ** terms[:, 3] * blades ** terms[:, 4]


def j_polynomials(
    *, blades: int, pitch_ratio: float, area_ratio: float, reynolds: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """KT and KQ as polynomials in J for one propeller: coefficients of J^0..J^3.

    Parameters
    ----------
    blades, pitch_ratio, area_ratio : number
        Z, P/D and AE/A0.
    reynolds : float, optional
        Rn(0.75R); the correction is included when above 2e6.

    Returns
    -------
    (ndarray, ndarray)
        ``kt_c``, ``kq_c`` with ``KT(J) = Σ kt_c[s] J^s``.

    Examples
    --------
    >>> kt_c, kq_c = j_polynomials(blades=4, pitch_ratio=1.0, area_ratio=0.70)
    >>> round(float(kt_c[0]), 5)
    0.45474
    """
    _check_geometry(blades, pitch_ratio, area_ratio)
    table = load_table()
    out = []
    for terms, dterms in ((table.kt, table.dkt), (table.kq, table.dkq)):
        coef = np.zeros(4)
        np.add.at(coef, terms[:, 1].astype(int), _geometry_factor(terms, pitch_ratio, area_ratio, blades))
        if reynolds is not None and reynolds > REYNOLDS_BASIS:
            coef += _correction_coefficients(dterms, pitch_ratio, area_ratio, blades, reynolds)
        out.append(coef)
    return out[0], out[1]


def _correction_coefficients(
    dterms: np.ndarray, pitch_ratio: float, area_ratio: float, blades: float, reynolds: float
) -> np.ndarray:
    x = math.log10(reynolds) - 0.301
    coef = np.zeros(4)
    factor = _geometry_factor(dterms, pitch_ratio, area_ratio, blades) * x ** dterms[:, 5]
    np.add.at(coef, dterms[:, 1].astype(int), factor)
    return coef


def _check_geometry(blades: float, pitch_ratio: float, area_ratio: float) -> None:
    if not (isinstance(blades, int | np.integer) and 2 <= blades <= 7):
        raise InputError(f"propeller: expected an integer blade count 2..7, found {blades!r}")
    if not (0.3 <= pitch_ratio <= 1.6):
        raise InputError(f"propeller: expected pitch ratio P/D in 0.3..1.6, found {pitch_ratio!r}")
    if not (0.2 <= area_ratio <= 1.2):
        raise InputError(f"propeller: expected area ratio AE/A0 in 0.2..1.2, found {area_ratio!r}")


def _polyval(coef: np.ndarray, j: Any) -> Any:
    return coef[0] + j * (coef[1] + j * (coef[2] + j * coef[3]))


def kt_kq(
    j: float | np.ndarray,
    *,
    blades: int,
    pitch_ratio: float,
    area_ratio: float,
    reynolds: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Open-water thrust and torque coefficients KT, KQ at advance ratio ``j``.

    Parameters
    ----------
    j : float or array
        Advance ratio J = Va / (n D).
    blades, pitch_ratio, area_ratio : number
        Z, P/D, AE/A0.
    reynolds : float, optional
        Rn(0.75R); above 2e6 the Reynolds correction is added, else ignored.

    Returns
    -------
    (ndarray, ndarray)
        KT and KQ, the shape of ``j``.

    Examples
    --------
    >>> kt, kq = kt_kq([0.0, 0.4, 0.8], blades=4, pitch_ratio=1.0, area_ratio=0.70)
    >>> np.round(kt, 5).tolist(), np.round(kq, 6).tolist()
    ([0.45474, 0.31425, 0.12973], [0.067538, 0.04921, 0.023973])
    """
    kt_c, kq_c = j_polynomials(
        blades=blades, pitch_ratio=pitch_ratio, area_ratio=area_ratio, reynolds=reynolds
    )
    jj = np.asarray(j, dtype=float)
    return _polyval(kt_c, jj), _polyval(kq_c, jj)


def reynolds_correction(
    j: float | np.ndarray,
    *,
    blades: int,
    pitch_ratio: float,
    area_ratio: float,
    reynolds: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The Reynolds corrections ΔKT, ΔKQ at any Rn (defined for Rn > 2e6).

    :func:`kt_kq` adds these above 2e6; this function evaluates them anywhere,
    e.g. to check they vanish at the basis Rn = 2e6.

    Examples
    --------
    >>> dkt, dkq = reynolds_correction(0.5, blades=4, pitch_ratio=1.0, area_ratio=0.7, reynolds=2e6)
    >>> abs(float(dkt)) < 1e-4
    True
    """
    _check_geometry(blades, pitch_ratio, area_ratio)
    table = load_table()
    jj = np.asarray(j, dtype=float)
    dkt = _correction_coefficients(table.dkt, pitch_ratio, area_ratio, blades, reynolds)
    dkq = _correction_coefficients(table.dkq, pitch_ratio, area_ratio, blades, reynolds)
    return _polyval(dkt, jj), _polyval(dkq, jj)


def open_water(
    j: float | np.ndarray,
    *,
    blades: int,
    pitch_ratio: float,
    area_ratio: float,
    reynolds: float | None = None,
) -> dict[str, np.ndarray]:
    """Open-water curves: ``j``, ``kt``, ``kq`` and ``eta0`` = J KT / (2π KQ).

    Examples
    --------
    >>> ow = open_water([0.4, 0.8], blades=4, pitch_ratio=1.0, area_ratio=0.70)
    >>> np.round(ow["eta0"], 4).tolist()
    [0.4065, 0.689]
    """
    jj = np.asarray(j, dtype=float)
    kt, kq = kt_kq(jj, blades=blades, pitch_ratio=pitch_ratio, area_ratio=area_ratio, reynolds=reynolds)
    with np.errstate(divide="ignore", invalid="ignore"):
        eta0 = jj * kt / (2 * np.pi * kq)
    return {"j": jj, "kt": kt, "kq": kq, "eta0": eta0}


def reynolds_075r(
    *,
    diameter_mm: float | np.ndarray,
    rpm: float | np.ndarray,
    blades: int,
    area_ratio: float,
    advance_speed_m_s: float | np.ndarray = 0.0,
    nu_m2_s: float = NU_WATER_M2_S,
) -> np.ndarray:
    """Reynolds number of the blade section at 0.75 R.

    ``Rn = c(0.75R) · sqrt(Va² + (0.75 π n D)²) / ν`` with the B-series chord
    ``c(0.75R) = 2.073 (AE/A0) D / Z``.

    Examples
    --------
    >>> round(float(reynolds_075r(diameter_mm=20, rpm=8727, blades=3, area_ratio=0.4)))
    37890
    """
    d_m = np.asarray(diameter_mm, dtype=float) / 1000.0
    n_rps = np.asarray(rpm, dtype=float) / 60.0
    chord_m = 2.073 * area_ratio * d_m / blades
    speed = np.hypot(np.asarray(advance_speed_m_s, dtype=float), 0.75 * np.pi * n_rps * d_m)
    return chord_m * speed / nu_m2_s


def reynolds_warning(reynolds: float) -> str | None:
    """The extrapolation warning for an Rn far below the regression's basis, or None.

    Examples
    --------
    >>> reynolds_warning(3.8e4)[:40]
    'Rn(0.75R) = 3.8e+04 is far below the B-s'
    """
    if reynolds < REYNOLDS_WARN_BELOW:
        return (
            f"Rn(0.75R) = {reynolds:.2g} is far below the B-series regression's basis "
            f"(~{REYNOLDS_BASIS:.0e}): the model is an extrapolation at this scale"
        )
    return None


#: Expanded area ratios of the tested B-series models per blade count (Kuiper 1992);
#: the regression was fitted to these, at P/D 0.5..1.4.
TESTED_AREA_RATIOS = {
    2: (0.30, 0.30),
    3: (0.35, 0.80),
    4: (0.40, 1.00),
    5: (0.45, 1.05),
    6: (0.50, 0.80),
    7: (0.55, 0.85),
}


def geometry_warning(blades: int, pitch_ratio: float, area_ratio: float) -> str | None:
    """A warning when (Z, AE/A0, P/D) lies outside the tested series, or None.

    Examples
    --------
    >>> geometry_warning(2, 0.6, 0.40)
    'B2-40 lies outside the tested B-series (Z = 2: AE/A0 0.3 only): the regression extrapolates'
    >>> geometry_warning(3, 0.6, 0.40) is None
    True
    """
    lo, hi = TESTED_AREA_RATIOS.get(int(blades), (math.nan, math.nan))
    name = f"B{blades}-{round(area_ratio * 100)}"
    problems = []
    if not (lo - 1e-9 <= area_ratio <= hi + 1e-9):
        span = f"AE/A0 {lo:g} only" if lo == hi else f"AE/A0 {lo:g}..{hi:g}"
        problems.append(f"Z = {blades}: {span}")
    if not (0.5 - 1e-9 <= pitch_ratio <= 1.4 + 1e-9):
        problems.append(f"P/D 0.5..1.4, found {pitch_ratio:g}")
    if problems:
        return f"{name} lies outside the tested B-series ({'; '.join(problems)}): the regression extrapolates"
    return None


# ----------------------------------------------------------------------------- bollard
@dataclass(frozen=True)
class OperatingPoint:
    """A torque-matched operating point of propeller and motor.

    Attributes
    ----------
    rpm : float
        Shaft speed.
    torque_mNm : float
        Shaft torque (propeller = motor).
    thrust_gf : float
        Thrust in gram-force.
    kt, kq : float
        Coefficients at the operating point.
    reynolds : float
        Rn at 0.75 R.
    j : float
        Advance ratio (0 for the bollard point).
    warnings : tuple of str
        E.g. the low-Reynolds extrapolation warning.
    """

    rpm: float
    torque_mNm: float
    thrust_gf: float
    kt: float
    kq: float
    reynolds: float
    j: float = 0.0
    warnings: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, float]:
        """The documented JSON keys: ``kt, kq, rpm, torque_mNm, thrust_gf, reynolds``."""
        return {
            "kt": self.kt,
            "kq": self.kq,
            "rpm": self.rpm,
            "torque_mNm": self.torque_mNm,
            "thrust_gf": self.thrust_gf,
            "reynolds": self.reynolds,
        }


def _check_motor(motor: MotorLike) -> tuple[float, float]:
    q_stall = float(motor.stall_torque_mNm) / 1000.0
    n0 = float(motor.no_load_rpm) / 60.0
    if not (q_stall > 0 and n0 > 0):
        raise InputError(
            f"motor: expected positive stall_torque_mNm and no_load_rpm, "
            f"found {motor.stall_torque_mNm!r} and {motor.no_load_rpm!r}"
        )
    return q_stall, n0


def bollard_sweep(
    diameter_mm: float | np.ndarray,
    *,
    blades: int,
    pitch_ratio: float,
    area_ratio: float,
    motor: MotorLike,
    rho_kg_m3: float = RHO_WATER_KG_M3,
    reynolds_correction: bool = False,
) -> dict[str, np.ndarray]:
    """Torque-matched bollard (J = 0) points for an array of diameters, vectorised.

    Solves ``KQ ρ n² D⁵ = Q_stall (1 − n / n_0)`` for n (rev/s), then
    ``T = KT ρ n² D⁴``. With ``reynolds_correction`` the correction is applied
    at the Rn of the uncorrected point (a no-op below 2e6, i.e. at this scale).

    Returns
    -------
    dict of ndarray
        ``diameter_mm, rpm, torque_mNm, thrust_gf, kt, kq, reynolds``.

    Examples
    --------
    >>> from trackkit.config import Motor
    >>> m = Motor("8520", stall_torque_mNm=1.8, no_load_rpm=45000.0)
    >>> s = bollard_sweep([15, 30], blades=2, pitch_ratio=0.6, area_ratio=0.4, motor=m)
    >>> np.round(s["thrust_gf"], 1).tolist(), np.round(s["rpm"]).tolist()
    ([81.3, 58.8], [16261.0, 3456.0])
    """
    q_stall, n0 = _check_motor(motor)
    d_mm = np.asarray(diameter_mm, dtype=float)
    if np.any(~np.isfinite(d_mm)) or np.any(d_mm <= 0):
        raise InputError(f"propeller: expected positive diameters in mm, found {d_mm.tolist()!r}")
    geometry: dict[str, Any] = {"blades": blades, "pitch_ratio": pitch_ratio, "area_ratio": area_ratio}
    kt, kq = kt_kq(0.0, **geometry)
    n, kt_a, kq_a = _bollard_n(d_mm / 1000.0, float(kt), float(kq), q_stall, n0, rho_kg_m3)
    rn = reynolds_075r(diameter_mm=d_mm, rpm=n * 60.0, blades=blades, area_ratio=area_ratio)
    if reynolds_correction and np.any(rn > REYNOLDS_BASIS):
        kt_a = np.empty_like(d_mm)
        kq_a = np.empty_like(d_mm)
        n = n.copy()
        for i, (d_i, rn_i) in enumerate(np.broadcast(d_mm, rn)):
            kt_i, kq_i = kt_kq(0.0, **geometry, reynolds=float(rn_i))
            n_i, _, _ = _bollard_n(np.array(d_i / 1000.0), float(kt_i), float(kq_i), q_stall, n0, rho_kg_m3)
            n.flat[i], kt_a.flat[i], kq_a.flat[i] = float(n_i), float(kt_i), float(kq_i)
        rn = reynolds_075r(diameter_mm=d_mm, rpm=n * 60.0, blades=blades, area_ratio=area_ratio)
    d_m = d_mm / 1000.0
    thrust_n = kt_a * rho_kg_m3 * n**2 * d_m**4
    torque_nm = kq_a * rho_kg_m3 * n**2 * d_m**5
    return {
        "diameter_mm": d_mm,
        "rpm": n * 60.0,
        "torque_mNm": torque_nm * 1000.0,
        "thrust_gf": thrust_n / G_M_S2 * 1000.0,
        "kt": kt_a,
        "kq": kq_a,
        "reynolds": rn,
    }


def _bollard_n(
    d_m: np.ndarray, kt: float, kq: float, q_stall: float, n0: float, rho: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a = kq * rho * d_m**5
    b = q_stall / n0
    n = 2.0 * q_stall / (b + np.sqrt(b * b + 4.0 * a * q_stall))  # stable form of the positive root
    return n, np.full_like(d_m, kt), np.full_like(d_m, kq)


def bollard_point(
    propeller: PropellerLike,
    motor: MotorLike,
    *,
    rho_kg_m3: float = RHO_WATER_KG_M3,
    reynolds_correction: bool = False,
) -> OperatingPoint:
    """The bollard (J = 0) operating point of ``propeller`` on ``motor``'s torque line.

    Examples
    --------
    >>> from trackkit.config import Motor, Propeller
    >>> op = bollard_point(Propeller(2, 20.0, 0.6, 0.4), Motor("8520", 1.8, 45000.0))
    >>> round(op.thrust_gf, 1), round(op.rpm), len(op.warnings)
    (76.7, 8880, 2)
    """
    s = bollard_sweep(
        propeller.diameter_mm,
        blades=propeller.blades,
        pitch_ratio=propeller.pitch_ratio,
        area_ratio=propeller.area_ratio,
        motor=motor,
        rho_kg_m3=rho_kg_m3,
        reynolds_correction=reynolds_correction,
    )
    rn = float(s["reynolds"])
    warnings = [
        w
        for w in (
            reynolds_warning(rn),
            geometry_warning(propeller.blades, propeller.pitch_ratio, propeller.area_ratio),
        )
        if w
    ]
    return OperatingPoint(
        rpm=float(s["rpm"]),
        torque_mNm=float(s["torque_mNm"]),
        thrust_gf=float(s["thrust_gf"]),
        kt=float(s["kt"]),
        kq=float(s["kq"]),
        reynolds=rn,
        j=0.0,
        warnings=tuple(warnings),
    )


def sweep_rows(
    diameters_mm: np.ndarray,
    *,
    blades: tuple[int, ...] = (2, 3),
    pitch_ratio: float = 0.6,
    area_ratio: float = 0.40,
    motor: MotorLike,
    rho_kg_m3: float = RHO_WATER_KG_M3,
    reynolds_correction: bool = False,
) -> list[dict[str, float]]:
    """Thrust-vs-diameter table: one row per (diameter, blade count) with the bollard keys.

    Each row holds ``diameter_mm``, ``blades`` and the :meth:`OperatingPoint.to_dict`
    keys ``kt, kq, rpm, torque_mNm, thrust_gf, reynolds``; rows are ordered by
    diameter, then blade count.

    Examples
    --------
    >>> from trackkit.config import Motor
    >>> rows = sweep_rows(np.array([20.0]), motor=Motor("8520", 1.8, 45000.0))
    >>> [(r["blades"], round(r["thrust_gf"], 1)) for r in rows]
    [(2, 76.7), (3, 78.6)]
    """
    d = np.asarray(diameters_mm, dtype=float)
    sweeps = {
        z: bollard_sweep(
            d,
            blades=z,
            pitch_ratio=pitch_ratio,
            area_ratio=area_ratio,
            motor=motor,
            rho_kg_m3=rho_kg_m3,
            reynolds_correction=reynolds_correction,
        )
        for z in blades
    }
    keys = ("kt", "kq", "rpm", "torque_mNm", "thrust_gf", "reynolds")
    return [
        {"diameter_mm": float(d[i]), "blades": int(z), **{k: float(sweeps[z][k][i]) for k in keys}}
        for i in range(len(d))
        for z in blades
    ]


def motor_torque_mNm(rpm: float | np.ndarray, motor: MotorLike, duty: float = 1.0) -> np.ndarray:
    """The motor line at duty ``d``: ``Q = d Q_stall − Q_stall n / n_0`` (mN·m, clipped at 0).

    Examples
    --------
    >>> from trackkit.config import Motor
    >>> np.round(motor_torque_mNm([0, 22500, 45000], Motor("m", 1.8, 45000.0)), 6).tolist()
    [1.8, 0.9, 0.0]
    """
    q_stall, n0 = _check_motor(motor)
    n = np.asarray(rpm, dtype=float) / 60.0
    return np.maximum(duty * q_stall - q_stall * n / n0, 0.0) * 1000.0


# ----------------------------------------------------------------------------- advance
def _first_positive_root(coef: np.ndarray, j_hi: float = 3.0) -> float:
    """Smallest J > 0 where the cubic ``coef`` crosses zero (``j_hi`` if it does not)."""
    roots = np.roots(coef[::-1])
    real = sorted(r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0)
    return float(real[0]) if real else j_hi


def solve_operating_points(
    advance_speed_m_s: float | np.ndarray,
    duty: float | np.ndarray,
    *,
    propeller: PropellerLike,
    motor: MotorLike,
    rho_kg_m3: float = RHO_WATER_KG_M3,
    iterations: int = 60,
) -> dict[str, np.ndarray]:
    """Torque-matched points on the duty-scaled motor line ``Q = d Q_stall − Q_stall n / n_0``.

    The paper's nominal line scaled by duty (see the module docstring); the
    electrical model (:mod:`trackkit.motor`) calls :func:`solve_line_points`
    with its own zero-speed torque and slope instead.

    Returns
    -------
    dict of ndarray
        ``rpm, torque_nm, thrust_n, j`` with the broadcast shape of the inputs.

    Examples
    --------
    >>> from trackkit.config import Motor, Propeller
    >>> p, m = Propeller(3, 20.0, 0.6, 0.4), Motor("8520", 1.8, 45000.0)
    >>> s = solve_operating_points([0.0, 0.5], 1.0, propeller=p, motor=m)
    >>> np.round(s["thrust_n"] / G_M_S2 * 1000, 1).tolist()
    [78.6, 74.3]
    """
    q_stall, n0 = _check_motor(motor)
    d = np.clip(np.asarray(duty, dtype=float), 0.0, 1.0)
    return solve_line_points(
        advance_speed_m_s,
        d * q_stall,
        q_stall / n0,
        propeller=propeller,
        rho_kg_m3=rho_kg_m3,
        iterations=iterations,
    )


def solve_line_points(
    advance_speed_m_s: float | np.ndarray,
    zero_speed_torque_nm: float | np.ndarray,
    torque_slope_nm_per_rps: float | np.ndarray,
    *,
    propeller: PropellerLike,
    rho_kg_m3: float = RHO_WATER_KG_M3,
    iterations: int = 60,
) -> dict[str, np.ndarray]:
    """Exact torque-matched points on straight motor lines ``Q_m(n) = Q_0 − s n`` (broadcast).

    ``Q_0`` is the motor's torque at zero speed (N·m) and ``s`` the line's
    slope (N·m per rev/s, positive). At ``Va > 0`` the propeller torque
    ``ρ D⁵ n² KQ(Va / (n D))`` rises with ``n``, so the match has one root,
    found by bisection between the zero-torque speed ``Va / (D J_q0)`` and the
    line's no-load speed ``Q_0 / s``; there is no limit on ``Va``. When even
    the no-load speed gives J above J_q0 (or ``Q_0 <= 0``) the propeller
    freewheels at J = J_q0 with zero shaft torque and a (negative) thrust
    ``KT(J_q0) ρ n² D⁴``. ``Va < 0`` is treated as 0 (outside the regression).

    Returns
    -------
    dict of ndarray
        ``rpm, torque_nm, thrust_n, j`` with the broadcast shape of the inputs.

    Examples
    --------
    >>> from trackkit.config import Propeller
    >>> p = Propeller(3, 20.0, 0.6, 0.4)
    >>> s = solve_line_points([0.0, 5.0], 1.8e-3, 1.8e-3 / 750.0, propeller=p)
    >>> np.round(s["thrust_n"] / G_M_S2 * 1000, 1).tolist()
    [78.6, -24.0]
    """
    _check_geometry(propeller.blades, propeller.pitch_ratio, propeller.area_ratio)
    d_m = float(propeller.diameter_mm) / 1000.0
    if not d_m > 0:
        raise InputError(f"propeller: expected a positive diameter_mm, found {propeller.diameter_mm!r}")
    kt_c, kq_c = j_polynomials(
        blades=propeller.blades, pitch_ratio=propeller.pitch_ratio, area_ratio=propeller.area_ratio
    )
    j_q0 = _first_positive_root(kq_c)
    va, q0, slope = np.broadcast_arrays(
        np.maximum(np.asarray(advance_speed_m_s, dtype=float), 0.0),
        np.asarray(zero_speed_torque_nm, dtype=float),
        np.asarray(torque_slope_nm_per_rps, dtype=float),
    )
    va, q0, slope = va.astype(float), q0.astype(float), slope.astype(float)
    if np.any(~(slope > 0)):
        raise InputError(f"motor line: expected a positive torque slope, found {np.min(slope)!r}")
    rho_d5 = rho_kg_m3 * d_m**5
    n_no_load = np.maximum(q0, 0.0) / slope
    n_free = va / (d_m * j_q0)  # zero-torque speed at this advance speed
    powered = (n_free < n_no_load) & (q0 > 0)
    # Bisection on n in [n_free, n_no_load]: g rises with n (more load, less motor torque).
    lo = np.where(powered, n_free, 0.0)
    hi = np.where(powered, n_no_load, 1.0)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            j = np.where(mid > 0, va / (mid * d_m), 0.0)
        g = rho_d5 * mid**2 * _polyval(kq_c, j) - (q0 - slope * mid)
        up = g > 0
        hi = np.where(up, mid, hi)
        lo = np.where(up, lo, mid)
    n = np.where(powered, 0.5 * (lo + hi), n_free)
    with np.errstate(divide="ignore", invalid="ignore"):
        j = np.where(n > 0, va / (n * d_m), 0.0)
    j = np.where(powered, j, j_q0)
    kt = _polyval(kt_c, j)
    kq = np.where(powered, _polyval(kq_c, j), 0.0)
    return {
        "rpm": n * 60.0,
        "torque_nm": kq * rho_d5 * n**2,
        "thrust_n": kt * rho_kg_m3 * n**2 * d_m**4,
        "j": j,
    }


__all__ = [
    "G_M_S2",
    "NU_WATER_M2_S",
    "REYNOLDS_BASIS",
    "REYNOLDS_WARN_BELOW",
    "RHO_WATER_KG_M3",
    "TESTED_AREA_RATIOS",
    "BSeriesTable",
    "OperatingPoint",
    "bollard_point",
    "bollard_sweep",
    "geometry_warning",
    "j_polynomials",
    "kt_kq",
    "load_table",
    "motor_torque_mNm",
    "open_water",
    "reynolds_075r",
    "reynolds_correction",
    "reynolds_warning",
    "solve_line_points",
    "solve_operating_points",
    "sweep_rows",
]
