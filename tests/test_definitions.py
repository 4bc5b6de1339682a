"""Issue 13, the definitions half: each metric definition on a closed-form case."""

from __future__ import annotations

import numpy as np
import pytest

from trackkit.io.dyno import read_rcbenchmark

# ----------------------------------------------------------------------------- bench tare


def _rcb_csv(path, esc, thrust, torque):
    head = "Time (s),ESC signal (µs),Torque (N·m),Thrust (gf),Voltage (V),Current (A),Electrical Power (W),"
    rows = [
        f"{4.0 * i:.3f},{e:g},{q:.6f},{f:.4f},7.8,{0.1 + f / 20:.3f},{7.8 * (0.1 + f / 20):.3f},"
        for i, (e, f, q) in enumerate(zip(esc, thrust, torque, strict=True))
    ]
    path.write_bytes(("\ufeff" + "\n".join([head, *rows]) + "\n").encode())
    return path


def test_rcbenchmark_tare_on_synthetic_sweeps_with_drift(tmp_path):
    # two sweeps, each from motor-off; the cell's zero drifts from -1.2 to +0.4 gf between them
    esc = [1000, 1200, 1400, 1000, 1000, 1200, 1400]
    true_thrust = np.array([0.0, 10.0, 30.0, 0.0, 0.0, 10.0, 30.0])
    zero = np.array([-1.2, -1.2, -1.2, 0.3, 0.5, 0.4, 0.4])  # 2nd step: median of 0.3, 0.5
    true_torque = true_thrust * 1e-4
    tq_zero = np.where(np.arange(7) < 3, 2e-4, -1e-4)
    trial = read_rcbenchmark(_rcb_csv(tmp_path / "r.csv", esc, true_thrust + zero, true_torque + tq_zero))
    tare = trial.meta.extra["tare"]
    assert tare["applied"] is True and [s["row"] for s in tare["steps"]] == [0, 3]
    assert [s["rows"] for s in tare["steps"]] == [1, 2]
    assert tare["steps"][0]["thrust_gf"] == pytest.approx(-1.2)
    assert tare["steps"][1]["thrust_gf"] == pytest.approx(0.4)
    np.testing.assert_allclose(trial.column("thrust_gf"), true_thrust + zero - np.r_[[-1.2] * 3, [0.4] * 4])
    np.testing.assert_allclose(trial.column("thrust_raw_gf"), true_thrust + zero, atol=1e-4)
    np.testing.assert_allclose(trial.column("torque_nm"), true_torque, atol=2e-6)


def test_rcbenchmark_without_a_motor_off_step_is_untared_and_says_so(tmp_path):
    trial = read_rcbenchmark(_rcb_csv(tmp_path / "r.csv", [1100, 1200], [5.0, 9.0], [0.0, 0.0]))
    tare = trial.meta.extra["tare"]
    assert tare["applied"] is False and "untared" in tare["warning"]
    np.testing.assert_allclose(trial.column("thrust_gf"), [5.0, 9.0])
