"""The firmware's pitch and yaw loops, once: complementary filter, PID, duty mixer, rudder PWM.

The robot's firmware, the simulator (``sim2d``) and ``trackkit replay`` all run
this module, so there is exactly one definition of the controller.

The pieces, as the firmware runs them at every loop step ``k``:

1. **Raw counts to physical units** (:func:`imu_inputs`). MPU-6050 counts are
   divided by ``robot.imu.accel_lsb_per_g`` / ``gyro_lsb_per_deg_s``. The pitch
   rate is the gyro axis ``robot.imu.pitch_rate_axis`` (``"-gy"``: nose-up
   positive, a negative rotation about the left-pointing body y of the
   right-handed x-forward, z-up board); the accelerometer pitch is
   ``atan2(accel_pitch_x, accel_pitch_z)`` (``atan2(+ax, +az)``), and ``|f|``
   the norm of the three accelerometer axes, in g. Another mounting is a
   config change.
2. **Complementary filter** (:func:`filter_step`)::

       dt    = t_k - t_{k-1}                      (from the timestamps)
       bias  = bias + min(1, r*dt) * (w_raw - bias)   only while idle (r = bias_rate_per_s)
       w     = w_raw - bias
       pred  = pitch_{k-1} + w*dt
       use   = | |f| - 1 | <= accel_gate_g   and  (tilt gate off or |acc - pred| <= tilt_gate_deg)
       alpha = tau / (tau + dt)
       pitch = alpha*pred + (1 - alpha)*acc      if use, else pred

   The first sample initialises ``pitch`` to its accelerometer pitch (whatever
   the gates say) and runs nothing else. The tilt-angle-error gate
   (``controller.tilt_gate_deg``, off when None) rejects the accelerometer when
   its pitch disagrees with the gyro prediction: the ``|f|`` gate misses motion
   where the specific force keeps ~1 g but points the wrong way (a swinging
   pendulum, a thrust surge). So that a gyro saturation or a large disturbance
   cannot lock the accelerometer out for good, once the tilt gate alone has
   rejected it for longer than ``controller.tilt_gate_recovery_s`` (2 s; None:
   never) the tilt gate is suspended (only the ``|f|`` gate applies) until the
   accelerometer agrees with the prediction within the gate again.
3. **PID** (:func:`pid_step`) on ``e = pitch - pitch_ref``::

       integral += e*dt
       u = kp*e + ki*integral + kd*(pitch_k - pitch_{k-1})/dt

   ``dθ̂/dt`` is the backward difference of the estimate (0 at the first
   sample). With pitch control off, ``u = 0`` and the integral is reset.
4. **Mixer** (:func:`mix`)::

       delta = sat(u, ±delta_max)
       d_top = sat(d_base + delta, 0, duty_max);  d_bot = sat(d_base - delta, 0, duty_max)

   with the ``robot.controller.limits["swim"|"exit"]`` pair; with motors off
   both duties are 0.

5. **Yaw loop** (:class:`YawLoop`, :func:`run_yaw`; ``robot.controller.yaw``): the
   gyro axis ``robot.imu.yaw_rate_axis`` integrated into the yaw angle, a PID
   (:func:`pid_step`) on ``yaw - yaw_ref`` and the signed rudder PWM
   ``-sat(u, ±pwm_max_pct)`` through the H-bridge (:func:`rudder_pwm`); on only in
   phases with ``rudder = true``. :meth:`Firmware.step` runs it too.

Two drivers share the same scalar cores (:func:`filter_step`, :func:`pid_step`,
:func:`mix`), so they give identical numbers:

* :class:`Firmware` — stateful, one call per loop step (the simulator).
* :func:`run_filter` / :func:`run_firmware` — a whole log at once (replay); the
  state-free parts (unit conversion, ``atan2``, ``|f|``, ``dt``) are vectorised
  and the recursion is a tight loop over the same cores.

Examples
--------
>>> from trackkit.config import load_robot
>>> fw = Firmware(load_robot())
>>> out = fw.step(0.0, (0, 0, 16384, 0, 0, 0), base_duty_pct=12.0, pitch_ref_deg=0.0)
>>> out.pitch_est_deg, out.duty_top_pct
(0.0, 12.0)
>>> out = fw.step(0.01, (2859, 0, 16135, 0, 0, 0), base_duty_pct=12.0, pitch_ref_deg=0.0)
>>> round(out.accel_pitch_deg, 2), round(out.pitch_est_deg, 4), out.accel_used
(10.05, 0.05, True)
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from trackkit.errors import FieldError
from trackkit.ranges import check_fields

if TYPE_CHECKING:
    from trackkit.config import Robot

#: Sequence phases in which the robot is idle: the only ones where the gyro bias adapts.
IDLE_PHASES = frozenset({"IDLE"})

#: Raw count order of every IMU sample: accelerometer x, y, z then gyro x, y, z.
RAW_FIELDS = ("ax", "ay", "az", "gx", "gy", "gz")
_INDEX = {name: i for i, name in enumerate(RAW_FIELDS)}


def is_idle(phase: str) -> bool:
    """Whether the firmware treats a sequence phase as idle (bias adaptation on).

    Examples
    --------
    >>> is_idle("IDLE"), is_idle("HOLD")
    (True, False)
    """
    return phase in IDLE_PHASES


# ----------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class ImuMap:
    """Scaling and axis mapping of the raw MPU-6050 counts (from ``robot.imu``).

    Attributes
    ----------
    accel_lsb_per_g, gyro_lsb_per_deg_s : float
        Counts per g and per °/s.
    rate_index, rate_sign : int
        Column of the pitch-rate gyro axis in :data:`RAW_FIELDS` and its sign.
    x_index, x_sign, z_index, z_sign : int
        Accelerometer columns and signs of ``atan2(x, z)``.
    """

    accel_lsb_per_g: float = 16384.0
    gyro_lsb_per_deg_s: float = 131.0
    rate_index: int = 4
    rate_sign: int = -1
    x_index: int = 0
    x_sign: int = 1
    z_index: int = 2
    z_sign: int = 1

    @classmethod
    def from_robot(cls, robot: Robot) -> ImuMap:
        """The mapping of ``robot.imu`` (axis names like ``"+gy"``, ``"-ax"``)."""
        imu = robot.imu

        def axis(name: str) -> tuple[int, int]:
            return _INDEX[name[1:]], (1 if name[0] == "+" else -1)

        ri, rs = axis(imu.pitch_rate_axis)
        xi, xs = axis(imu.accel_pitch_x)
        zi, zs = axis(imu.accel_pitch_z)
        return cls(imu.accel_lsb_per_g, imu.gyro_lsb_per_deg_s, ri, rs, xi, xs, zi, zs)


@dataclass(frozen=True)
class FilterConfig:
    """Complementary-filter parameters (from ``robot.controller``).

    Attributes
    ----------
    tau_s : float
        Time constant τ; ``alpha = tau / (tau + dt)``.
    accel_gate_g : float
        Skip the accelerometer when ``| |f| - 1 g |`` exceeds this.
    tilt_gate_deg : float or None
        Also skip it when its pitch differs from the gyro prediction by more than
        this (None: off).
    bias_rate_per_s : float
        Gyro-bias adaptation rate while idle (1/s; the bias follows the raw rate
        with time constant ``1 / bias_rate_per_s``).
    tilt_gate_recovery_s : float or None
        After the tilt gate alone has rejected the accelerometer this long,
        suspend it until they agree again (None: never).
    """

    tau_s: float = 2.0
    accel_gate_g: float = 0.15
    tilt_gate_deg: float | None = None
    bias_rate_per_s: float = 0.1
    tilt_gate_recovery_s: float | None = 2.0

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "controller")  # the fields of [controller], the same ranges

    @classmethod
    def from_robot(cls, robot: Robot, *, tilt_gate_deg: float | None | Literal["config"] = "config"):
        """The filter of ``robot.controller``; ``tilt_gate_deg`` overrides the config's gate."""
        c = robot.controller
        gate = c.tilt_gate_deg if tilt_gate_deg == "config" else tilt_gate_deg
        return cls(c.tau_s, c.accel_gate_g, gate, c.bias_rate_per_s, c.tilt_gate_recovery_s)


