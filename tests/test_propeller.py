"""B-series model: the bundled table, the reference values, the torque match, the thrust model."""

from __future__ import annotations

import csv
from dataclasses import dataclass

import numpy as np
import pytest
from conftest import shared_file

from trackkit.config import Motor, Propeller
from trackkit.errors import InputError
from trackkit.propeller import (
    G_M_S2,
    bollard_point,
    bollard_sweep,
    kt_kq,
    load_table,
    motor_torque_mNm,
    open_water,
    reynolds_075r,
    reynolds_correction,
    solve_operating_points,
)

MOTOR = Motor("8520 coreless DC", stall_torque_mNm=1.8, no_load_rpm=45000.0)


@dataclass(frozen=True)
class MotorLine:
    """A bare torque line (``propeller.MotorLike``), not a robot config: a ship's engine is outside
    the range table that a ``Motor`` is checked against at construction."""

    stall_torque_mNm: float
    no_load_rpm: float


SHIP_ENGINE = MotorLine(5e7, 300.0)

# ../shared/reference/bseries/README.md, "Reference values (no Reynolds correction)".
REFERENCE = [
    # Z, P/D, AE/A0, J, KT, KQ, eta0
    (2, 0.6, 0.40, 0.0, 0.21495, 0.020651, None),
    (3, 0.6, 0.40, 0.0, 0.22804, 0.021477, None),
    (4, 1.0, 0.70, 0.0, 0.45474, 0.067538, None),
    (4, 1.0, 0.70, 0.4, 0.31425, 0.049210, 0.4065),
    (4, 1.0, 0.70, 0.8, 0.12973, 0.023973, 0.6890),
]

# Same README, "Bollard torque match": D -> (Z=2 gf, rpm), (Z=3 gf, rpm).
BOLLARD = {
    10: ((58.9, 31130), (61.3, 30842)),
    15: ((81.3, 16261), (83.7, 16014)),
    20: ((76.7, 8880), (78.6, 8727)),
    25: ((67.4, 5328), (68.9, 5231)),
    30: ((58.8, 3456), (60.1, 3392)),
}


def test_bundled_table_matches_the_reference_table_term_by_term():
    path = shared_file("reference", "bseries", "bseries_oo1975.csv")
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    table = load_table()
    for which, terms in (("KT", table.kt), ("KQ", table.kq)):
        ref = [r for r in rows if r["which"] == which]
        assert len(ref) == len(terms)
        for row, term in zip(ref, terms, strict=True):
            assert term[0] == pytest.approx(float(row["C"]), rel=1e-12, abs=0), (which, row["n"])
            assert term[1:].tolist() == [int(row[k]) for k in "stuv"], (which, row["n"])


def test_bundled_table_term_counts_and_majority_values():
    table = load_table()
    assert table.kt.shape == (39, 5) and table.kq.shape == (47, 5)
    by_exponents = {tuple(int(x) for x in t[1:]): t[0] for t in table.kq}
    assert by_exponents[(0, 6, 2, 2)] == pytest.approx(-0.0004659, rel=1e-12)
    assert by_exponents[(1, 3, 1, 0)] == pytest.approx(0.00318086, rel=1e-12)


@pytest.mark.parametrize("blades, pd, ae, j, kt_ref, kq_ref, eta_ref", REFERENCE)
def test_reference_values(blades, pd, ae, j, kt_ref, kq_ref, eta_ref):
    ow = open_water(j, blades=blades, pitch_ratio=pd, area_ratio=ae)
    assert float(ow["kt"]) == pytest.approx(kt_ref, abs=6e-6)
    assert float(ow["kq"]) == pytest.approx(kq_ref, abs=6e-7)
    if eta_ref is not None:
        assert float(ow["eta0"]) == pytest.approx(eta_ref, abs=6e-5)


@pytest.mark.parametrize("diameter_mm", sorted(BOLLARD))
@pytest.mark.parametrize("blades", [2, 3])
def test_torque_matched_bollard_table(diameter_mm, blades):
    thrust_ref, rpm_ref = BOLLARD[diameter_mm][blades - 2]
    op = bollard_point(Propeller(blades, float(diameter_mm), 0.6, 0.40), MOTOR)
    assert op.thrust_gf == pytest.approx(thrust_ref, abs=0.051)
    assert op.rpm == pytest.approx(rpm_ref, abs=0.51)
    # The match itself: propeller torque equals the motor line at that speed.
    assert op.torque_mNm == pytest.approx(float(motor_torque_mNm(op.rpm, MOTOR)), rel=1e-9)
    # And T = KT rho n^2 D^4 with the J = 0 coefficient.
    n = op.rpm / 60
    assert op.thrust_gf == pytest.approx(op.kt * 998.0 * n**2 * (diameter_mm / 1000) ** 4 / G_M_S2 * 1000)


