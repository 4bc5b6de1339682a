"""Robot and protocol configuration: typed, validated once, at the edge.

The robot (``trackkit/data/robot.toml`` is the paper's robot, the default) and
the experiment protocols (``protocols/*.toml``, bundled as ``trackkit/protocols``)
are TOML files. They load into frozen dataclasses; a missing or wrong-typed field is a one-line
:class:`~trackkit.errors.InputError` naming the field and the file.

Both the simulator (as its command schedule) and the analyses (as the expected
schedule) read the same protocol file.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from trackkit.bundled import bundled_path
from trackkit.constants import RHO_AIR_KG_M3, RHO_WATER_KG_M3
from trackkit.errors import FieldError, InputError
from trackkit.ranges import check_fields
from trackkit.schema import build, read_toml, set_dotted

DEFAULT_ROBOT = bundled_path("data", "robot.toml")
PROTOCOL_DIR = bundled_path("protocols")
BUNDLED_PROTOCOLS = (
    "dyno_bollard",
    "sine_pivot",
    "sine_free",
    "taps",
    "pitch_up",
    "water_exit",
    "leap",
    "turn",
)


# ----------------------------------------------------------------------------- robot
@dataclass(frozen=True)
class HullView:
    """One view of the hull: a NACA 4-digit thickness form cut at ``cut`` of its chord.

    The cut form is stretched so its maximum thickness is ``max_width_mm`` and its
    length ``length_mm`` (see :mod:`trackkit.geometry`).
    """

    max_width_mm: float
    length_mm: float
    cut: float

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "hull.*")
        if not (0.3 <= self.cut <= 1.0):
            raise FieldError(
                "HullView", "cut", f"expected cut in [0.3, 1] (fraction of the chord), found {self.cut}"
            )


@dataclass(frozen=True)
class Hull:
    """Hull outline in the front, side and top views (NACA Kamm form)."""

    front: HullView
    side: HullView
    top: HullView
    form: Literal["naca4-kamm"] = "naca4-kamm"


@dataclass(frozen=True)
class Body:
    """Mass properties. Offsets are (forward +, up +) in mm, in the body frame.

    ``com_from_ref_mm`` places the centre of mass relative to the body reference
    point (the hull outline centroid); ``cob_from_com_mm`` places the centre of
    buoyancy relative to the centre of mass.
    """

    length_mm: float
    mass_g: float
    mass_breakdown_g: dict[str, float]
    com_from_ref_mm: tuple[float, float]
    cob_from_com_mm: tuple[float, float]
    pitch_inertia_kg_m2: float | None = None

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "body")
        total = sum(self.mass_breakdown_g.values())
        if self.mass_breakdown_g and abs(total - self.mass_g) > 0.5:
            raise FieldError(
                "Body",
                None,
                f"expected mass_breakdown_g to sum to mass_g = {self.mass_g} g, found {total:g} g",
            )


@dataclass(frozen=True)
class Thrusters:
    """Thruster positions relative to the reference point (body frame, mm)."""

    z_top_mm: float
    z_bottom_mm: float
    x_mm: float

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "thrusters")
        if self.z_top_mm <= self.z_bottom_mm:
            raise FieldError("Thrusters", None, "expected z_top_mm above z_bottom_mm")


@dataclass(frozen=True)
class Motor:
    """The thruster motor: the paper's nominal line and the electrical model's constants.

    ``stall_torque_mNm`` and ``no_load_rpm`` are the paper's nominal 8520-class
    line (its Fig. thrust D); ``voltage_v`` the rated voltage. The electrical
    model (:mod:`trackkit.motor`) uses ``kt_mNm_per_a`` (= K_e in mV·s/rad),
    ``winding_resistance_ohm`` and ``no_load_current_a``.
    """

    model: str
    stall_torque_mNm: float
    no_load_rpm: float
    voltage_v: float = 3.7
    kt_mNm_per_a: float | None = None
    winding_resistance_ohm: float | None = None
    no_load_current_a: float | None = None

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "motor")  # kt and R positive, I0 >= 0: the range table


@dataclass(frozen=True)
class Supply:
    """The robot's power: the bench supply, the bulk capacitor, the MOSFETs and the logic load."""

    voltage_v: float = 16.0
    thrust_model: Literal["electric", "nominal"] = "nominal"
    capacitor_uf: float = 1000.0
    switch_resistance_ohm: float = 0.016
    logic_power_w: float = 0.5
    pwm_hz: float = 20000.0
    current_limit_a: float | None = None

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "supply")
        if not self.capacitor_uf > 0:  # the bus model divides by it
            raise FieldError(
                "Supply", "capacitor_uf", f"expected a positive capacitance, found {self.capacitor_uf}"
            )