@dataclass(frozen=True)
class PidConfig:
    """PID gains: ``u = kp*e + ki*∫e dt + kd*dθ̂/dt`` (e in deg, u in % duty)."""

    kp: float = 10.0
    ki: float = 0.0
    kd: float = 0.5

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "controller")  # gains >= 0, as in [controller]

    @classmethod
    def from_robot(cls, robot: Robot) -> PidConfig:
        c = robot.controller
        return cls(c.kp, c.ki, c.kd)


# ----------------------------------------------------------------------------- scalar cores
def imu_inputs(raw_counts, imu: ImuMap = ImuMap()) -> tuple[float, float, float]:
    """Pitch-loop inputs of one raw sample: ``(rate_deg_s, accel_pitch_deg, f_norm_g)``.

    Parameters
    ----------
    raw_counts : sequence of 6 numbers
        ``(ax, ay, az, gx, gy, gz)`` raw counts.
    imu : ImuMap
        Scaling and axes.

    Examples
    --------
    >>> imu_inputs((0, 0, 16384, 0, -131, 0))
    (1.0, 0.0, 1.0)
    """
    a = imu.accel_lsb_per_g
    ax, ay, az = raw_counts[0] / a, raw_counts[1] / a, raw_counts[2] / a
    acc = (ax, ay, az)
    rate = imu.rate_sign * (raw_counts[imu.rate_index] / imu.gyro_lsb_per_deg_s)
    x = imu.x_sign * acc[imu.x_index]
    z = imu.z_sign * acc[imu.z_index]
    return rate, math.degrees(math.atan2(x, z)), math.sqrt(ax * ax + ay * ay + az * az)