def test_model_optimum_near_15_5_mm():
    d = np.linspace(10, 30, 2001)
    for blades in (2, 3):
        s = bollard_sweep(d, blades=blades, pitch_ratio=0.6, area_ratio=0.40, motor=MOTOR)
        best = d[int(np.argmax(s["thrust_gf"]))]
        assert 15.0 <= best <= 16.5, (blades, best)


def test_reynolds_at_robot_scale_is_a_few_1e4_and_warned():
    for blades in (2, 3):
        for d in (15.0, 20.0, 30.0):
            op = bollard_point(Propeller(blades, d, 0.6, 0.40), MOTOR)
            assert 3e4 <= op.reynolds <= 6.5e4
            assert op.warnings and "extrapolation" in op.warnings[0]
    # A ship-scale propeller is not warned.
    big = bollard_point(Propeller(4, 2000.0, 1.0, 0.7), SHIP_ENGINE)
    assert big.reynolds > 2e6 and not big.warnings


def test_reynolds_075r_definition():
    # c(0.75R) = 2.073 * 0.4 * 0.02 / 3; V = 0.75 pi n D; nu = 1e-6.
    n = 9000 / 60
    expected = 2.073 * 0.4 * 0.02 / 3 * np.hypot(1.0, 0.75 * np.pi * n * 0.02) / 1e-6
    got = reynolds_075r(diameter_mm=20, rpm=9000, blades=3, area_ratio=0.4, advance_speed_m_s=1.0)
    assert float(got) == pytest.approx(expected, rel=1e-12)


def test_reynolds_correction_vanishes_at_2e6_and_grows_above():
    j = np.linspace(0.0, 1.0, 11)
    for blades, pd, ae in ((4, 1.0, 0.70), (3, 0.6, 0.40), (5, 1.2, 0.85)):
        dkt, dkq = reynolds_correction(j, blades=blades, pitch_ratio=pd, area_ratio=ae, reynolds=2e6)
        assert np.max(np.abs(dkt)) < 1e-3
        assert np.max(np.abs(dkq)) < 2e-4
    # Far above the basis the correction is no longer negligible (B4-70 over J 0..1).
    dkt, _ = reynolds_correction(j, blades=4, pitch_ratio=1.0, area_ratio=0.7, reynolds=2e6)
    dkt8, _ = reynolds_correction(j, blades=4, pitch_ratio=1.0, area_ratio=0.7, reynolds=1e8)
    assert np.max(np.abs(dkt8)) > 3 * np.max(np.abs(dkt))
    # Applied only above 2e6: at and below it KT is the plain regression.
    base = kt_kq(j, blades=4, pitch_ratio=1.0, area_ratio=0.7)
    at = kt_kq(j, blades=4, pitch_ratio=1.0, area_ratio=0.7, reynolds=2e6)
    above = kt_kq(j, blades=4, pitch_ratio=1.0, area_ratio=0.7, reynolds=1e7)
    np.testing.assert_array_equal(base[0], at[0])
    dkt7, dkq7 = reynolds_correction(j, blades=4, pitch_ratio=1.0, area_ratio=0.7, reynolds=1e7)
    np.testing.assert_allclose(above[0], base[0] + dkt7, atol=1e-15)
    np.testing.assert_allclose(above[1], base[1] + dkq7, atol=1e-15)


def test_bad_geometry_is_an_input_error():
    with pytest.raises(InputError, match="blade count"):
        kt_kq(0.0, blades=1, pitch_ratio=0.6, area_ratio=0.4)
    with pytest.raises(InputError, match="pitch ratio"):
        kt_kq(0.0, blades=3, pitch_ratio=5.0, area_ratio=0.4)
    with pytest.raises(InputError, match="diameters"):
        bollard_sweep([-1.0], blades=3, pitch_ratio=0.6, area_ratio=0.4, motor=MOTOR)
    with pytest.raises(InputError, match="motor"):
        bollard_sweep([20.0], blades=3, pitch_ratio=0.6, area_ratio=0.4, motor=MotorLine(0.0, 1.0))