@dataclass(frozen=True)
class Propeller:
    """Wageningen B-series propeller parameters."""

    blades: int
    diameter_mm: float
    pitch_ratio: float
    area_ratio: float

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "propeller")


@dataclass(frozen=True)
class Rudder:
    """Flat tail rudder, hinged at its leading edge at ``thrusters.x_mm`` between the propellers.

    Deflection ``δ > 0`` puts the trailing edge to +y (left), which yaws the body
    counter-clockwise; positive rudder PWM drives ``δ`` positive. The gearmotor's
    torque (``gearmotor_torque_mNm`` at full PWM) balances the flow's hinge moment,
    so the deflection a PWM holds falls with the flow speed (:mod:`sim2d.yaw`).
    ``cn_deflection_deg``/``cn_yaw`` tabulate the yaw-moment coefficient
    ``C_N = M/(q A_f L)`` (paper Fig. 4E's definition; omitted: the flat-plate
    estimate of :func:`sim2d.yaw.rudder_cn_table`).
    """

    length_mm: float
    height_mm: float
    thickness_mm: float
    max_deflection_deg: float
    gearmotor_torque_mNm: float = 2.6
    response_time_s: float = 0.02
    crossflow_cd: float = 1.17
    cn_deflection_deg: tuple[float, ...] | None = None
    cn_yaw: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "rudder")
        if (self.cn_deflection_deg is None) != (self.cn_yaw is None):
            raise FieldError("Rudder", None, "expected both cn_deflection_deg and cn_yaw, or neither")
        if self.cn_yaw is not None and len(self.cn_yaw) != len(self.cn_deflection_deg or ()):
            raise FieldError("Rudder", None, "expected cn_deflection_deg and cn_yaw of equal length")


@dataclass(frozen=True)
class YawHydro:
    """Yaw-plane terms of the simulator that are not the rudder's (``[yaw]``, :mod:`sim2d.yaw`).

    ``reaction_yaw_sign``: +1 when a stronger lower thruster yaws the body
    counter-clockwise (the propellers' handedness; the paper gives no sign).
    ``reaction_scale`` multiplies the paper's equivalent lateral force at the
    lower propeller. ``damping_linear_nm_s``: linear yaw damping in water.
    """

    reaction_yaw_sign: int = 1
    reaction_scale: float = 1.0
    damping_linear_nm_s: float = 1.5e-5

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "yaw")
        if self.reaction_yaw_sign not in (1, -1):
            raise FieldError(
                "YawHydro",
                "reaction_yaw_sign",
                f"expected reaction_yaw_sign 1 or -1, found {self.reaction_yaw_sign}",
            )


_AXES = ("+ax", "-ax", "+ay", "-ay", "+az", "-az")
_GYRO_AXES = ("+gx", "-gx", "+gy", "-gy", "+gz", "-gz")