def filter_step(
    pitch_deg: float,
    bias_deg_s: float,
    dt_s: float,
    rate_raw_deg_s: float,
    accel_pitch_deg: float,
    f_norm_g: float,
    idle: bool,
    cfg: FilterConfig,
    tilt_rejected_s: float = 0.0,
) -> tuple[float, float, bool, float]:
    """One complementary-filter update (see the module docstring).

    Parameters
    ----------
    tilt_rejected_s : float
        How long the tilt gate alone has been rejecting the accelerometer (state).

    Returns
    -------
    pitch_deg, bias_deg_s : float
        New estimate and gyro bias.
    accel_used : bool
        Whether the accelerometer term entered this step.
    tilt_rejected_s : float
        The updated tilt-rejection time.

    Examples
    --------
    >>> filter_step(0.0, 0.0, 0.01, 100.0, 0.0, 1.0, False, FilterConfig(tau_s=2.0))[0]  # doctest: +ELLIPSIS
    0.995024...
    """
    if idle:
        gain = cfg.bias_rate_per_s * dt_s
        bias_deg_s += (gain if gain < 1.0 else 1.0) * (rate_raw_deg_s - bias_deg_s)
    pred = pitch_deg + (rate_raw_deg_s - bias_deg_s) * dt_s
    if abs(f_norm_g - 1.0) > cfg.accel_gate_g:
        return pred, bias_deg_s, False, tilt_rejected_s
    if cfg.tilt_gate_deg is not None and abs(accel_pitch_deg - pred) > cfg.tilt_gate_deg:
        recovery = cfg.tilt_gate_recovery_s
        if recovery is None or tilt_rejected_s <= recovery:
            return pred, bias_deg_s, False, tilt_rejected_s + dt_s
    else:
        tilt_rejected_s = 0.0  # agreement (or no tilt gate): any recovery is over
    alpha = cfg.tau_s / (cfg.tau_s + dt_s)
    return alpha * pred + (1.0 - alpha) * accel_pitch_deg, bias_deg_s, True, tilt_rejected_s


def pid_step(
    integral: float,
    pitch_prev_deg: float,
    pitch_deg: float,
    pitch_ref_deg: float,
    dt_s: float,
    enabled: bool,
    cfg: PidConfig,
) -> tuple[float, float]:
    """One PID update; returns ``(u, integral)``. ``dt_s = 0`` (first sample) gives no D term.

    Examples
    --------
    >>> pid_step(0.0, 0.0, 1.0, 0.0, 0.01, True, PidConfig(kp=10.0, ki=0.0, kd=0.5))
    (60.0, 0.01)
    """
    if not enabled:
        return 0.0, 0.0
    e = pitch_deg - pitch_ref_deg
    integral += e * dt_s
    rate = (pitch_deg - pitch_prev_deg) / dt_s if dt_s > 0 else 0.0
    return cfg.kp * e + cfg.ki * integral + cfg.kd * rate, integral


def mix(
    u: float, base_duty_pct: float, delta_max_pct: float, duty_max_pct: float, motors: bool = True
) -> tuple[float, float, float]:
    """Duty mixer: ``(delta, d_top, d_bot)`` in percent.

    Examples
    --------
    >>> mix(30.0, 12.0, 24.0, 24.0)
    (24.0, 24.0, 0.0)
    >>> mix(5.0, 12.0, 24.0, 24.0, motors=False)
    (5.0, 0.0, 0.0)
    """
    delta = min(max(u, -delta_max_pct), delta_max_pct)
    if not motors:
        return delta, 0.0, 0.0
    top = min(max(base_duty_pct + delta, 0.0), duty_max_pct)
    bot = min(max(base_duty_pct - delta, 0.0), duty_max_pct)
    return delta, top, bot


# ----------------------------------------------------------------------------- stepwise driver
@dataclass(frozen=True)
class FirmwareOutput:
    """What one firmware step computes (degrees, °/s, percent duty)."""

    pitch_est_deg: float
    pitch_rate_deg_s: float
    bias_deg_s: float
    accel_pitch_deg: float
    f_norm_g: float
    accel_used: bool
    u: float
    delta_pct: float
    duty_top_pct: float
    duty_bot_pct: float
    yaw_est_deg: float = 0.0
    yaw_u: float = 0.0
    rudder_pct: float = 0.0


