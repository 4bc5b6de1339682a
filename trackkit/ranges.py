"""The physical range of every numeric config field, in one table.

Every number read from a robot config, a protocol, a dynamometer session or a
``--set`` override is checked here once, at the edge (:func:`trackkit.schema.build`):

* every number must be finite: NaN and ±inf are refused for every field;
* a field listed in :data:`RANGES` must lie in its range, with its unit in the
  message (``robot.toml: field 'body.mass_g': expected a mass in [1, 100000] g,
  found 1e-09``);
* a field not listed must still have a magnitude of at most :data:`MAX_MAGNITUDE`;
* the cost of a simulated run is bounded (:data:`RUN_COST_MAX_STEPS`), with the
  bound in the message (:func:`check_run_cost`);
* numeric command-line options are finite too, and within :data:`OPTION_RANGES`
  where listed (the CLI checks them before a command runs).

Percentages of duty are in 0–100 and refused above, never clipped. The limits are
generous physical bounds (what any palm-to-hand-scale robot and lab setup could
have), not the paper's values: they exist to stop nonsense and runaway cost, not
to judge a design.

Field names are dotted paths inside the file; ``*`` matches one path element,
a list item is ``[]`` (``phase[].duration_s``).
"""

from __future__ import annotations

import dataclasses
import fnmatch
import functools
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from trackkit.errors import FieldError, InputError


@dataclass(frozen=True)
class Range:
    """A closed or half-open interval with its unit and what the quantity is."""

    lo: float
    hi: float
    unit: str
    what: str = "a value"
    lo_open: bool = False

    def contains(self, value: float) -> bool:
        return (value > self.lo if self.lo_open else value >= self.lo) and value <= self.hi

    def describe(self) -> str:
        left = "(" if self.lo_open else "["
        unit = f" {self.unit}" if self.unit else ""
        return f"{self.what} in {left}{self.lo:g}, {self.hi:g}]{unit}"


def _pos(hi: float, unit: str, what: str) -> Range:
    return Range(0.0, hi, unit, what, lo_open=True)


def _nonneg(hi: float, unit: str, what: str) -> Range:
    return Range(0.0, hi, unit, what)


_PCT = Range(0.0, 100.0, "%", "a duty percentage")
_GAIN = Range(0.0, 1e4, "", "a controller gain")
_SCALE = _nonneg(100.0, "", "a scale factor")