@dataclass(frozen=True)
class Imu:
    """IMU scaling and mounting.

    Pitch rate is ``pitch_rate_axis`` (nose-up positive); accelerometer pitch is
    ``atan2(accel_pitch_x, accel_pitch_z)``. Another mounting is a config change.
    The triple must be right-handed: with body x forward and z up (the sensor
    axes ``accel_pitch_x``/``accel_pitch_z``), body y = z × x points left, and a
    nose-up rotation is a negative rotation about it, so ``pitch_rate_axis`` is
    minus the sensor axis along z × x (``+ax, +az`` -> ``-gy``).
    """

    model: str
    accel_lsb_per_g: float
    gyro_lsb_per_deg_s: float
    accel_range_g: float
    gyro_range_deg_s: float
    dlpf_hz: float
    pitch_rate_axis: Literal["+gx", "-gx", "+gy", "-gy", "+gz", "-gz"] = "-gy"
    accel_pitch_x: Literal["+ax", "-ax", "+ay", "-ay", "+az", "-az"] = "+ax"
    accel_pitch_z: Literal["+ax", "-ax", "+ay", "-ay", "+az", "-az"] = "+az"
    #: yaw rate (counter-clockwise seen from above positive), integrated by the yaw loop
    yaw_rate_axis: Literal["+gx", "-gx", "+gy", "-gy", "+gz", "-gz"] = "+gz"

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "imu")
        x, z = self.accel_pitch_x, self.accel_pitch_z
        if x[1:] == z[1:]:
            raise FieldError(
                "Imu", None, f"expected accel_pitch_x and accel_pitch_z on different axes, found {x} and {z}"
            )
        want = nose_up_rate_axis(x, z)
        if self.pitch_rate_axis != want:
            raise FieldError(
                "Imu",
                None,
                f"expected pitch_rate_axis {want!r} for a right-handed board with body x = {x}, "
                f"z = {z} (nose-up = negative about y = z × x), found {self.pitch_rate_axis!r}",
            )
        yaw = z[0] + "g" + z[-1]  # counter-clockwise seen from above = positive about body z (up)
        if self.yaw_rate_axis != yaw:
            raise FieldError(
                "Imu",
                None,
                f"expected yaw_rate_axis {yaw!r} (the gyro axis along body z = {z}), "
                f"found {self.yaw_rate_axis!r}",
            )


def nose_up_rate_axis(accel_x: str, accel_z: str) -> str:
    """The gyro axis (signed) that reads the nose-up pitch rate of a right-handed board.

    ``accel_x``/``accel_z`` are the signed sensor axes along body x (forward) and z
    (up); body y = z × x, and nose-up is a negative rotation about it.

    Examples
    --------
    >>> nose_up_rate_axis("+ax", "+az")
    '-gy'
    >>> nose_up_rate_axis("+ay", "+ax")
    '-gz'
    """
    axes = "xyz"
    xi, zi = axes.index(accel_x[-1]), axes.index(accel_z[-1])
    xs = 1 if accel_x[0] == "+" else -1
    zs = 1 if accel_z[0] == "+" else -1
    yi = 3 - xi - zi
    # e_z × e_x = +e_y when (z, x, y) is a cyclic order of (0, 1, 2)
    cyclic = (zi, xi, yi) in ((0, 1, 2), (1, 2, 0), (2, 0, 1))
    y_sign = zs * xs * (1 if cyclic else -1)
    return ("-" if y_sign > 0 else "+") + "g" + axes[yi]


@dataclass(frozen=True)
class DutyLimits:
    """Trim saturation and per-motor ceiling, percent duty."""

    delta_max_pct: float
    duty_max_pct: float

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "controller.limits.*")


@dataclass(frozen=True)
class YawGains:
    """The firmware's yaw PID (``[controller.yaw]``): % rudder PWM per degree, H-bridge limits."""

    kp: float = 2.0
    ki: float = 0.0
    kd: float = 0.1
    pwm_max_pct: float = 100.0
    dead_band_pct: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "controller.yaw")


@dataclass(frozen=True)
class Controller:
    """The firmware's pitch loop: complementary filter, PID and duty mixer."""

    tau_s: float
    accel_gate_g: float
    kp: float
    ki: float
    kd: float
    limits: dict[str, DutyLimits]
    loop_rate_hz: float = 100.0
    tilt_gate_deg: float | None = None
    bias_rate_per_s: float = 0.1
    #: tilt gate rejecting this long -> suspended until the accelerometer agrees again (None: never)
    tilt_gate_recovery_s: float | None = 2.0
    yaw: YawGains = field(default_factory=YawGains)

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "controller")  # tau_s > 0: the range table
        if "swim" not in self.limits or "exit" not in self.limits:
            raise FieldError(
                "Controller", None, f"expected limits 'swim' and 'exit', found {sorted(self.limits)}"
            )