def test_operating_points_in_advance_balance_torque():
    prop = Propeller(3, 20.0, 0.6, 0.40)
    va = np.array([0.0, 0.2, 0.5, 1.0, 1.5])
    for duty in (0.3, 0.6, 1.0):
        sol = solve_operating_points(va, duty, propeller=prop, motor=MOTOR)
        motor_q = motor_torque_mNm(sol["rpm"], MOTOR, duty=duty) / 1000
        np.testing.assert_allclose(sol["torque_nm"], motor_q, rtol=1e-9, atol=1e-12)
        kt, _ = kt_kq(sol["j"], blades=3, pitch_ratio=0.6, area_ratio=0.4)
        n = sol["rpm"] / 60
        np.testing.assert_allclose(sol["thrust_n"], kt * 998.0 * n**2 * 0.02**4, rtol=1e-12)
        np.testing.assert_allclose(sol["j"], va / (n * 0.02), rtol=1e-12)
        assert np.all(np.diff(sol["thrust_n"]) < 0)  # thrust falls with advance speed
    # At J = 0 and full duty: the bollard point.
    bollard = bollard_point(prop, MOTOR)
    sol0 = solve_operating_points(0.0, 1.0, propeller=prop, motor=MOTOR)
    assert float(sol0["rpm"]) == pytest.approx(bollard.rpm, rel=1e-9)


def test_freewheeling_propeller_has_zero_torque_and_drag():
    prop = Propeller(3, 20.0, 0.6, 0.40)
    sol = solve_operating_points([0.0, 2.0], 0.0, propeller=prop, motor=MOTOR)
    assert sol["torque_nm"].tolist() == [0.0, 0.0]
    assert sol["thrust_n"][0] == 0.0 and sol["thrust_n"][1] < 0


def test_thrust_keeps_falling_beyond_3_m_s_no_clamp():
    prop = Propeller(3, 20.0, 0.6, 0.40)
    va = np.linspace(0.0, 12.0, 49)
    sol = solve_operating_points(va, 1.0, propeller=prop, motor=MOTOR)
    assert np.all(np.diff(sol["thrust_n"]) < 0)  # strictly falling through 3 m/s and on to drag
    assert sol["thrust_n"][-1] < 0 < sol["thrust_n"][16]


# ----------------------------------------------------------------------------- CLI
def _run(args):
    from typer.testing import CliRunner

    from cli import app

    return CliRunner().invoke(app, args)