class Firmware:
    """The robot's pitch loop as a stateful object: one :meth:`step` per loop step.

    Parameters
    ----------
    robot : Robot
        Supplies ``imu`` and ``controller``.
    tilt_gate_deg : float, None or "config"
        Override the config's tilt-angle gate.
    bias_deg_s : float
        Initial gyro-bias estimate.

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> fw = Firmware(load_robot())
    >>> fw.step(0.0, (0, 0, 16384, 0, 0, 0), base_duty_pct=0.0, pitch_ref_deg=0.0,
    ...         pitch_control=False, motors=False, idle=True).u
    0.0
    """

    def __init__(
        self, robot: Robot, *, tilt_gate_deg: float | None | Literal["config"] = "config", bias_deg_s=0.0
    ):
        self.imu = ImuMap.from_robot(robot)
        self.filter = FilterConfig.from_robot(robot, tilt_gate_deg=tilt_gate_deg)
        self.pid = PidConfig.from_robot(robot)
        self.limits = {k: (v.delta_max_pct, v.duty_max_pct) for k, v in robot.controller.limits.items()}
        self.pitch_deg = 0.0
        self.bias_deg_s = float(bias_deg_s)
        self.integral = 0.0
        self.tilt_rejected_s = 0.0
        self.t_s: float | None = None
        self.yaw = YawLoop(robot)

    def __copy__(self) -> Firmware:
        """A copy with its own yaw-loop state (a shallow copy would share the :class:`YawLoop`)."""
        clone = object.__new__(Firmware)
        clone.__dict__.update(self.__dict__)
        clone.yaw = copy.copy(self.yaw)
        return clone

    def step(
        self,
        t_s: float,
        raw_counts,
        *,
        base_duty_pct: float,
        pitch_ref_deg: float,
        pitch_control: bool = True,
        motors: bool = True,
        limits: str = "swim",
        idle: bool = False,
        rudder: bool = False,
        yaw_ref_deg: float = 0.0,
    ) -> FirmwareOutput:
        """Run one loop step on a raw sample ``(ax, ay, az, gx, gy, gz)`` taken at ``t_s``.

        ``rudder`` switches the yaw loop (:class:`YawLoop`) on; ``yaw_ref_deg`` is its target.
        """
        rate_raw, acc, fnorm = imu_inputs(raw_counts, self.imu)
        if self.t_s is None:
            dt, used = 0.0, True
            self.pitch_deg = prev = acc
        else:
            dt = float(t_s) - self.t_s
            if dt <= 0:
                raise ValueError(f"Firmware.step: expected t_s after {self.t_s}, found {t_s}")
            prev = self.pitch_deg
            self.pitch_deg, self.bias_deg_s, used, self.tilt_rejected_s = filter_step(
                prev, self.bias_deg_s, dt, rate_raw, acc, fnorm, idle, self.filter, self.tilt_rejected_s
            )
        self.t_s = float(t_s)
        u, self.integral = pid_step(
            self.integral, prev, self.pitch_deg, pitch_ref_deg, dt, pitch_control, self.pid
        )
        dmax, cap = self.limits[limits]
        delta, top, bot = mix(u, base_duty_pct, dmax, cap, motors)
        yaw, yaw_u, rud = self.yaw.step(dt, raw_counts, idle=idle, enabled=rudder, yaw_ref_deg=yaw_ref_deg)
        return FirmwareOutput(
            self.pitch_deg, rate_raw - self.bias_deg_s, self.bias_deg_s, acc, fnorm, used, u, delta, top, bot,
            yaw, yaw_u, rud,
        )  # fmt: skip


# ----------------------------------------------------------------------------- array drivers
@dataclass(frozen=True)
class FilterTrace:
    """Per-sample outputs of :func:`run_filter` / :func:`run_firmware` (arrays of length N)."""

    pitch_est_deg: np.ndarray
    bias_deg_s: np.ndarray
    accel_pitch_deg: np.ndarray
    f_norm_g: np.ndarray
    rate_raw_deg_s: np.ndarray
    accel_used: np.ndarray
    u: np.ndarray | None = None
    duty_top_pct: np.ndarray | None = None
    duty_bot_pct: np.ndarray | None = None


def imu_inputs_array(raw_counts: np.ndarray, imu: ImuMap = ImuMap()):
    """Vectorised :func:`imu_inputs` on an (N, 6) array; same numbers, element by element.

    The accelerometer pitch takes ``math.atan2`` per sample: NumPy's vectorised ``arctan2``
    (SIMD on some CPUs) differs from it in the last bit on a few percent of samples, which
    would make the array drivers differ from :class:`Firmware` and from machine to machine.

    Examples
    --------
    >>> r, a, f = imu_inputs_array(np.array([[0, 0, 16384, 0, -131, 0]]))
    >>> float(r[0]), float(a[0]), float(f[0])
    (1.0, 0.0, 1.0)
    """
    raw = np.asarray(raw_counts, dtype=float)

    def scaled(j: int, lsb: float) -> np.ndarray:  # v / 1.0 is v exactly: float inputs are not copied
        return raw[:, j] if lsb == 1.0 else raw[:, j] / lsb

    ax, ay, az = (scaled(j, imu.accel_lsb_per_g) for j in range(3))
    acc = (ax, ay, az)
    rate = scaled(imu.rate_index, imu.gyro_lsb_per_deg_s)
    rate = imu.rate_sign * rate  # a new array (never a view of the input)
    x = acc[imu.x_index] if imu.x_sign == 1 else imu.x_sign * acc[imu.x_index]
    z = acc[imu.z_index] if imu.z_sign == 1 else imu.z_sign * acc[imu.z_index]
    fnorm = ax * ax
    fnorm += ay * ay
    fnorm += az * az
    np.sqrt(fnorm, out=fnorm)
    pitch = np.fromiter(map(math.atan2, x.tolist(), z.tolist()), dtype=float, count=len(x))
    return rate, np.degrees(pitch), fnorm