@dataclass(frozen=True)
class Appendage:
    """One item of the drag build-up: ``Cd`` on its reference ``area_mm2``, and where the numbers come from.

    Its drag ``½ ρ Cd A |v|²`` adds to the hull's (the paper's CFD excludes the
    rudder and propellers); ``source`` names the textbook, figure or measurement.
    """

    area_mm2: float
    cd: float
    source: str = ""

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "hydro.appendages.*")
        for name in ("area_mm2", "cd"):
            if getattr(self, name) < 0:
                raise FieldError("Appendage", name, f"expected a value >= 0, found {getattr(self, name)}")


@dataclass(frozen=True)
class Tether:
    """The power tether trailing from the tail (drag and airborne weight; see :mod:`sim2d.tether`).

    A straight line of ``length_m`` pulled from the tail whose far part slides
    along itself: tangential skin friction ``cf_tangential`` on the wetted surface
    (``wetted_perimeter_mm`` × wetted length) and normal cross-flow ``cd_normal``
    on ``diameter_mm`` where the line is swept sideways; the part above the water
    hangs from the tail with ``weight_air_g_per_m``. ``weight_water_g_per_m`` is
    the in-water weight carried by the tail (0: trimmed into the robot's buoyancy).
    ``bend_length_m``: the segment the tail sweeps sideways (None: the whole
    wetted length, a stiff line; 0.052: a limp pair, :mod:`sim2d.tether`).
    ``enabled = false`` (``--set tether.enabled=false``) gives the free robot
    (no drag; the electrics still count ``conductors`` × ``length_m`` ×
    ``resistance_ohm_per_m`` of loop resistance, :mod:`trackkit.motor`).
    """

    enabled: bool = True
    length_m: float = 1.0
    conductors: int = 2
    resistance_ohm_per_m: float = 0.3386
    diameter_mm: float = 1.0
    wetted_perimeter_mm: float = 3.14
    cf_tangential: float = 0.02
    cd_normal: float = 1.2
    weight_air_g_per_m: float = 1.3
    weight_water_g_per_m: float = 0.0
    bend_length_m: float | None = None

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "tether")  # length, conductors, resistance: the range table
        for name in (
            "diameter_mm",
            "wetted_perimeter_mm",
            "cf_tangential",
            "cd_normal",
            "weight_air_g_per_m",
        ):
            if getattr(self, name) < 0:
                raise FieldError("Tether", name, f"expected a value >= 0, found {getattr(self, name)}")