#: Which config a table applies to is the first key: the dataclass built at the top.
RANGES: dict[str, dict[str, Range]] = {
    "Robot": {
        "body.length_mm": _pos(5000.0, "mm", "a length"),
        "body.mass_g": Range(1.0, 1e5, "g", "a mass"),
        "body.mass_breakdown_g.*": _nonneg(1e5, "g", "a mass"),
        "body.pitch_inertia_kg_m2": _pos(10.0, "kg m^2", "an inertia"),
        "hull.*.max_width_mm": _pos(5000.0, "mm", "a length"),
        "hull.*.length_mm": _pos(5000.0, "mm", "a length"),
        "motor.stall_torque_mNm": _pos(1e5, "mN m", "a torque"),
        "motor.no_load_rpm": _pos(1e6, "rpm", "a speed"),
        "motor.voltage_v": _pos(1000.0, "V", "a voltage"),
        "motor.kt_mNm_per_a": _pos(1000.0, "mN m/A", "a torque constant"),
        "motor.winding_resistance_ohm": _pos(1000.0, "ohm", "a resistance"),
        "motor.no_load_current_a": _nonneg(100.0, "A", "a current"),
        "supply.voltage_v": _pos(1000.0, "V", "a voltage"),
        "supply.capacitor_uf": _nonneg(1e7, "uF", "a capacitance"),
        "supply.switch_resistance_ohm": _nonneg(100.0, "ohm", "a resistance"),
        "supply.logic_power_w": _nonneg(1000.0, "W", "a power"),
        "supply.pwm_hz": _pos(1e7, "Hz", "a frequency"),
        "supply.current_limit_a": _pos(1000.0, "A", "a current"),
        "tether.length_m": _nonneg(1000.0, "m", "a length"),
        "tether.conductors": Range(1, 100, "", "a conductor count"),
        "tether.resistance_ohm_per_m": _nonneg(1000.0, "ohm/m", "a resistance per length"),
        "propeller.blades": Range(2, 7, "", "a blade count (B-series)"),
        "propeller.diameter_mm": _pos(2000.0, "mm", "a diameter"),
        "propeller.pitch_ratio": _pos(3.0, "", "a pitch ratio P/D"),
        "propeller.area_ratio": _pos(1.5, "", "a blade area ratio"),
        "rudder.length_mm": _pos(5000.0, "mm", "a length"),
        "rudder.height_mm": _pos(5000.0, "mm", "a length"),
        "rudder.thickness_mm": _pos(1000.0, "mm", "a length"),
        "rudder.max_deflection_deg": _nonneg(90.0, "deg", "an angle"),
        "rudder.gearmotor_torque_mNm": _nonneg(1e5, "mN m", "a torque"),
        "rudder.response_time_s": _pos(100.0, "s", "a time constant"),
        "rudder.crossflow_cd": _nonneg(10.0, "", "a drag coefficient"),
        "rudder.cn_deflection_deg[]": _nonneg(90.0, "deg", "an angle"),
        "rudder.cn_yaw[]": Range(-10.0, 10.0, "", "a moment coefficient"),
        "yaw.reaction_scale": _SCALE,
        "yaw.damping_linear_nm_s": _nonneg(10.0, "N m s", "a damping"),
        "imu.accel_lsb_per_g": _pos(1e7, "LSB/g", "a sensitivity"),
        "imu.gyro_lsb_per_deg_s": _pos(1e7, "LSB/(deg/s)", "a sensitivity"),
        "imu.accel_range_g": _pos(1000.0, "g", "a full scale"),
        "imu.gyro_range_deg_s": _pos(1e5, "deg/s", "a full scale"),
        "imu.dlpf_hz": _pos(1e5, "Hz", "a cut-off frequency"),
        "controller.tau_s": _pos(1000.0, "s", "a time constant"),
        "controller.accel_gate_g": _nonneg(100.0, "g", "a gate"),
        "controller.kp": _GAIN,
        "controller.ki": _GAIN,
        "controller.kd": _GAIN,
        "controller.yaw.kp": _GAIN,
        "controller.yaw.ki": _GAIN,
        "controller.yaw.kd": _GAIN,
        "controller.yaw.pwm_max_pct": _PCT,
        "controller.yaw.dead_band_pct": _PCT,
        "controller.limits.*.delta_max_pct": _PCT,
        "controller.limits.*.duty_max_pct": _PCT,
        "controller.loop_rate_hz": Range(1.0, 2000.0, "Hz", "a loop rate"),
        "controller.tilt_gate_deg": _pos(180.0, "deg", "an angle"),
        "controller.bias_rate_per_s": _nonneg(100.0, "1/s", "a rate"),
        "controller.tilt_gate_recovery_s": _nonneg(1000.0, "s", "a duration"),
        "hydro.rho_water_kg_m3": _pos(20000.0, "kg/m^3", "a density"),
        "hydro.rho_air_kg_m3": _nonneg(100.0, "kg/m^3", "a density"),  # 0: a vacuum (tests)
        "hydro.frontal_area_mm2": _pos(1e7, "mm^2", "an area"),
        "hydro.cd_aoa_deg[]": _nonneg(90.0, "deg", "an angle"),
        "hydro.cd[]": _nonneg(10.0, "", "a drag coefficient"),
        "hydro.crossflow_cd": _nonneg(10.0, "", "a drag coefficient"),
        "hydro.pitch_damping_linear_nm_s": _nonneg(10.0, "N m s", "a damping"),
        "hydro.added_mass_surge": _nonneg(10.0, "", "an added-mass fraction"),
        "hydro.added_mass_heave": _nonneg(10.0, "", "an added-mass fraction"),
        "hydro.added_inertia_pitch_kg_m2": _nonneg(10.0, "kg m^2", "an inertia"),
        "hydro.ventilation_depth_ratio": _nonneg(100.0, "", "a depth ratio"),
        "hydro.wake_fraction": Range(0.0, 0.9, "", "a wake fraction"),
        "hydro.added_mass_scale": _SCALE,
        "hydro.thrust_scale": _SCALE,
        "hydro.drag_scale": _SCALE,
        "sim.substeps": Range(1, 100, "", "a substep count per loop period"),
        "sim.accel_noise_g": _nonneg(10.0, "g", "a noise level"),
        "sim.gyro_noise_deg_s": _nonneg(1000.0, "deg/s", "a noise level"),
        "sim.accel_bias_g": _nonneg(10.0, "g", "a bias"),
        "sim.gyro_bias_deg_s": _nonneg(1000.0, "deg/s", "a bias"),
        "sim.pitch_tolerance_deg": _pos(90.0, "deg", "an angle"),
        "sim.rotor_inertia_kg_m2": _nonneg(1e-2, "kg m^2", "an inertia"),
    },
    "Protocol": {
        "phase[].duration_s": _pos(600.0, "s", "a duration"),
        "phase[].timeout_s": _pos(600.0, "s", "a duration"),
        "phase[].base_duty_pct": _PCT,
        "phase[].pitch_target_deg": Range(-180.0, 180.0, "deg", "an angle"),
        "phase[].sine_amplitude_deg": _nonneg(90.0, "deg", "an amplitude"),
        "phase[].sine_freq_hz": _nonneg(50.0, "Hz", "a frequency"),
        "phase[].sine_cycles": _pos(10000.0, "", "a cycle count"),
        "phase[].taps": Range(0, 1000, "", "a tap count"),
        "phase[].tap_first_s": _nonneg(600.0, "s", "a time"),
        "phase[].tap_interval_s": _pos(600.0, "s", "an interval"),
        "phase[].tap_width_ms": _pos(1000.0, "ms", "a width"),
        "phase[].supply_v": _pos(1000.0, "V", "a voltage"),
        "initial.x_mm": Range(-1e5, 1e5, "mm", "a position"),
        "initial.z_mm": Range(-1e5, 1e5, "mm", "a position"),
        "initial.pitch_deg": Range(-180.0, 180.0, "deg", "an angle"),
        "initial.speed_m_s": _nonneg(50.0, "m/s", "a speed"),
        "initial.pitch_rate_deg_s": Range(-1e4, 1e4, "deg/s", "a rate"),
        "initial.yaw_deg": Range(-180.0, 180.0, "deg", "an angle"),
        "initial.yaw_rate_deg_s": Range(-1e4, 1e4, "deg/s", "a rate"),
        "phase[].yaw_target_deg": Range(-1e5, 1e5, "deg", "a gyro-integrated angle"),
    },
    "Session": {
        "counts_per_gram": Range(-1e9, 1e9, "counts/g", "a load-cell slope"),
        "analysis.*_s": _nonneg(3600.0, "s", "a duration"),
        "run[].diameter_mm": _pos(2000.0, "mm", "a diameter"),
        "run[].blades": Range(2, 7, "", "a blade count (B-series)"),
        "run[].pitch_ratio": _pos(3.0, "", "a pitch ratio P/D"),
        "run[].area_ratio": _pos(1.5, "", "a blade area ratio"),
    },
}

