"""The simulated MPU-6050: what the robot's IMU reports about the simulated motion.

At every physics step :meth:`Mpu6050.update` takes the true acceleration of the
centre of mass (where the IMU is assumed to sit), the pitch and the pitch rate,
forms the **specific force** ``f = a − g`` in the body frame (so a burst of thrust
shows as ``|f|`` well above 1 g and the firmware's accelerometer gate fires, as
on the robot), clips it and the rate at the configured ranges (the analogue
front end saturates first) and runs them through the sensor's digital low-pass
filter (a first-order section at ``robot.imu.dlpf_hz``, 42 Hz). At every loop step
:meth:`Mpu6050.sample` adds a per-run bias and white noise (``robot.sim``,
seeded; drawn per channel and added to the body signal before the mounting
sign, so an equivalent axis config gives the same motion), quantises to raw
int16 counts with the config's LSB/g and LSB/(°/s), and saturates at the
configured range (±2 g, ±250 °/s).

Axes follow ``robot.imu``: the body x (forward) and z (up) components go to the
channels named by ``accel_pitch_x``/``accel_pitch_z`` (with their signs), the
nose-up pitch rate to ``pitch_rate_axis`` (``-gy`` on the right-handed x-forward,
y-left, z-up board), the yaw rate (:mod:`sim2d.yaw`, counter-clockwise seen from
above) to ``yaw_rate_axis`` (``+gz``), so :func:`trackkit.control.imu_inputs`
recovers pitch ``atan2(f_x, f_z)`` and the nose-up rate and the yaw loop its
rate. The remaining channels read noise and bias only.
"""

from __future__ import annotations

import math

import numpy as np

from trackkit.config import Robot
from trackkit.constants import G_M_S2

_NAMES = ("ax", "ay", "az", "gx", "gy", "gz")