@dataclass(frozen=True)
class Hydro:
    """Fluid forces for the simulator (:mod:`sim2d`); see ``[hydro]`` in the robot TOML.

    Drag is ``q * Cd(AoA) * frontal_area`` with ``Cd`` tabulated over ``cd_aoa_deg``
    (the paper's CFD: 0.18 at 0 deg, 0.2-0.35 over +-30 deg) and extrapolated beyond
    the table toward broadside cross-flow (``crossflow_cd`` on the top-view area).
    Added-mass coefficients are fractions of the displaced mass (``None``: the
    equivalent ellipsoid's, Lamb). ``base_lift``: the slender-body normal force at the
    Kamm-cut base (pitch damping and weathercock stability in forward motion).
    ``ventilation_depth_ratio``: thrust ramps to zero as the propeller shaft rises to
    within that many radii of the surface (0: immersed disc fraction only). The
    ``*_scale`` factors multiply the modelled added mass, thrust and drag (``drag_scale``:
    hull, appendages and tether; for fitting: ``{"hydro.thrust_scale": 1.1}``).
    ``appendages``: the drag build-up beyond the CFD hull (:class:`Appendage` items).
    """

    rho_water_kg_m3: float = RHO_WATER_KG_M3
    rho_air_kg_m3: float = RHO_AIR_KG_M3
    frontal_area_mm2: float = 569.0
    cd_aoa_deg: tuple[float, ...] = (0.0, 10.0, 20.0, 30.0)
    cd: tuple[float, ...] = (0.18, 0.20, 0.26, 0.35)
    crossflow_cd: float = 1.1
    pitch_damping_linear_nm_s: float = 1.5e-5
    added_mass_surge: float | None = None
    added_mass_heave: float | None = None
    added_inertia_pitch_kg_m2: float | None = None
    munk_moment: bool = True
    base_lift: bool = True
    ventilation_depth_ratio: float = 1.5
    wake_fraction: float = 0.0
    added_mass_scale: float = 1.0
    thrust_scale: float = 1.0
    drag_scale: float = 1.0
    appendages: dict[str, Appendage] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "hydro")  # densities, area, scales, ventilation: the range table
        if len(self.cd_aoa_deg) != len(self.cd) or len(self.cd) < 1:
            n_aoa, n_cd = len(self.cd_aoa_deg), len(self.cd)
            raise FieldError(
                "Hydro", None, f"expected cd_aoa_deg and cd of equal length >= 1, found {n_aoa}, {n_cd}"
            )
        if list(self.cd_aoa_deg) != sorted(self.cd_aoa_deg) or self.cd_aoa_deg[0] != 0.0:
            raise FieldError("Hydro", "cd_aoa_deg", "expected cd_aoa_deg increasing from 0")
        if self.cd_aoa_deg[-1] >= 90.0:
            raise FieldError(
                "Hydro",
                "cd_aoa_deg",
                "expected cd_aoa_deg below 90 (beyond the table Cd is extrapolated to cross-flow)",
            )


@dataclass(frozen=True)
class SimSettings:
    """Simulator settings that belong to the robot: physics substeps and the IMU model.

    Noise is white per sample (standard deviations); biases are drawn once per
    run from zero-mean normals with these standard deviations (seeded).
    ``rotor_inertia_kg_m2`` (motor rotor + propeller + entrained water) sets the
    thrusters' spin-up lag (0: thrust follows the duty instantly).
    """

    substeps: int = 5
    accel_noise_g: float = 0.004
    gyro_noise_deg_s: float = 0.05
    accel_bias_g: float = 0.01
    gyro_bias_deg_s: float = 0.2
    pitch_tolerance_deg: float = 3.0
    rotor_inertia_kg_m2: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "sim")  # substeps >= 1, inertia, noise and bias >= 0: the range table


@dataclass(frozen=True)
class Robot:
    """The whole robot config.

    Examples
    --------
    >>> robot = load_robot()
    >>> robot.body.length_mm, robot.propeller.blades
    (65.0, 3)
    """

    name: str
    body: Body
    hull: Hull
    thrusters: Thrusters
    motor: Motor
    propeller: Propeller
    rudder: Rudder
    imu: Imu
    controller: Controller
    description: str = ""
    hydro: Hydro = field(default_factory=Hydro)
    sim: SimSettings = field(default_factory=SimSettings)
    yaw: YawHydro = field(default_factory=YawHydro)
    supply: Supply = field(default_factory=Supply)
    tether: Tether = field(default_factory=Tether)
    source: str = ""


def load_robot(path: str | Path | None = None, *, overrides: dict[str, Any] | None = None) -> Robot:
    """Load and validate a robot config; ``None`` gives the bundled default.

    Parameters
    ----------
    path : path-like, optional
        A robot TOML file.
    overrides : dict, optional
        Dotted keys to replace before validation (``{"controller.kp": 8.0}``).

    Examples
    --------
    >>> load_robot(overrides={"controller.kp": 8.0}).controller.kp
    8.0
    """
    path = Path(path) if path is not None else DEFAULT_ROBOT
    data = read_toml(path)
    for key, value in (overrides or {}).items():
        set_dotted(data, key, value, origin=str(path))
    data.setdefault("source", str(path))
    return build(Robot, data, origin=str(path))


# ----------------------------------------------------------------------------- protocols
EVENTS = ("surface_exit", "fully_exited", "reentry", "fully_submerged", "pitch_reached", "apex")
PHASE_NAMES_HINT = "IDLE, CRUISE, SINE, HOLD, PITCH_UP, BURST, LEAP, REENTRY, ON, REST"