def test_cli_json_keys_and_values():
    import json

    result = _run(["bseries", "--blades", "3", "--diameter-mm", "20", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert list(data)[:6] == ["kt", "kq", "rpm", "torque_mNm", "thrust_gf", "reynolds"]
    assert list(data)[6:] == ["voltage_v", "current_a", "power_w", "thrust_gf_per_a", "thrust_gf_per_w"]
    # the nominal line as an ideal motor at its rated 3.7 V: the issue's ~1.85 A
    assert data["voltage_v"] == 3.7 and data["current_a"] == pytest.approx(1.85, abs=0.01)
    assert data["power_w"] == pytest.approx(3.7 * data["current_a"])
    assert data["thrust_gf_per_w"] == pytest.approx(data["thrust_gf"] / data["power_w"])
    assert data["thrust_gf"] == pytest.approx(78.6, abs=0.05)
    assert data["rpm"] == pytest.approx(8727, abs=0.5)
    assert "extrapolation" in result.stderr


def test_cli_sweep_table_and_figures(tmp_path):
    import json

    result = _run(["bseries", "--sweep", "10:30:1", "--json", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)["rows"]
    assert len(rows) == 2 * 21
    by_key = {(r["blades"], r["diameter_mm"]): r for r in rows}
    for d, refs in BOLLARD.items():
        for blades, (gf, rpm) in zip((2, 3), refs, strict=True):
            assert by_key[(blades, float(d))]["thrust_gf"] == pytest.approx(gf, abs=0.051)
            assert by_key[(blades, float(d))]["rpm"] == pytest.approx(rpm, abs=0.51)
    for name in (
        "bseries_torque_match.png",
        "bseries_thrust_vs_diameter.png",
        "bseries_electrics_vs_diameter.png",
    ):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    text = _run(["bseries", "--sweep", "10:30:5"])
    assert text.exit_code == 0 and "83.7" in text.stdout and "16014" in text.stdout


def test_cli_fitted_motor_at_the_bench_voltage_is_the_dyno_model():
    import json

    from trackkit.config import load_robot
    from trackkit.motor import DCMotor, bollard

    result = _run(
        ["bseries", "--blades", "3", "--diameter-mm", "20", "--motor", "fitted", "--voltage-v", "4.75"]
    )
    assert result.exit_code == 0, result.output
    data = json.loads(
        _run(
            [
                "bseries",
                "--blades",
                "3",
                "--diameter-mm",
                "20",
                "--motor",
                "fitted",
                "--voltage-v",
                "4.75",
                "--json",
            ]
        ).stdout
    )
    op = bollard(Propeller(3, 20.0, 0.6, 0.40), DCMotor.from_config(load_robot().motor), 4.75)
    assert data["thrust_gf"] == pytest.approx(op.thrust_gf, rel=1e-12)
    assert data["current_a"] == pytest.approx(op.current_a, rel=1e-12)
    # the bench's 78.9 gf at 2.95 A (paper), within the fit's 1 %
    assert data["thrust_gf"] == pytest.approx(78.9, rel=0.01) and data["current_a"] == pytest.approx(
        2.95, rel=0.01
    )
    assert "fitted motor at 4.75 V" in result.stdout


def test_cli_single_propeller_figures(tmp_path):
    result = _run(["bseries", "--blades", "2", "--diameter-mm", "15", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "81.3" in result.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "bseries_open_water.png",
        "bseries_thrust_vs_advance.png",
    ]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--blades", "1", "--diameter-mm", "20"], "blade count"),
        (["--blades", "3", "--diameter-mm", "-5"], "--diameter-mm: expected a diameter in (0, 2000] mm"),
        (["--sweep", "10:30"], "START:STOP:STEP"),
        (["--sweep", "30:10:1"], "START <= STOP"),
        ([], "expected --blades and --diameter-mm"),
        (["--blades", "3", "--diameter-mm", "20", "--rho", "0"], "--rho"),
        (
            ["--blades", "3", "--diameter-mm", "20", "--motor", "big"],
            "--motor: expected 'nominal' or 'fitted'",
        ),
        (
            ["--blades", "3", "--diameter-mm", "20", "--voltage-v", "-1"],
            "--voltage-v: expected a voltage in (0, 1000] V",
        ),
    ],
)
def test_cli_bad_input_one_line_exit_2_no_output(tmp_path, args, message):
    out = tmp_path / "out"
    result = _run(["bseries", *args, "--out", str(out)])
    assert result.exit_code == 2
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and message in lines[0], result.stderr
    assert result.stdout == ""
    assert not out.exists()


def test_cli_bad_input_in_a_real_process(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "trackkit", "bseries", "--blades", "9", "--diameter-mm", "20", "--json"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "blade count" in proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""


def test_geometry_outside_the_tested_series_is_warned():
    b2 = bollard_point(Propeller(2, 20.0, 0.6, 0.40), MOTOR)
    b3 = bollard_point(Propeller(3, 20.0, 0.6, 0.40), MOTOR)
    assert any("B2-40 lies outside the tested B-series" in w for w in b2.warnings)
    assert not any("tested B-series" in w for w in b3.warnings)


def test_reynolds_correction_option_on_a_ship_scale_propeller():
    prop = Propeller(4, 2000.0, 1.0, 0.70)
    motor = SHIP_ENGINE
    plain = bollard_point(prop, motor)
    corrected = bollard_point(prop, motor, reynolds_correction=True)
    assert plain.reynolds > 2e6
    dkt, dkq = reynolds_correction(0.0, blades=4, pitch_ratio=1.0, area_ratio=0.7, reynolds=plain.reynolds)
    assert corrected.kt == pytest.approx(plain.kt + float(dkt), rel=1e-9)
    assert corrected.kq == pytest.approx(plain.kq + float(dkq), rel=1e-9)
    assert corrected.thrust_gf != pytest.approx(plain.thrust_gf, rel=1e-6)
    # At the robot's scale the option changes nothing (Rn << 2e6).
    small = bollard_point(Propeller(3, 20.0, 0.6, 0.4), MOTOR, reynolds_correction=True)
    assert small.thrust_gf == bollard_point(Propeller(3, 20.0, 0.6, 0.4), MOTOR).thrust_gf