def _dt(t_s: np.ndarray) -> np.ndarray:
    t = np.asarray(t_s, dtype=float)
    dt = np.empty_like(t)
    dt[0] = 0.0
    dt[1:] = t[1:] - t[:-1]
    if len(t) > 1 and not (dt[1:] > 0).all():
        raise ValueError("run_filter: expected strictly increasing t_s")
    return dt


def run_filter(
    t_s: np.ndarray,
    raw_counts: np.ndarray,
    *,
    imu: ImuMap = ImuMap(),
    cfg: FilterConfig = FilterConfig(),
    idle: np.ndarray | None = None,
    bias_deg_s: float = 0.0,
    pitch_deg: float | None = None,
) -> FilterTrace:
    """Run the complementary filter over a whole log (identical to stepping :class:`Firmware`).

    Parameters
    ----------
    t_s : array (N,)
        Strictly increasing sample times.
    raw_counts : array (N, 6)
        ``ax, ay, az, gx, gy, gz`` raw counts.
    imu, cfg : ImuMap, FilterConfig
        Scaling/axes and filter parameters (``.from_robot(robot)``).
    idle : bool array (N,), optional
        Samples where the gyro bias may adapt (default: none).
    bias_deg_s : float
        Initial bias estimate.
    pitch_deg : float, optional
        Estimate at the first sample (default: its accelerometer pitch, as the
        firmware starts); replay's resync restarts from a logged estimate.

    Examples
    --------
    >>> t = np.arange(3) * 0.01
    >>> raw = np.array([[0, 0, 16384, 0, 0, 0]] * 3)
    >>> run_filter(t, raw).pitch_est_deg.tolist()
    [0.0, 0.0, 0.0]
    """
    rate, acc, fnorm = imu_inputs_array(raw_counts, imu)
    dt = _dt(t_s)
    n = len(dt)
    pitch = np.empty(n)
    bias = np.empty(n)
    used = np.empty(n, dtype=bool)
    if n == 0:
        return FilterTrace(pitch, bias, acc, fnorm, rate, used)
    idle_a = np.zeros(n, dtype=bool) if idle is None else np.asarray(idle, dtype=bool)
    p, b = float(acc[0] if pitch_deg is None else pitch_deg), float(bias_deg_s)
    pitch[0], bias[0], used[0] = p, b, True
    if cfg.tilt_gate_deg is None:
        # Only idle samples change the bias and no gate depends on the state: step the idle stretches
        # with the core and run the ones in between (fixed bias) as the linear recursion.
        edges = np.flatnonzero(np.diff(idle_a[1:].astype(np.int8))) + 2
        spans = [slice(lo, hi) for lo, hi in zip([1, *edges.tolist()], [*edges.tolist(), n], strict=True)]
    else:
        spans = [slice(1, n)]
    for s in spans:
        if s.start >= s.stop:
            continue
        if cfg.tilt_gate_deg is None and not idle_a[s.start]:
            pitch[s], used[s] = _fixed_bias_steps(p, b, dt[s], rate[s], acc[s], fnorm[s], cfg)
            bias[s] = b
        else:
            pitch[s], bias[s], used[s] = _core_steps(p, b, dt[s], rate[s], acc[s], fnorm[s], idle_a[s], cfg)
        p, b = float(pitch[s.stop - 1]), float(bias[s.stop - 1])
    return FilterTrace(pitch, bias, acc, fnorm, rate, used)


def _core_steps(
    p: float,
    b: float,
    dt: np.ndarray,
    rate: np.ndarray,
    acc: np.ndarray,
    fnorm: np.ndarray,
    idle: np.ndarray,
    cfg: FilterConfig,
) -> tuple[list[float], list[float], list[bool]]:
    """:func:`filter_step` sample by sample from the state ``(p, b)``: pitch, bias and accel_used."""
    rej = 0.0
    pl, bl, ul = [], [], []
    step = filter_step
    for dtk, rk, ak, fk, ik in zip(
        dt.tolist(), rate.tolist(), acc.tolist(), fnorm.tolist(), idle.tolist(), strict=True
    ):
        p, b, u, rej = step(p, b, dtk, rk, ak, fk, ik, cfg, rej)
        pl.append(p)
        bl.append(b)
        ul.append(u)
    return pl, bl, ul