@dataclass(frozen=True)
class Phase:
    """One phase of a protocol: how long it lasts and what it commands.

    A phase ends after ``duration_s`` (or ``sine_cycles`` periods of the sine), or
    at the event ``until`` (one of :data:`EVENTS`), whichever is set; ``timeout_s``
    bounds an event phase.
    """

    name: str
    duration_s: float | None = None
    until: (
        Literal["surface_exit", "fully_exited", "reentry", "fully_submerged", "pitch_reached", "apex"] | None
    ) = None
    timeout_s: float | None = None
    base_duty_pct: float = 0.0
    pitch_target_deg: float | None = None
    pitch_control: bool = True
    motors: bool = True
    rudder: bool = False
    #: yaw loop target (gyro-integrated angle since power-up); None: 0
    yaw_target_deg: float | None = None
    limits: Literal["swim", "exit"] = "swim"
    sine_amplitude_deg: float = 0.0
    sine_freq_hz: float = 0.0
    sine_cycles: float | None = None
    taps: int = 0
    tap_first_s: float = 1.0
    tap_interval_s: float = 2.0
    tap_width_ms: float = 10.0
    tap_torque_mNm: float = 0.0
    relay: bool = False
    supply_v: float | None = None

    def __post_init__(self) -> None:
        check_fields(self, "Protocol", "phase[]")  # duration_s, tap_interval_s > 0: the range table
        if not self.name or self.name != self.name.upper():
            raise FieldError(
                "Phase",
                "name",
                f"expected an upper-case phase name ({PHASE_NAMES_HINT}), found {self.name!r}",
            )
        given = [self.duration_s is not None, self.until is not None, self.sine_cycles is not None]
        if sum(given) != 1:
            raise FieldError(
                "Phase",
                None,
                f"phase {self.name}: expected exactly one of duration_s, until, sine_cycles; "
                f"found {sum(given)}",
            )
        if self.sine_cycles is not None and self.sine_freq_hz <= 0:
            raise FieldError(
                "Phase", "sine_freq_hz", f"phase {self.name}: expected sine_freq_hz > 0 with sine_cycles"
            )

    @property
    def planned_duration_s(self) -> float | None:
        """Duration when fixed in advance (``None`` for an event phase)."""
        if self.duration_s is not None:
            return self.duration_s
        if self.sine_cycles is not None:
            return self.sine_cycles / self.sine_freq_hz
        return None

    def pitch_ref_deg(self, t_in_phase_s: float, hold_deg: float = 0.0) -> float:
        """Commanded pitch at ``t_in_phase_s`` into the phase (target + sine)."""
        base = self.pitch_target_deg if self.pitch_target_deg is not None else hold_deg
        if self.sine_amplitude_deg:
            base += self.sine_amplitude_deg * math.sin(2 * math.pi * self.sine_freq_hz * t_in_phase_s)
        return base

    @property
    def tap_times_s(self) -> tuple[float, ...]:
        """Tap instants, seconds from the start of the phase."""
        return tuple(self.tap_first_s + i * self.tap_interval_s for i in range(self.taps))


@dataclass(frozen=True)
class InitialState:
    """Simulator initial state of the reference point (lab frame)."""

    x_mm: float = 0.0
    z_mm: float = -100.0
    pitch_deg: float = 0.0
    speed_m_s: float = 0.0
    pitch_rate_deg_s: float = 0.0
    yaw_deg: float = 0.0
    yaw_rate_deg_s: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self, "Protocol", "initial")


@dataclass(frozen=True)
class Case:
    """A named variant of a protocol: dotted overrides (``"SINE.sine_freq_hz" = 1.0``)."""

    name: str
    set: dict[str, Any]


