"""trackkit.fitting: least squares over simulator parameters, CIs from the Jacobian, the fitted config."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from trackkit.analysis.compare import Side
from trackkit.config import load_robot
from trackkit.errors import InputError
from trackkit.fitting import fit_trials, param_key, toml_dumps, write_fit
from trackkit.trial import make_trial, write_trial


def _track(t, x, z, pitch, protocol):
    df = pd.DataFrame({"t_s": t, "x_mm": x, "z_mm": z, "pitch_deg": pitch})
    return make_trial(df, view="side", source="sim", protocol=protocol, body_length_mm=65.0)


#: A one-phase protocol without a physical event: trials align on their first sample.
HOLD_PROTOCOL = (
    'name = "hold"\ndescription = "toy"\nmount = "pivot"\n[[phase]]\nname = "HOLD"\nduration_s = 2.0\n'
)


def linear_model(protocol, robot, seed):
    """z is linear in (thrust_scale, drag_scale); aligned on the start (the 'hold' protocol)."""
    h = robot.hydro
    t = np.arange(0, 2, 0.01)
    z = 30 * h.thrust_scale * np.sin(2 * np.pi * t) - 20 * h.drag_scale * t
    return Side("toy", track=_track(t, 100 * t, z, 0 * t, "hold"))


def leap_model(protocol, robot, seed):
    """A smooth nonlinear 'leap': a run-up whose top speed and time constant depend on thrust and drag."""
    h = robot.hydro
    t = np.arange(0, 1.6, 0.004)
    vmax = 1.2 * np.sqrt(h.thrust_scale / h.drag_scale)
    tau = 0.25 / np.sqrt(h.thrust_scale * h.drag_scale)
    a = np.radians(50.0)
    speed = vmax * (1 - np.exp(-t / tau))
    s = vmax * (t - tau * (1 - np.exp(-t / tau)))  # path length, m
    t_c = 0.9
    s_c, v_c = np.interp(t_c, t, s), np.interp(t_c, t, speed)
    x = np.where(t < t_c, s * np.cos(a), s_c * np.cos(a) + v_c * np.cos(a) * (t - t_c))
    z = np.where(t < t_c, (s - s_c) * np.sin(a), v_c * np.sin(a) * (t - t_c) - 4.905 * (t - t_c) ** 2)
    vz = np.where(t < t_c, speed * np.sin(a), v_c * np.sin(a) - 9.81 * (t - t_c))
    vx = np.where(t < t_c, speed * np.cos(a), v_c * np.cos(a))
    pitch = np.degrees(np.arctan2(vz, vx))
    return Side("toy", track=_track(t + 0.05 * seed, 1000 * x, 1000 * z, pitch, "leap"))


def _measured(model, seed=0, noise=0.0, **scales):
    robot = load_robot(overrides={param_key(k): v for k, v in scales.items()})
    side = model(None, robot, seed)
    tr = side.track
    rng = np.random.default_rng(seed)
    data = tr.data.copy()
    for col in ("x_mm", "z_mm", "pitch_deg"):
        data[col] = data[col] + noise * rng.standard_normal(len(data))
    data["t_s"] = data["t_s"] + 3.7  # the measurement's clock starts elsewhere
    return make_trial(data, meta=tr.meta)


def load_protocol_text(text):
    import tempfile
    from pathlib import Path

    from trackkit.config import load_protocol

    path = Path(tempfile.mkdtemp()) / "hold.toml"
    path.write_text(text)
    return load_protocol(path)


def test_nonlinear_model_recovers_parameters():
    measured = _measured(leap_model, thrust_scale=1.15, drag_scale=0.9)
    res = fit_trials([measured], ["thrust_scale", "drag_scale"], simulate=leap_model)
    assert res.fitted_values == pytest.approx([1.15, 0.9], rel=1e-3)
    assert res.residual_after["rms"] < 1e-3 * res.residual_before["rms"]
    assert res.alignments[0]["event"] == "surface_up_crossing"
    assert res.alignments[0]["offset_s"] == pytest.approx(-3.7, abs=1e-6)
    assert res.sim_runs <= 60 and res.converged


def test_linear_model_ci_matches_ordinary_least_squares():
    sigma = 0.5
    measured = _measured(linear_model, seed=3, noise=sigma, thrust_scale=1.2, drag_scale=0.8)
    hold = load_protocol_text(HOLD_PROTOCOL)
    res = fit_trials([measured], ["thrust_scale", "drag_scale"], simulate=linear_model, protocol=hold)
    # the same problem by ordinary least squares on the z channel (x and pitch are pure noise rows)
    t = np.arange(0, 2, 0.01)
    X = np.column_stack([30 * np.sin(2 * np.pi * t), -20 * t])
    d = measured.data
    beta, *_ = np.linalg.lstsq(X, d["z_mm"].to_numpy(), rcond=None)
    dx = d["x_mm"] - 100 * t
    resid = np.concatenate([d["z_mm"] - X @ beta, dx - dx.mean(), d["pitch_deg"]])
    dof = len(resid) - 2 - 1  # two parameters and the x origin
    s2 = np.sum(resid**2) / dof
    se = np.sqrt(np.diag(s2 * np.linalg.inv(X.T @ X)))
    assert res.fitted_values == pytest.approx(beta, rel=1e-6)
    assert res.stderr_iid == pytest.approx(se, rel=1e-3)
    assert 0.8 < res.variance_factor < 1.25  # white residuals: the AR(1) correction is about 1
    assert res.stderr == pytest.approx(se * np.sqrt(res.variance_factor), rel=1e-3)
    from scipy.stats import t as student_t

    q = student_t.ppf(0.975, dof)
    iid = res.to_dict()["params"]
    assert [iid[n]["ci_low_iid"] for n in res.names] == pytest.approx(beta - q * se, rel=1e-4)
    assert [iid[n]["ci_high_iid"] for n in res.names] == pytest.approx(beta + q * se, rel=1e-4)
    assert np.all(np.abs(res.fitted_values - [1.2, 0.8]) < 4 * res.stderr)  # the truth is plausibly inside
    assert res.residual_after["channels"]["z_mm"] == pytest.approx(sigma, rel=0.15)


def test_write_fit_config_loads_with_fitted_values(tmp_path):
    measured = _measured(leap_model, thrust_scale=1.1, drag_scale=1.05)
    write_trial(measured, tmp_path / "m.csv")
    res = fit_trials([tmp_path / "m.csv"], ["thrust_scale", "drag_scale"], simulate=leap_model)
    written, (json_path, robot_path) = write_fit(res, tmp_path / "fit")
    assert res.robot_path is None and written.robot_path == robot_path  # frozen: a new result
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.robot_path = robot_path
    robot = load_robot(robot_path)
    assert robot.hydro.thrust_scale == pytest.approx(res.fitted_values[0])
    assert robot.hydro.drag_scale == pytest.approx(res.fitted_values[1])
    assert robot.body == load_robot().body and robot.controller == load_robot().controller
    import json

    data = json.loads(json_path.read_text())
    assert {"key", "initial", "value", "stderr", "ci_low", "ci_high", "ci_level"} <= set(
        data["params"]["thrust_scale"]
    )
    assert "variance_factor" in data["residual_correlation"]
    assert data["residual_before"]["rms"] > data["residual_after"]["rms"]
    assert data["robot_config"] == str(robot_path)
    assert data == json.loads(json.dumps(written.to_dict())) and written["params"] == data["params"]


def test_toml_roundtrip_of_the_bundled_robot(tmp_path):
    from trackkit.config import DEFAULT_ROBOT
    from trackkit.schema import read_toml

    data = read_toml(DEFAULT_ROBOT)
    (tmp_path / "r.toml").write_text(toml_dumps(data, header="round trip"))
    assert read_toml(tmp_path / "r.toml") == data


def test_bad_parameters_and_trials():
    measured = _measured(leap_model)
    with pytest.raises(InputError, match="no 'hydro.warp_scale'"):
        fit_trials([measured], ["warp_scale"], simulate=leap_model)
    with pytest.raises(InputError, match="expected a numeric field"):
        fit_trials([measured], ["imu.model"], simulate=leap_model)
    with pytest.raises(InputError, match="at least one parameter"):
        fit_trials([measured], [], simulate=leap_model)
    anonymous = make_trial(measured.data, view="side")
    with pytest.raises(InputError, match="name its protocol"):
        fit_trials([anonymous], ["thrust_scale"], simulate=leap_model)


@pytest.mark.parametrize(
    "args,message",
    [
        (["nope.csv"], "found nothing there"),
        (["{m}", "--params", "warp_scale"], "no 'hydro.warp_scale'"),
        (["{m}", "--params", ","], "at least one parameter"),
        (["{anon}", "--params", "thrust_scale"], "name its protocol"),
        (["{m}", "--set", "nokey"], "expected KEY=VALUE"),
    ],
)
def test_fit_command_bad_input(tmp_path, args, message):
    from typer.testing import CliRunner

    from cli import app

    measured = _measured(leap_model)
    write_trial(measured, tmp_path / "m.csv")
    write_trial(make_trial(measured.data, view="side"), tmp_path / "anon.csv")
    args = [a.format(m=tmp_path / "m.csv", anon=tmp_path / "anon.csv") for a in args]
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["fit", *args, "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert result.output.count("\n") == 1 and message in result.output, result.output
    assert not out.exists()


def test_fit_command_error_is_one_line_on_stderr(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "trackkit", "fit", str(tmp_path / "nope.csv"), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert (
        proc.stderr.count("\n") == 1
        and "found nothing there" in proc.stderr
        and "Traceback" not in proc.stderr
    )
    assert not (tmp_path / "out").exists()


def test_fit_recovers_perturbed_simulator_parameters():
    """The proof: simulate with known perturbed parameters, fit from the default robot, recover within 5 %."""
    import sim2d
    from trackkit.config import load_protocol

    truth = {"added_mass_scale": 1.1, "thrust_scale": 0.9, "drag_scale": 1.15}
    protocol = load_protocol("water_exit").with_case("rudder")  # a short trial: about 1 s
    robot = load_robot(overrides={param_key(k): v for k, v in truth.items()})
    run = sim2d.simulate(protocol, robot, seed=1, metrics=False)  # another IMU noise draw than the fit's
    data = run.track.data[["t_s", "x_mm", "z_mm", "pitch_deg"]].copy()
    rng = np.random.default_rng(5)
    for col, sd in (("x_mm", 0.3), ("z_mm", 0.3), ("pitch_deg", 0.5)):  # tracking noise
        data[col] += sd * rng.standard_normal(len(data))
    data["t_s"] += 1.234  # the camera's clock
    data["x_mm"] += 250.0  # and its origin
    measured = make_trial(data, view="side", source="video", protocol="water_exit", extra={"case": "rudder"})
    res = fit_trials([measured], list(truth), seed=0, start="robot")  # gradient steps from the defaults only
    for name, value, err in zip(res.names, res.fitted_values, res.stderr, strict=True):
        assert value == pytest.approx(truth[name], rel=0.05), (name, value)
        # and the stricter reading: the perturbation from the default (1.0) itself, within 5 % or, where
        # the fit itself reports a larger uncertainty (added mass: stderr ~0.007 with the tether and
        # the interpolated events, 0.0155 off for a 0.1 perturbation), within 3 of its standard errors
        tol = max(0.05 * abs(truth[name] - 1.0), 3.0 * err)
        assert abs((value - 1.0) - (truth[name] - 1.0)) <= tol, (name, value, err)
        assert err < 0.02, (name, err)  # and that uncertainty stays small
    assert res.residual_after["rms"] < 0.1 * res.residual_before["rms"]
    assert res.sim_runs <= 80
    assert res.alignments[0]["event"] == "surface_up_crossing"
    # correlated residuals (another IMU draw, smooth x): the corrected intervals are wider than the iid ones
    assert res.variance_factor > 2
    assert np.all(res.stderr > 1.4 * res.stderr_iid)


def test_telemetry_only_trial_is_fitted_on_the_estimate_like_for_like():
    """A robot log has only the on-board estimate; the fit compares it with the simulation's estimate,
    not with its true pitch (here they differ by a 5 deg estimator offset)."""

    def pivot_model(protocol, robot, seed):
        t = np.arange(0, 4, 0.01)
        true = 20 * robot.hydro.thrust_scale * np.sin(2 * np.pi * 0.5 * t) * (t >= 1)
        track = make_trial(pd.DataFrame({"t_s": t, "pitch_deg": true}), view="side", protocol="sine_pivot")
        phase = np.where(t >= 1, "SINE", "IDLE")
        tel = make_trial(
            pd.DataFrame(
                {
                    "t_s": t,
                    "phase": phase,
                    "pitch_est_deg": true + 5.0,
                    "pitch_ref_deg": 20 * np.sin(2 * np.pi * 0.5 * t) * (t >= 1),
                }
            ),
            source="telemetry",
            protocol="sine_pivot",
        )
        return Side("toy", track=track, telemetry=tel)

    log = pivot_model(None, load_robot(overrides={"hydro.thrust_scale": 0.8}), 0).telemetry
    res = fit_trials([log], ["thrust_scale"], simulate=pivot_model, start="robot")
    assert res.alignments[0]["event"] == "sine"
    assert res.fitted_values[0] == pytest.approx(0.8, rel=1e-4)
    assert res.residual_after["rms"] < 1e-3


def test_two_trials_are_fitted_jointly():
    a = _measured(leap_model, seed=0, thrust_scale=1.1, drag_scale=0.95)
    b = _measured(leap_model, seed=2, thrust_scale=1.1, drag_scale=0.95)  # another clock offset
    res = fit_trials([a, b], ["thrust_scale", "drag_scale"], simulate=leap_model)
    assert res.fitted_values == pytest.approx([1.1, 0.95], rel=1e-3)
    assert len(res.alignments) == 2 and res.to_dict()["trials"] == [a.origin, b.origin]


def test_fit_command_writes_config_json_and_figures(tmp_path):
    import json

    from typer.testing import CliRunner

    import sim2d
    from cli import app
    from trackkit.config import load_protocol

    run = sim2d.simulate(
        load_protocol("water_exit").with_case("rudder"),
        load_robot(overrides={"hydro.thrust_scale": 0.9}),
        seed=0,
        metrics=False,
    )
    data = run.track.data[["t_s", "x_mm", "z_mm", "pitch_deg"]]
    write_trial(
        make_trial(data, view="side", protocol="water_exit", extra={"case": "rudder"}), tmp_path / "m.csv"
    )
    out = tmp_path / "fit"
    result = CliRunner().invoke(
        app,
        [
            "fit",
            str(tmp_path / "m.csv"),
            "--params",
            "thrust_scale",
            "--start",
            "robot",
            "--out",
            str(out),
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["params"]["thrust_scale"]["value"] == pytest.approx(0.9, rel=0.01)
    assert data["residual_after"]["rms"] < data["residual_before"]["rms"]
    assert load_robot(out / "robot_fitted.toml").hydro.thrust_scale == pytest.approx(
        data["params"]["thrust_scale"]["value"]
    )
    assert (out / "fit_0.png").stat().st_size > 0 and (out / "fit.json").is_file()


def test_a_simulated_trial_is_refitted_with_its_own_seed(tmp_path):
    """A `trackkit sim` output names its seed: re-simulating with it leaves only the parameters to find."""
    import sim2d
    from trackkit.config import load_protocol

    run = sim2d.simulate(
        load_protocol("water_exit"), load_robot(overrides={"hydro.thrust_scale": 0.93}), seed=4
    )
    sim2d.write_outputs(run, tmp_path / "run")
    res = fit_trials([tmp_path / "run"], ["thrust_scale"], start="robot")
    assert res.fitted_values[0] == pytest.approx(0.93, rel=1e-3)
    assert res.residual_after["rms"] < 0.05


def test_runs_that_lose_the_event_are_penalised_not_fatal():
    """Below thrust 0.9 the toy never leaves the water: the grid start visits such points."""

    def sinking_model(protocol, robot, seed):
        side = leap_model(protocol, robot, seed)
        if robot.hydro.thrust_scale < 0.9:
            data = side.track.data.copy()
            data["z_mm"] = -50.0 - 0 * data["z_mm"]
            return Side("toy", track=make_trial(data, meta=side.track.meta))
        return side

    measured = _measured(sinking_model, thrust_scale=1.05, drag_scale=1.0)
    res = fit_trials([measured], ["thrust_scale", "drag_scale"], simulate=sinking_model)
    assert "could not be aligned" in res.message
    assert res.fitted_values == pytest.approx([1.05, 1.0], rel=1e-3)