def _fixed_bias_steps(
    p: float,
    b: float,
    dt: np.ndarray,
    rate: np.ndarray,
    acc: np.ndarray,
    fnorm: np.ndarray,
    cfg: FilterConfig,
) -> tuple[list[float], np.ndarray]:
    """:func:`filter_step` over non-idle samples without a tilt gate, in the same floating-point steps.

    With the bias fixed and only the ``|f|`` gate, which depends on the inputs alone, each step is
    ``p = a*(p + x) + y`` with ``x = (rate - bias)*dt`` and, where the accelerometer is used,
    ``a = tau/(tau + dt)``, ``y = (1 - a)*acc``, else ``a = 1``, ``y = -0.0`` (``1*v + -0.0`` is
    ``v`` exactly). The per-sample terms are array operations (the same IEEE operations as the
    scalar core), so only the three-operation recursion is a Python loop. Returns pitch and
    accel_used.
    """
    x = (rate - b) * dt
    ok = ~(np.abs(fnorm - 1.0) > cfg.accel_gate_g)  # the core's test, NaN included
    a = cfg.tau_s / (cfg.tau_s + dt)
    y = (1.0 - a) * acc
    if not ok.all():
        a = np.where(ok, a, 1.0)
        y = np.where(ok, y, -0.0)
    out: list[float] = []
    app = out.append
    for ak, xk, yk in zip(a.tolist(), x.tolist(), y.tolist(), strict=True):
        p = ak * (p + xk) + yk
        app(p)
    return out, ok


def run_pid(
    t_s: np.ndarray,
    pitch_est_deg: np.ndarray,
    pitch_ref_deg: np.ndarray,
    *,
    cfg: PidConfig = PidConfig(),
    enabled: np.ndarray | None = None,
) -> np.ndarray:
    """Controller output ``u`` over a whole log (identical to stepping :class:`Firmware`).

    Examples
    --------
    >>> run_pid(np.array([0.0, 0.01]), np.array([0.0, 1.0]), np.zeros(2)).tolist()
    [0.0, 60.0]
    """
    dt = _dt(t_s).tolist()
    n = len(dt)
    on = [True] * n if enabled is None else np.asarray(enabled, dtype=bool).tolist()
    pe = np.asarray(pitch_est_deg, dtype=float).tolist()
    pr = np.asarray(pitch_ref_deg, dtype=float).tolist()
    out = []
    integral = 0.0
    prev = pe[0] if n else 0.0
    for k in range(n):
        u, integral = pid_step(integral, prev, pe[k], pr[k], dt[k], on[k], cfg)
        out.append(u)
        prev = pe[k]
    return np.array(out, dtype=float)