#: Numeric command-line options, by parameter name (the same for every command that has it).
OPTION_RANGES: dict[str, Range] = {
    "px_per_mm": _pos(1000.0, "px/mm", "an image scale"),
    "fps": _pos(1e6, "frames/s", "a frame rate"),
    "waterline_px": Range(-1e5, 1e5, "px", "an image row"),
    "diameter_mm": _pos(2000.0, "mm", "a diameter"),
    "pitch_ratio": _pos(3.0, "", "a pitch ratio P/D"),
    "area_ratio": _pos(1.5, "", "a blade area ratio"),
    "blades": Range(2, 7, "", "a blade count (B-series)"),
    "rho_kg_m3": _pos(20000.0, "kg/m^3", "a density"),
    "voltage_v": _pos(1000.0, "V", "a voltage"),
    "counts_per_gram": Range(-1e9, 1e9, "counts/g", "a load-cell slope"),
    "freq": _pos(50.0, "Hz", "a frequency"),
    "band": _pos(90.0, "deg", "a band half-width"),
    "hold": _nonneg(60.0, "s", "a hold time"),
    "skip_s": _nonneg(1e6, "s", "a time"),
    "idle_s": _nonneg(1e6, "s", "a time"),
    "tilt_gate": _pos(180.0, "deg", "an angle"),
}

#: Any numeric field without an entry: at most this magnitude.
MAX_MAGNITUDE = 1e9

#: Physics steps (loop periods x substeps) one simulated run may take (about a minute of compute).
RUN_COST_MAX_STEPS = 2_000_000

_INDEX = re.compile(r"\[\d+\]")


@functools.lru_cache(maxsize=4096)
def range_for(root: str, name: str) -> Range | None:
    """The range of field ``name`` (dotted path) in a config built as ``root``, if listed.

    Examples
    --------
    >>> range_for("Protocol", "phase[2].base_duty_pct").describe()
    'a duty percentage in [0, 100] %'
    >>> range_for("Robot", "controller.limits.swim.duty_max_pct").hi
    100.0
    >>> range_for("Robot", "name") is None
    True
    """
    table = RANGES.get(root)
    if not table:
        return None
    key = _INDEX.sub("[]", name)
    if key in table:
        return table[key]
    for pattern, rng in table.items():
        if "*" in pattern and fnmatch.fnmatchcase(key, pattern.replace("[]", "[[]]")):
            return rng
    return None