class Mpu6050:
    """Stateful IMU model; one :meth:`update` per physics step, one :meth:`sample` per loop step.

    Examples
    --------
    At rest and level the accelerometer reads +1 g on z, the gyro nothing:

    >>> from trackkit.config import load_robot
    >>> imu = Mpu6050(load_robot(overrides={"sim.accel_noise_g": 0.0, "sim.gyro_noise_deg_s": 0.0,
    ...     "sim.accel_bias_g": 0.0, "sim.gyro_bias_deg_s": 0.0}), seed=0)
    >>> for _ in range(50):
    ...     imu.update(0.0, 0.0, 0.0, 0.0, 0.002)
    >>> imu.sample()
    (0, 0, 16384, 0, 0, 0)
    """

    def __init__(self, robot: Robot, *, seed: int = 0):
        imu, sim = robot.imu, robot.sim
        self._rng = np.random.default_rng(seed)
        self._accel_lsb = imu.accel_lsb_per_g
        self._gyro_lsb = imu.gyro_lsb_per_deg_s
        self._accel_max = 32767.0
        self._gyro_max = 32767.0
        self._fc_hz = imu.dlpf_hz
        # the front end clips at the int16 rails (±2 g -> ±32768 counts; ±250 °/s -> 250.1 °/s)
        self._accel_range_g = max(imu.accel_range_g, 32768.0 / imu.accel_lsb_per_g)
        self._gyro_range_deg_s = max(imu.gyro_range_deg_s, 32768.0 / imu.gyro_lsb_per_deg_s)
        # channel index and sign of the body-x accel, body-z accel and pitch-rate gyro
        self._ix, self._sx = _NAMES.index(imu.accel_pitch_x[1:]), (1 if imu.accel_pitch_x[0] == "+" else -1)
        self._iz, self._sz = _NAMES.index(imu.accel_pitch_z[1:]), (1 if imu.accel_pitch_z[0] == "+" else -1)
        self._iq = _NAMES.index(imu.pitch_rate_axis[1:])
        self._sq = 1 if imu.pitch_rate_axis[0] == "+" else -1
        self._ir = _NAMES.index(imu.yaw_rate_axis[1:])
        self._sr = 1 if imu.yaw_rate_axis[0] == "+" else -1
        self._r = 0.0
        self._noise = np.array([sim.accel_noise_g] * 3 + [sim.gyro_noise_deg_s] * 3)
        self._bias = self._rng.normal(0.0, 1.0, 6) * np.array(
            [sim.accel_bias_g] * 3 + [sim.gyro_bias_deg_s] * 3
        )
        self._block: list[list[float]] = []
        self._k = 0
        self._fx = 0.0
        self._fz = 1.0
        self._q = 0.0
        self._started = False
        self._alpha_dt = -1.0
        self._alpha = 1.0

    def update(
        self,
        ax_m_s2: float,
        az_m_s2: float,
        pitch_rad: float,
        q_rad_s: float,
        dt_s: float,
        r_rad_s: float = 0.0,
    ) -> None:
        """Advance the low-pass filter by ``dt_s`` with the true CoM acceleration (lab x, z) and rates
        (pitch ``q_rad_s``, yaw ``r_rad_s``)."""
        c, s = math.cos(pitch_rad), math.sin(pitch_rad)
        fxw = ax_m_s2 / G_M_S2
        fzw = az_m_s2 / G_M_S2 + 1.0
        fx = c * fxw + s * fzw
        fz = -s * fxw + c * fzw
        qd = math.degrees(q_rad_s)
        # the analogue front end saturates before the digital low-pass filter
        ga, gq = self._accel_range_g, self._gyro_range_deg_s
        fx = ga if fx > ga else (-ga if fx < -ga else fx)
        fz = ga if fz > ga else (-ga if fz < -ga else fz)
        qd = gq if qd > gq else (-gq if qd < -gq else qd)
        rd = math.degrees(r_rad_s)
        rd = gq if rd > gq else (-gq if rd < -gq else rd)
        if not self._started:
            self._fx, self._fz, self._q, self._r = fx, fz, qd, rd
            self._started = True
            return
        if dt_s != self._alpha_dt:
            self._alpha = 1.0 - math.exp(-2.0 * math.pi * self._fc_hz * dt_s)
            self._alpha_dt = dt_s
        a = self._alpha
        self._fx += a * (fx - self._fx)
        self._fz += a * (fz - self._fz)
        self._q += a * (qd - self._q)
        self._r += a * (rd - self._r)

    def sample(self) -> tuple[int, int, int, int, int, int]:
        """Raw counts ``(ax, ay, az, gx, gy, gz)``: filtered signal + bias + noise, quantised, saturated."""
        if self._k >= len(self._block):  # noise + bias drawn in blocks (same stream, fewer calls)
            self._block = (self._bias + self._noise * self._rng.standard_normal((1024, 6))).tolist()
            self._k = 0
        values = list(self._block[self._k])  # per channel; out-of-plane channels read only this
        self._k += 1
        # added to the body signal before the mounting sign: an equivalent axis config ("-gy" for
        # "+gy" with the board turned over) leaves the simulated motion unchanged
        values[self._ix] = self._sx * (self._fx + values[self._ix])
        values[self._iz] = self._sz * (self._fz + values[self._iz])
        values[self._iq] = self._sq * (self._q + values[self._iq])
        values[self._ir] = self._sr * (self._r + values[self._ir])
        a_lsb, g_lsb = self._accel_lsb, self._gyro_lsb
        a_hi, g_hi = self._accel_max, self._gyro_max
        a_lo, g_lo = -a_hi - 1, -g_hi - 1
        out = []
        for v, lsb, lo, hi in (
            (values[0], a_lsb, a_lo, a_hi), (values[1], a_lsb, a_lo, a_hi), (values[2], a_lsb, a_lo, a_hi),
            (values[3], g_lsb, g_lo, g_hi), (values[4], g_lsb, g_lo, g_hi), (values[5], g_lsb, g_lo, g_hi),
        ):  # fmt: skip
            counts = round(v * lsb)
            out.append(int(lo if counts < lo else (hi if counts > hi else counts)))
        return out[0], out[1], out[2], out[3], out[4], out[5]