@dataclass(frozen=True)
class Protocol:
    """An experiment as data: a named sequence of phases, the mount, the initial state.

    Examples
    --------
    >>> p = load_protocol("taps")
    >>> p.mount, [ph.name for ph in p.phases][:2]
    ('pivot', ['IDLE', 'HOLD'])
    """

    name: str
    description: str
    mount: Literal["free", "pivot", "bench"]
    phase: list[Phase]
    #: "vertical": the x-z plane (side view, yaw as an extra degree of freedom); "horizontal": the
    #: x-y plane (top view, sim2d.plane)
    plane: Literal["vertical", "horizontal"] = "vertical"
    initial: InitialState = field(default_factory=InitialState)
    case: list[Case] = field(default_factory=list)
    source: str = ""

    def __post_init__(self) -> None:
        if not self.phase:
            raise FieldError("Protocol", "phase", "expected at least one [[phase]], found none")

    @property
    def phases(self) -> list[Phase]:
        """The phases, in order."""
        return self.phase

    @property
    def cases(self) -> list[Case]:
        """The named variants (empty when the protocol has one form)."""
        return self.case

    def find_phase(self, name: str) -> Phase | None:
        """The first phase called ``name``, or None."""
        return next((ph for ph in self.phase if ph.name == name), None)

    def phase_starts_s(self) -> list[float | None]:
        """Planned start time of each phase; None after the first event phase."""
        starts: list[float | None] = []
        t: float | None = 0.0
        for ph in self.phase:
            starts.append(t)
            d = ph.planned_duration_s
            t = None if (t is None or d is None) else t + d
        return starts

    def planned_duration_s(self) -> float | None:
        """Total duration if every phase is fixed, else None."""
        total = 0.0
        for ph in self.phase:
            d = ph.planned_duration_s
            if d is None:
                return None
            total += d
        return total

    def with_case(self, case: str) -> Protocol:
        """This protocol with the named case's overrides applied."""
        found = next((c for c in self.case if c.name == case), None)
        if found is None:
            raise InputError(
                f"{self.source}: expected a case in {[c.name for c in self.case]}, found {case!r}"
            )
        return load_protocol(self.source, overrides=_case_keys(found.set))


def _case_keys(values: dict[str, Any]) -> dict[str, Any]:
    """``{"SINE.sine_freq_hz": 1}`` -> ``{"phase.SINE.sine_freq_hz": 1}``."""
    out = {}
    for key, value in values.items():
        head = key.split(".", 1)[0]
        out[key if head in ("initial", "phase", "mount", "name") else f"phase.{key}"] = value
    return out


def protocol_path(name_or_path: str | Path) -> Path:
    """Resolve a bundled protocol name or a path to a protocol file.

    Examples
    --------
    >>> protocol_path("leap").name
    'leap.toml'
    """
    text = str(name_or_path)
    candidate = Path(text)
    if candidate.suffix == ".toml" or candidate.exists() or "/" in text:
        if not candidate.is_file():
            raise InputError(f"{candidate}: expected a protocol TOML file, found nothing there")
        return candidate
    bundled = PROTOCOL_DIR / f"{text}.toml"
    if not bundled.is_file():
        raise InputError(
            f"protocol: expected a file or a bundled name in {list(BUNDLED_PROTOCOLS)}, found {text!r}"
        )
    return bundled


def load_protocol(name_or_path: str | Path, *, overrides: dict[str, Any] | None = None) -> Protocol:
    """Load and validate a protocol by bundled name or path.

    Parameters
    ----------
    name_or_path : str or path-like
        A bundled name (``leap``, ``taps``, ...) or a TOML file.
    overrides : dict, optional
        Dotted keys; phases are addressed by name: ``{"phase.SINE.sine_freq_hz": 1.0}``.

    Examples
    --------
    >>> load_protocol("sine_pivot", overrides={"phase.SINE.sine_freq_hz": 1.0}).find_phase(
    ...     "SINE").sine_freq_hz
    1.0
    """
    path = protocol_path(name_or_path)
    data = copy.deepcopy(read_toml(path))
    for key, value in (overrides or {}).items():
        set_dotted(data, key, value, origin=str(path))
    data.setdefault("source", str(path))
    return build(Protocol, data, origin=str(path))


def bundled_protocols() -> list[Protocol]:
    """Load every bundled protocol, in the documented order."""
    return [load_protocol(name) for name in BUNDLED_PROTOCOLS]