def check_number(root: str, name: str, value: float) -> str | None:
    """Why ``value`` is not acceptable for field ``name``, or None.

    Examples
    --------
    >>> check_number("Robot", "body.mass_g", float("nan"))
    'expected a finite number, found nan'
    >>> check_number("Protocol", "phase[0].base_duty_pct", 300)
    'expected a duty percentage in [0, 100] %, found 300'
    >>> check_number("Robot", "thrusters.x_mm", 1e308)
    'expected a magnitude of at most 1e+09, found 1e+308'
    >>> check_number("Robot", "body.mass_g", 34.0) is None
    True
    """
    if not math.isfinite(value):
        return f"expected a finite number, found {value}"
    rng = range_for(root, name)
    if rng is not None:
        return None if rng.contains(value) else f"expected {rng.describe()}, found {value:g}"
    if abs(value) > MAX_MAGNITUDE:
        return f"expected a magnitude of at most {MAX_MAGNITUDE:g}, found {value:g}"
    return None


def _numbers(name: str, value: Any) -> Iterator[tuple[str, float]]:
    """The numbers of one field: itself, its list items (``name[i]``) or its table values (``name.key``)."""
    if isinstance(value, bool):
        return
    if isinstance(value, int | float):
        yield name, value
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            yield from _numbers(f"{name}[{i}]", item)
    elif isinstance(value, dict):
        for key, item in value.items():
            yield from _numbers(f"{name}.{key}", item)


def check_fields(obj: Any, root: str, prefix: str = "") -> None:
    """Refuse any number field of the config dataclass ``obj`` that the table refuses.

    The one range check of every config class: each calls it from its
    ``__post_init__`` with the config it belongs to (``root``, a key of
    :data:`RANGES`) and its place in it (``prefix``, ``*`` for a table key,
    ``[]`` for a list item), so a directly constructed ``Motor(...)`` is checked
    by the same table as a robot file. Nested config objects check themselves.

    Raises
    ------
    FieldError
        Naming the field (inside ``obj``) and the range.

    Examples
    --------
    >>> from trackkit.config import Propeller
    >>> check_fields(Propeller(3, 20.0, 0.6, 0.4), "Robot", "propeller")
    >>> Propeller(3, -5.0, 0.6, 0.4)
    Traceback (most recent call last):
    ...
    trackkit.errors.FieldError: Propeller: field 'diameter_mm': expected a diameter in (0, 2000] mm, found -5
    """
    for f in dataclasses.fields(obj):
        for name, value in _numbers(f.name, getattr(obj, f.name)):
            problem = check_number(root, f"{prefix}.{name}" if prefix else name, value)
            if problem:
                raise FieldError(type(obj).__name__, name, problem)


def check_run_cost(
    loop_rate_hz: float, substeps: int, duration_s: float, *, origin: str = "simulation"
) -> None:
    """Refuse a simulated run whose step count would exceed :data:`RUN_COST_MAX_STEPS`.

    Examples
    --------
    >>> check_run_cost(100.0, 5, 10.0)
    >>> check_run_cost(2000.0, 100, 600.0)
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: simulation: expected at most 2000000 physics steps (loop rate x substeps x \
duration), found 2000 Hz x 100 x 600 s = 120000000
    """
    steps = loop_rate_hz * substeps * duration_s
    if steps > RUN_COST_MAX_STEPS:
        raise InputError(
            f"{origin}: expected at most {RUN_COST_MAX_STEPS} physics steps (loop rate x substeps x "
            f"duration), found {loop_rate_hz:g} Hz x {substeps} x {duration_s:g} s = {steps:.0f}"
        )


def check_option(name: str, value: float) -> str | None:
    """Why a numeric command-line option's value is not acceptable, or None.

    Examples
    --------
    >>> check_option("px_per_mm", float("inf"))
    'expected a finite number, found inf'
    >>> check_option("band", 0.0)
    'expected a band half-width in (0, 90] deg, found 0'
    """
    if not math.isfinite(value):
        return f"expected a finite number, found {value}"
    rng = OPTION_RANGES.get(name)
    if rng is not None and not rng.contains(value):
        return f"expected {rng.describe()}, found {value:g}"
    if abs(value) > MAX_MAGNITUDE:
        return f"expected a magnitude of at most {MAX_MAGNITUDE:g}, found {value:g}"
    return None