def mix_array(
    u: np.ndarray,
    base_duty_pct: np.ndarray,
    delta_max_pct: np.ndarray,
    duty_max_pct: np.ndarray,
    motors: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised :func:`mix` (same saturations, element by element)."""
    u = np.asarray(u, dtype=float)
    delta = np.minimum(np.maximum(u, -delta_max_pct), delta_max_pct)
    top = np.minimum(np.maximum(base_duty_pct + delta, 0.0), duty_max_pct)
    bot = np.minimum(np.maximum(base_duty_pct - delta, 0.0), duty_max_pct)
    if motors is not None:
        off = ~np.asarray(motors, dtype=bool)
        top = np.where(off, 0.0, top)
        bot = np.where(off, 0.0, bot)
    return delta, top, bot


def run_firmware(
    t_s: np.ndarray,
    raw_counts: np.ndarray,
    pitch_ref_deg: np.ndarray,
    robot: Robot,
    *,
    base_duty_pct: np.ndarray | float = 0.0,
    pitch_control: np.ndarray | None = None,
    motors: np.ndarray | None = None,
    limits: np.ndarray | str = "swim",
    idle: np.ndarray | None = None,
    tilt_gate_deg: float | None | Literal["config"] = "config",
) -> FilterTrace:
    """Filter, PID and mixer over a whole log: what :class:`Firmware` gives step by step.

    Per-sample flags are arrays of length N (``limits`` an array of ``"swim"``/``"exit"``
    or one name).

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> t = np.array([0.0, 0.01])
    >>> raw = np.array([[0, 0, 16384, 0, 0, 0], [2859, 0, 16135, 0, 0, 0]])
    >>> tr = run_firmware(t, raw, np.zeros(2), load_robot(), base_duty_pct=12.0)
    >>> [round(float(x), 2) for x in tr.u]
    [0.0, 3.0]
    """
    imu = ImuMap.from_robot(robot)
    cfg = FilterConfig.from_robot(robot, tilt_gate_deg=tilt_gate_deg)
    tr = run_filter(t_s, raw_counts, imu=imu, cfg=cfg, idle=idle)
    u = run_pid(t_s, tr.pitch_est_deg, pitch_ref_deg, cfg=PidConfig.from_robot(robot), enabled=pitch_control)
    n = len(u)
    lim = np.full(n, limits, dtype=object) if isinstance(limits, str) else np.asarray(limits, dtype=object)
    table = robot.controller.limits
    dmax = np.array([table[name].delta_max_pct for name in lim], dtype=float)
    cap = np.array([table[name].duty_max_pct for name in lim], dtype=float)
    base = np.broadcast_to(np.asarray(base_duty_pct, dtype=float), (n,))
    _, top, bot = mix_array(u, base, dmax, cap, motors)
    return FilterTrace(
        tr.pitch_est_deg,
        tr.bias_deg_s,
        tr.accel_pitch_deg,
        tr.f_norm_g,
        tr.rate_raw_deg_s,
        tr.accel_used,
        u,
        top,
        bot,
    )


# ----------------------------------------------------------------------------- yaw loop
# The paper (Sec. "Vertically stacked thruster pair and tail rudder"): "a PID controller uses the
# gyro-integrated angle to drive the gearmotor with signed PWM" through the DRV8833 H-bridge. So:
#
#     yaw  = yaw_{k-1} + (r_raw - bias_r)*dt        (r_raw = robot.imu.yaw_rate_axis, "+gz": CCW from above)
#     bias_r adapts while idle exactly like the pitch gyro's bias (bias_rate_per_s)
#     u    = kp*e + ki*∫e dt + kd*(yaw_k - yaw_{k-1})/dt,   e = yaw - yaw_ref   (pid_step, the pitch core)
#     pwm  = -sat(u, ±pwm_max_pct), 0 inside ±dead_band_pct, 0 with the loop off
#
# Positive rudder PWM drives the rudder's trailing edge to +y (left), which yaws the body
# counter-clockwise (positive): the minus sign makes the loop drive the error down.


@dataclass(frozen=True)
class YawConfig:
    """The yaw loop's gyro axis, PID gains and H-bridge limits (``robot.imu``, ``robot.controller.yaw``).

    Attributes
    ----------
    kp, ki, kd : float
        PID gains, % rudder PWM per degree (per degree·s, per °/s).
    pwm_max_pct : float
        H-bridge saturation of the signed PWM.
    dead_band_pct : float
        Commands smaller than this are not sent (0: none; the paper gives none).
    bias_rate_per_s : float
        Gyro-bias adaptation rate while idle (the pitch filter's, ``controller.bias_rate_per_s``).
    gyro_lsb_per_deg_s : float
        Gyro counts per °/s.
    rate_index, rate_sign : int
        Column of the yaw-rate axis in :data:`RAW_FIELDS` and its sign.

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> cfg = YawConfig.from_robot(load_robot())
    >>> RAW_FIELDS[cfg.rate_index], cfg.rate_sign
    ('gz', 1)
    """

    kp: float = 2.0
    ki: float = 0.0
    kd: float = 0.1
    pwm_max_pct: float = 100.0
    dead_band_pct: float = 0.0
    bias_rate_per_s: float = 0.1
    gyro_lsb_per_deg_s: float = 131.0
    rate_index: int = 5
    rate_sign: int = 1

    def __post_init__(self) -> None:
        check_fields(self, "Robot", "controller.yaw")  # gains >= 0, PWM limits in 0-100 %
        if not self.gyro_lsb_per_deg_s > 0:
            raise FieldError(
                "YawConfig",
                "gyro_lsb_per_deg_s",
                f"expected a positive sensitivity, found {self.gyro_lsb_per_deg_s}",
            )

    @classmethod
    def from_robot(cls, robot: Robot) -> YawConfig:
        """The yaw loop of ``robot`` (gains from ``controller.yaw``, axis from ``imu.yaw_rate_axis``)."""
        y = robot.controller.yaw
        axis = robot.imu.yaw_rate_axis
        return cls(
            y.kp, y.ki, y.kd, y.pwm_max_pct, y.dead_band_pct, robot.controller.bias_rate_per_s,
            robot.imu.gyro_lsb_per_deg_s, _INDEX[axis[1:]], 1 if axis[0] == "+" else -1,
        )  # fmt: skip

    @property
    def pid(self) -> PidConfig:
        return PidConfig(self.kp, self.ki, self.kd)


def yaw_step(
    yaw_deg: float, bias_deg_s: float, dt_s: float, rate_raw_deg_s: float, idle: bool, cfg: YawConfig
) -> tuple[float, float]:
    """One gyro integration of the yaw angle; returns ``(yaw_deg, bias_deg_s)``.

    Examples
    --------
    >>> yaw_step(0.0, 0.0, 0.01, 100.0, False, YawConfig())
    (1.0, 0.0)
    """
    if idle:
        gain = cfg.bias_rate_per_s * dt_s
        bias_deg_s += (gain if gain < 1.0 else 1.0) * (rate_raw_deg_s - bias_deg_s)
    return yaw_deg + (rate_raw_deg_s - bias_deg_s) * dt_s, bias_deg_s


def rudder_pwm(u: float, cfg: YawConfig, enabled: bool = True) -> float:
    """Signed rudder PWM (%) for the yaw PID output ``u``: ``-sat(u)``, dead band, 0 when off.

    Examples
    --------
    >>> rudder_pwm(30.0, YawConfig()), rudder_pwm(-500.0, YawConfig()), rudder_pwm(5.0, YawConfig(), False)
    (-30.0, 100.0, 0.0)
    """
    if not enabled:
        return 0.0
    cap = cfg.pwm_max_pct
    pwm = 0.0 - (cap if u > cap else (-cap if u < -cap else u))  # 0.0 - 0.0 is +0.0
    return 0.0 if abs(pwm) < cfg.dead_band_pct else pwm


class YawLoop:
    """The firmware's yaw loop as a stateful object (run inside :meth:`Firmware.step`).

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> loop = YawLoop(load_robot())
    >>> loop.step(0.0, (0, 0, 16384, 0, 0, 0), idle=False, enabled=True, yaw_ref_deg=0.0)
    (0.0, 0.0, 0.0)
    >>> yaw, u, pwm = loop.step(0.01, (0, 0, 16384, 0, 0, 1310), idle=False, enabled=True, yaw_ref_deg=0.0)
    >>> round(yaw, 6), pwm < 0
    (0.1, True)
    """

    def __init__(self, robot: Robot, *, bias_deg_s: float = 0.0):
        self.cfg = YawConfig.from_robot(robot)
        self._pid = self.cfg.pid
        self.yaw_deg = 0.0
        self.bias_deg_s = float(bias_deg_s)
        self.integral = 0.0

    def step(
        self, dt_s: float, raw_counts, *, idle: bool, enabled: bool, yaw_ref_deg: float
    ) -> tuple[float, float, float]:
        """One loop step (``dt_s = 0`` at the first sample); returns ``(yaw_deg, u, rudder_pct)``."""
        cfg = self.cfg
        prev = self.yaw_deg
        if dt_s > 0:
            rate = cfg.rate_sign * (raw_counts[cfg.rate_index] / cfg.gyro_lsb_per_deg_s)
            self.yaw_deg, self.bias_deg_s = yaw_step(prev, self.bias_deg_s, dt_s, rate, idle, cfg)
        u, self.integral = pid_step(self.integral, prev, self.yaw_deg, yaw_ref_deg, dt_s, enabled, self._pid)
        return self.yaw_deg, u, rudder_pwm(u, cfg, enabled)


@dataclass(frozen=True)
class YawTrace:
    """Per-sample outputs of :func:`run_yaw` (arrays of length N)."""

    yaw_est_deg: np.ndarray
    bias_deg_s: np.ndarray
    u: np.ndarray
    rudder_pct: np.ndarray


def run_yaw(
    t_s: np.ndarray,
    raw_counts: np.ndarray,
    robot: Robot,
    *,
    rudder: np.ndarray | bool = False,
    idle: np.ndarray | None = None,
    yaw_ref_deg: np.ndarray | float = 0.0,
) -> YawTrace:
    """The yaw loop over a whole log: what :class:`Firmware` gives step by step (replay).

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> t = np.array([0.0, 0.01, 0.02])
    >>> raw = np.array([[0, 0, 16384, 0, 0, 1310]] * 3)
    >>> tr = run_yaw(t, raw, load_robot(), rudder=True)
    >>> [round(float(y), 6) for y in tr.yaw_est_deg], bool(tr.rudder_pct[-1] < 0)
    ([0.0, 0.1, 0.2], True)
    """
    dt = _dt(t_s).tolist()
    n = len(dt)
    loop = YawLoop(robot)
    raw = np.asarray(raw_counts).tolist()
    on = np.broadcast_to(np.asarray(rudder, dtype=bool), (n,)).tolist()
    idle_l = [False] * n if idle is None else np.asarray(idle, dtype=bool).tolist()
    ref = np.broadcast_to(np.asarray(yaw_ref_deg, dtype=float), (n,)).tolist()
    yaw, bias, us, pwm = [], [], [], []
    for k in range(n):
        y, u, p = loop.step(dt[k], raw[k], idle=idle_l[k], enabled=on[k], yaw_ref_deg=ref[k])
        yaw.append(y)
        bias.append(loop.bias_deg_s)
        us.append(u)
        pwm.append(p)
    return YawTrace(np.array(yaw), np.array(bias), np.array(us), np.array(pwm))


__all__ = [
    "IDLE_PHASES",
    "RAW_FIELDS",
    "YawConfig",
    "YawLoop",
    "YawTrace",
    "FilterConfig",
    "FilterTrace",
    "Firmware",
    "FirmwareOutput",
    "ImuMap",
    "PidConfig",
    "filter_step",
    "imu_inputs",
    "imu_inputs_array",
    "is_idle",
    "mix",
    "mix_array",
    "pid_step",
    "run_filter",
    "run_firmware",
    "run_pid",
    "run_yaw",
    "rudder_pwm",
    "yaw_step",
]
