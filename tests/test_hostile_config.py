"""Hostile numbers in configs and --set: refused at the edge with one line, never run, never clipped."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trackkit.config import DEFAULT_ROBOT, load_protocol, load_robot
from trackkit.errors import InputError
from trackkit.ranges import RANGES, range_for

REPO = Path(__file__).resolve().parent.parent


def _numeric_leaves(node, prefix=""):
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _numeric_leaves(value, f"{prefix}.{key}" if prefix else key)
    elif isinstance(node, int | float) and not isinstance(node, bool):
        yield prefix


ROBOT_FIELDS = sorted(_numeric_leaves(tomllib.loads(Path(DEFAULT_ROBOT).read_text())))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1e308])
def test_every_numeric_robot_field_refuses_non_finite_and_huge(bad):
    accepted = []
    for name in ROBOT_FIELDS:
        try:
            load_robot(overrides={name: bad})
        except InputError as exc:
            assert name.split(".")[-1] in str(exc)
        else:
            accepted.append(name)
    assert not accepted


def _field_paths(tp, prefix=""):
    """Every dotted field path a config dataclass accepts (``*`` for table keys, ``[]`` for list items)."""
    import dataclasses
    import types
    import typing

    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        hints = typing.get_type_hints(tp)
        for f in dataclasses.fields(tp):
            yield from _field_paths(hints[f.name], f"{prefix}.{f.name}" if prefix else f.name)
    elif origin in (typing.Union, types.UnionType):
        for arg in args:
            yield from _field_paths(arg, prefix)
    elif origin is dict:
        yield from _field_paths(args[1], f"{prefix}.*")
    elif origin in (list, tuple):
        yield from _field_paths(args[0], f"{prefix}[]")
    else:
        yield prefix


@pytest.mark.parametrize("root", ["Robot", "Protocol"])
def test_every_ranged_field_is_a_real_field(root):
    import trackkit.config as config

    paths = set(_field_paths(getattr(config, root)))
    unknown = [
        k for k in RANGES[root] if k not in paths and not any(p.startswith(k.split("*")[0]) for p in paths)
    ]
    assert not unknown  # a typo in the table would never check anything


@pytest.mark.parametrize(
    "key, value, words",
    [
        ("body.mass_g", 1e-9, "a mass in [1, 100000] g"),
        ("imu.gyro_lsb_per_deg_s", 0, "(0, 1e+07]"),
        ("controller.loop_rate_hz", 1e6, "[1, 2000] Hz"),
        ("sim.substeps", 100_000_000, "[1, 100]"),
        ("controller.limits.swim.duty_max_pct", 300, "[0, 100] %"),
        ("propeller.diameter_mm", 1e308, "(0, 2000] mm"),
    ],
)
def test_out_of_range_robot_values_name_the_field_range_and_unit(key, value, words):
    with pytest.raises(InputError) as info:
        load_robot(overrides={key: value})
    assert f"'{key}'" in str(info.value) and words in str(info.value)


@pytest.mark.parametrize("value", [300, 1e9, -5, math.nan])
def test_duty_above_100_is_refused_not_clipped(value):
    with pytest.raises(InputError, match="BURST|phase"):
        load_protocol("leap", overrides={"phase.BURST.base_duty_pct": value})


@pytest.mark.parametrize("field", ["duration_s", "timeout_s"])
def test_phase_durations_must_be_finite_and_bounded(field):
    for bad in (math.nan, math.inf, 1e6, 0.0):
        with pytest.raises(InputError, match=field):
            load_protocol("leap", overrides={f"phase.CRUISE.{field}": bad})


def test_the_cost_of_a_run_is_bounded_with_the_bound_named():
    import sim2d

    robot = load_robot(overrides={"controller.loop_rate_hz": 2000.0, "sim.substeps": 100})
    with pytest.raises(InputError, match="expected at most 2000000 physics steps"):
        sim2d.simulate(load_protocol("taps", overrides={"phase.HOLD.duration_s": 20.0}), robot)


@settings(max_examples=40, deadline=None)
@given(
    key=st.sampled_from(ROBOT_FIELDS),
    value=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-(10**12), 10**12)),
)
def test_any_number_in_any_field_loads_in_range_or_is_one_input_error(key, value):
    try:
        robot = load_robot(overrides={key: value})
    except InputError as exc:
        assert "\n" not in str(exc)
        return
    rng = range_for("Robot", key)
    assert math.isfinite(float(value))
    if rng is not None:
        assert rng.contains(float(value))
    assert robot is not None


@pytest.mark.parametrize(
    "sets",
    [
        ["body.mass_g=nan"],
        ["sim.substeps=1e8"],
        ["controller.loop_rate_hz=1e6"],
        ["phase.BURST.base_duty_pct=300"],
        ["controller.tau_s=inf"],
    ],
)
def test_cli_refuses_hostile_sets_in_one_line(sets, tmp_path):
    from typer.testing import CliRunner

    from trackkit.cli import build_app

    args = ["sim", "leap", "--out", str(tmp_path / "o")]
    for item in sets:
        args += ["--set", item]
    result = CliRunner().invoke(build_app(), args)
    assert result.exit_code == 2, result.output
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
    assert result.stdout == "" and not (tmp_path / "o").exists()
