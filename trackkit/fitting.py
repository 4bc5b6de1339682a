"""Fit simulator parameters to measured trials by least squares on the aligned trajectories.

For each measured trial the simulator runs the protocol the trial names
(``meta.protocol``, with ``meta.extra["case"]`` when set; or one given for all)
with the robot config plus the trial parameters ``θ``. The simulation is aligned
onto the measurement by the protocol's physical event
(:func:`trackkit.analysis.compare.align`: the surface up-crossing for exits and
leaps, the step for pitch-ups, the first SINE sample for sine tracking) and the
residuals are, on the measured samples inside the time both cover at the start
values (a fixed grid, so every evaluation has the same residuals):

* ``x_mm``: horizontal position; the measured x origin is arbitrary, so the mean
  x difference is removed (a nuisance offset per trial, profiled out and counted
  in the degrees of freedom);
* ``z_mm``: height above the still-water surface;
* ``pitch_deg``: pitch (the track's, else the telemetry's on-board estimate,
  ``pitch_est_deg``; the simulation's is taken from the same kind of column).

Each channel is divided by its scale (:data:`SCALES`: 1 mm ≙ 1°). A channel
enters when both sides have it. :func:`scipy.optimize.least_squares` (trust
region reflective, forward differences with a relative step of 5 %,
:data:`DIFF_STEP`: events switch phases on the simulator's loop ticks, so the
objective is rough at small scales and a smaller step gives noisy gradients)
minimises the sum of squares from the robot's values.

Confidence intervals come from the Jacobian at the solution:
``cov = s² (JᵀJ)⁻¹`` with ``s² = Σr² / (m − p − k)`` (k x offsets) and the
Student-t quantile for ``m − p − k`` degrees of freedom. That formula assumes
independent residuals; samples of a smooth trajectory are strongly correlated,
so the reported ``stderr``/``ci_low``/``ci_high`` are inflated by the AR(1)
factor ``(1 + ρ)/(1 − ρ)`` (ρ the lag-1 autocorrelation of each residual
series, sample-weighted; ``residual_correlation`` in the result). The
uncorrected values are kept as ``*_iid``. Both are approximations and neither
covers model error (a systematic misfit, e.g. another IMU noise draw than the
trial's): judge that from ``residual_after`` against the measurement noise. A
very wide interval means the data do not pin that parameter down.

Parameter names: a bare name is a ``[hydro]`` key (``thrust_scale`` means
``hydro.thrust_scale``); dotted keys address any numeric robot field
(``controller.kp``).
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from trackkit.analysis.compare import Side, align, load_side, wrap_deg
from trackkit.atomic import write_json, write_text
from trackkit.config import DEFAULT_ROBOT, load_protocol, load_robot
from trackkit.errors import InputError
from trackkit.io.telemetry import telemetry_trial
from trackkit.schema import read_toml, set_dotted

DEFAULT_PARAMS = ("added_mass_scale", "thrust_scale", "drag_scale")
#: Residual scale of each channel (residual = difference / scale).
SCALES = {"x_mm": 1.0, "z_mm": 1.0, "pitch_deg": 1.0}
CI_LEVEL = 0.95
#: Relative finite-difference step: the simulator's events fall on its 10 ms loop ticks, so the
#: objective is piecewise smooth at small scales; a 5 % step spans that roughness.
DIFF_STEP = 0.05
#: Residual of every sample for a simulation that cannot be aligned (mm or deg).
FAILED_RESIDUAL = 1000.0
#: The coarse start grid: ±15 % around the robot's values, for up to 3 parameters (27 runs).
GRID_SPAN = 0.15
GRID_MAX_PARAMS = 3

#: ``simulate(protocol, robot, seed) -> Side`` (track and/or telemetry on one clock).
Simulator = Callable[[Any, Any, int], Side]


def param_key(name: str) -> str:
    """The robot config key of a parameter name.

    Examples
    --------
    >>> param_key("thrust_scale"), param_key("controller.kp")
    ('hydro.thrust_scale', 'controller.kp')
    """
    name = name.strip()
    return name if "." in name else f"hydro.{name}"


def sim2d_side(protocol: Any, robot: Any, seed: int) -> Side:
    """Run :func:`sim2d.simulate` and return its track and telemetry as one side."""
    import sim2d

    result = sim2d.simulate(protocol, robot, seed=seed, metrics=False)
    telemetry = result.telemetry
    if telemetry is not None and not hasattr(telemetry, "meta"):
        telemetry = telemetry_trial(telemetry, robot, origin="<sim telemetry>")
    return Side("simulation", track=result.track, telemetry=telemetry)


def _get(obj: Any, key: str) -> Any:
    for part in key.split("."):
        obj = obj[part] if isinstance(obj, dict) else getattr(obj, part)
    return obj


# ----------------------------------------------------------------------------- residuals
@dataclass
class _Target:
    """One measured trial, its protocol and its fixed residual grid."""

    side: Side
    protocol: Any
    channels: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)  # name -> (t, y)
    pitch_column: str = "pitch_deg"  # the measured pitch's column; the simulation's like for like


def _channel_data(
    side: Side, t_event: float, pitch_column: str = "pitch_deg"
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """x (from its value at the event), z and pitch series of a side.

    Pitch comes from ``pitch_column`` where a trial has it (the track's true
    ``pitch_deg`` or the telemetry's on-board ``pitch_est_deg``), else the other;
    ``out["pitch_column"]`` says which.
    """
    out: dict[str, Any] = {}
    tr = side.track
    if tr is not None and {"x_mm", "z_mm"} <= set(tr.data.columns):
        x = tr.column("x_mm")
        ok = np.isfinite(x)
        x0 = float(np.interp(t_event, tr.t_s[ok], x[ok]))
        out["x_mm"] = (tr.t_s, x - x0)
        out["z_mm"] = (tr.t_s, tr.column("z_mm"))
    other = "pitch_est_deg" if pitch_column == "pitch_deg" else "pitch_deg"
    for col in (pitch_column, other):
        for trial in (side.track, side.telemetry):
            if trial is not None and col in trial.data.columns and "pitch_deg" not in out:
                out["pitch_deg"] = (trial.t_s, trial.column(col))
                out["pitch_column"] = col
    return out


def _residuals(target: _Target, sim: Side) -> tuple[np.ndarray, dict[str, float]]:
    al = align(target.side, sim, event="auto", protocol=target.protocol)
    shifted = sim.shifted(al["offset_s"])
    sim_ch = _channel_data(shifted, al["t_a_s"], target.pitch_column)
    parts, rms = [], {}
    for name, (t, y) in target.channels.items():
        if name not in sim_ch:
            raise InputError(f"{target.side.label}: the simulation has no {name!r} to fit against")
        ts, ys = sim_ch[name]
        ok = np.isfinite(ys)
        diff = (np.interp(t, ts[ok], ys[ok]) - y) / SCALES[name]
        if name == "x_mm":  # the x origin is a nuisance parameter: profiled out (its mean removed)
            diff = diff - diff.mean()
        elif name == "pitch_deg":  # an orientation: a full turn of unwrapping is no difference
            diff = wrap_deg(diff * SCALES[name]) / SCALES[name]
        parts.append(diff)
        rms[name] = float(np.sqrt(np.mean((diff * SCALES[name]) ** 2)))
    return np.concatenate(parts), rms


def _setup_target(side: Side, protocol: Any, sim: Side, window_s: tuple[float, float] | None) -> _Target:
    al = align(side, sim, event="auto", protocol=protocol)
    shifted = sim.shifted(al["offset_s"])
    meas = _channel_data(side, al["t_a_s"])
    pitch_column = str(meas.pop("pitch_column", "pitch_deg"))
    simc = _channel_data(shifted, al["t_a_s"], pitch_column)
    target = _Target(side, protocol, pitch_column=pitch_column)
    for name, (t, y) in meas.items():
        if name not in simc:
            continue
        ts = simc[name][0]
        keep = (t >= ts[0]) & (t <= ts[-1]) & np.isfinite(y)
        if window_s is not None:
            keep &= (t >= al["t_a_s"] + window_s[0]) & (t <= al["t_a_s"] + window_s[1])
        if keep.sum() >= 2:
            target.channels[name] = (t[keep], y[keep])
    if not target.channels:
        raise InputError(
            f"{side.label}: expected x_mm/z_mm or pitch overlapping the simulation in time, found none"
        )
    return target


# ----------------------------------------------------------------------------- result
@dataclass
class FitResult:
    """Fitted parameters; :meth:`to_dict` gives the JSON written by ``trackkit fit``.

    ``sims_before``/``sims_after`` are the simulations at the start and fitted
    values (one per trial, for overlay figures); ``robot_data`` the fitted robot
    config as parsed TOML.
    """

    trials: list[Side]
    names: list[str]
    keys: list[str]
    initial: np.ndarray
    values: np.ndarray
    stderr: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    stderr_iid: np.ndarray
    variance_factor: float
    lag1: list[dict[str, float]]
    residual_before: dict[str, Any]
    residual_after: dict[str, Any]
    samples: int
    sim_runs: int
    converged: bool
    message: str
    robot_source: str
    robot_data: dict[str, Any]
    sims_before: list[Side]
    sims_after: list[Side]
    alignments: list[dict[str, Any]]
    robot_path: Path | None = None

    def to_dict(self) -> dict[str, Any]:
        """``trials``, ``params`` (per name: ``key``, ``initial``, ``value``, ``stderr``,
        ``ci_low``, ``ci_high``, ``ci_level``, and the uncorrected ``stderr_iid``, ``ci_low_iid``,
        ``ci_high_iid``), ``residual_correlation`` (``lag1`` per trial and channel,
        ``variance_factor``), ``residual_before``, ``residual_after``, ``samples``, ``sim_runs``,
        ``converged``, ``message``, ``alignment``, ``robot_config``."""
        params = {}
        half_iid = (self.ci_high - self.ci_low) / 2 / np.sqrt(self.variance_factor)
        for i, name in enumerate(self.names):
            params[name] = {
                "key": self.keys[i],
                "initial": float(self.initial[i]),
                "value": float(self.values[i]),
                "stderr": _finite(self.stderr[i]),
                "ci_low": _finite(self.ci_low[i]),
                "ci_high": _finite(self.ci_high[i]),
                "ci_level": CI_LEVEL,
                "stderr_iid": _finite(self.stderr_iid[i]),
                "ci_low_iid": _finite(self.values[i] - half_iid[i]),
                "ci_high_iid": _finite(self.values[i] + half_iid[i]),
            }
        return {
            "trials": [t.label for t in self.trials],
            "params": params,
            "residual_correlation": {"lag1": self.lag1, "variance_factor": self.variance_factor},
            "residual_before": self.residual_before,
            "residual_after": self.residual_after,
            "samples": self.samples,
            "sim_runs": self.sim_runs,
            "converged": self.converged,
            "message": self.message,
            "alignment": self.alignments,
            "robot_config": str(self.robot_path) if self.robot_path else None,
        }

    def table_row(self) -> dict[str, Any]:
        """Flat results for a batch table: values, CI bounds, RMS before/after, runs."""
        row: dict[str, Any] = {}
        for i, name in enumerate(self.names):
            row[name] = float(self.values[i])
            row[f"{name}_ci_low"] = _finite(self.ci_low[i])
            row[f"{name}_ci_high"] = _finite(self.ci_high[i])
        row["rms_before"] = self.residual_before["rms"]
        row["rms_after"] = self.residual_after["rms"]
        row["sim_runs"] = self.sim_runs
        return row


def _finite(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


# ----------------------------------------------------------------------------- fit
def fit_trials(
    measured: Sequence[Any],
    params: Sequence[str] = DEFAULT_PARAMS,
    *,
    robot_path: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
    protocol: Any = None,
    seed: int | None = None,
    case: str | None = None,
    simulate: Simulator | None = None,
    window_s: tuple[float, float] | None = None,
    start: str = "grid",
    max_sim_runs: int = 120,
) -> FitResult:
    """Fit robot parameters so simulations of the trials' protocols match the trials.

    The steps: the parameters and their start values (:func:`_parameters`,
    :func:`_start_values`), each trial's protocol and seed (:func:`_trial_runs`),
    the simulations (:class:`_Simulations`, cached by parameter values), the
    residual grids at the start values (:class:`_Problem`), least squares
    (:func:`_solve`), the uncertainties (:func:`_uncertainty`) and the fitted
    robot config (:func:`_fitted_robot_data`).

    Parameters
    ----------
    measured : sequence of path, Trial or Side
        The measured trials (see :func:`trackkit.analysis.compare.load_side`).
        Each names its protocol in its metadata unless ``protocol`` is given.
    params : sequence of str
        Parameter names (bare names are ``[hydro]`` keys).
    robot_path : path-like, optional
        Start from this robot config (default: the bundled robot).
    overrides : dict, optional
        Fixed dotted overrides applied before fitting.
    protocol : str, path or Protocol, optional
        Protocol for every trial, instead of their own.
    seed : int, optional
        Simulator seed, the same for every evaluation so the objective is
        deterministic. Default: a simulated trial's own seed (``meta.extra["seed"]``
        of a ``source="sim"`` trial: re-simulating it with its own noise draw),
        else 0.
    case : str, optional
        Protocol case for every trial (default: each trial's ``meta.extra["case"]``).
    simulate : callable, optional
        ``simulate(protocol, robot, seed) -> Side``; default :func:`sim2d_side`.
    window_s : (float, float), optional
        Fit only the samples from ``window_s[0]`` to ``window_s[1]`` seconds around
        the alignment event (default: all the time both cover).
    start : str
        ``grid``: start the optimiser from the best point of a coarse grid of
        ±:data:`GRID_SPAN` around the robot's values (``3**p`` simulations, for up to
        :data:`GRID_MAX_PARAMS` parameters; more parameters start from the robot);
        ``robot``: start from the robot's values.
    max_sim_runs : int
        Budget of simulations (about; the optimiser stops at its next check).

    Returns
    -------
    FitResult

    Raises
    ------
    InputError
        No parameters, an unknown or non-numeric parameter, a trial without a
        protocol, or data that do not overlap the simulation.
    """
    if start not in ("grid", "robot"):
        raise InputError(f"expected grid or robot, found {start!r}", param="start")
    names, keys = _parameters(params)
    overrides = dict(overrides or {})
    base_robot = load_robot(robot_path, overrides=overrides)
    x0 = _start_values(base_robot, names, keys)
    sides = [load_side(m, robot=base_robot) for m in measured]
    if not sides:
        raise InputError("fit: expected at least one measured trial, found none")
    protocols, seeds = _trial_runs(sides, protocol=protocol, case=case, seed=seed)
    sims = _Simulations(simulate or sim2d_side, protocols, seeds, robot_path, overrides, keys)
    sims0 = sims(x0)
    targets = [_setup_target(s, p, sim, window_s) for s, p, sim in zip(sides, protocols, sims0, strict=True)]
    problem = _Problem(targets, sims)
    before = problem.summary(x0)
    sol = _solve(problem, x0, start=start, max_sim_runs=max_sim_runs)
    x = sol.x
    stderr_iid, stderr, factor, lag1, tq = _uncertainty(sol, targets)
    after = problem.summary(x)
    data = _fitted_robot_data(
        robot_path, {**overrides, **dict(zip(keys, (float(v) for v in x), strict=True))}
    )
    sims_after = sims(x)
    alignments = [
        align(t.side, s, event="auto", protocol=t.protocol) for t, s in zip(targets, sims_after, strict=True)
    ]
    failed = f"; {len(problem.failed)} runs could not be aligned (penalised)" if problem.failed else ""
    return FitResult(
        trials=sides,
        names=names,
        keys=keys,
        initial=x0,
        values=x,
        stderr=stderr,
        ci_low=x - tq * stderr,
        ci_high=x + tq * stderr,
        stderr_iid=stderr_iid,
        variance_factor=factor,
        lag1=lag1,
        residual_before=before,
        residual_after=after,
        samples=len(sol.fun),
        sim_runs=sims.runs,
        converged=bool(sol.status > 0),
        message=str(sol.message) + failed,
        robot_source=str(base_robot.source),
        robot_data=data,
        sims_before=sims0,
        sims_after=sims_after,
        alignments=alignments,
    )


def _parameters(params: Sequence[str]) -> tuple[list[str], list[str]]:
    """The parameter names and their robot config keys.

    Examples
    --------
    >>> _parameters([" thrust_scale", "controller.kp", ""])
    (['thrust_scale', 'controller.kp'], ['hydro.thrust_scale', 'controller.kp'])
    """
    names = [n.strip() for n in params if n.strip()]
    if not names:
        raise InputError("expected at least one parameter name, found none", param="params")
    if len(set(names)) != len(names):
        raise InputError(f"expected distinct names, found {names}", param="params")
    return names, [param_key(n) for n in names]


def _start_values(robot: Any, names: list[str], keys: list[str]) -> np.ndarray:
    """The parameters' values in ``robot``: where the fit starts.

    Examples
    --------
    >>> _start_values(load_robot(overrides={"controller.kp": 8.0}), ["kp"], ["controller.kp"])
    array([8.])
    """
    initial = []
    for name, key in zip(names, keys, strict=True):
        try:
            value = _get(robot, key)
        except (AttributeError, KeyError, TypeError):
            raise InputError(
                f"expected a robot config field, found no {key!r} ({name})", param="params"
            ) from None
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"expected a numeric field, found {key!r} = {value!r}", param="params")
        initial.append(float(value))
    return np.array(initial)


def _trial_runs(
    sides: Sequence[Side], *, protocol: Any, case: str | None, seed: int | None
) -> tuple[list[Any], list[int]]:
    """Each trial's protocol (its own, with its case, unless one is given for all) and simulator seed."""
    protocols, seeds = [], []
    for side in sides:
        seeds.append(_trial_seed(side) if seed is None else int(seed))
        proto = protocol
        if proto is None:
            proto = side.protocol
            if not proto:
                raise InputError(
                    "expected the trial metadata to name its protocol, found none",
                    param="protocol",
                    where=side.label,
                )
        if not hasattr(proto, "phases"):
            proto = load_protocol(proto)
            trial_case = case or next(
                (t.meta.extra.get("case") for t in side.trials if t.meta.extra.get("case")), None
            )
            if trial_case:
                proto = proto.with_case(trial_case)
        elif case:
            proto = proto.with_case(case)
        protocols.append(proto)
    return protocols, seeds


class _Simulations:
    """The simulations of every trial at parameter values ``x``, each ``x`` run once (cached).

    ``runs`` counts the simulations made.
    """

    def __init__(
        self,
        simulate: Simulator,
        protocols: list[Any],
        seeds: list[int],
        robot_path: str | Path | None,
        overrides: dict[str, Any],
        keys: list[str],
    ) -> None:
        self.simulate, self.protocols, self.seeds = simulate, protocols, seeds
        self.robot_path, self.overrides, self.keys = robot_path, overrides, keys
        self.runs = 0
        self._cache: dict[tuple[float, ...], list[Side]] = {}

    def __call__(self, x: np.ndarray) -> list[Side]:
        key = tuple(float(v) for v in x)
        if key not in self._cache:
            robot = load_robot(
                self.robot_path, overrides={**self.overrides, **dict(zip(self.keys, key, strict=True))}
            )
            self._cache[key] = [
                self.simulate(p, robot, sd) for p, sd in zip(self.protocols, self.seeds, strict=True)
            ]
            self.runs += len(self.protocols)
        return self._cache[key]


class _Problem:
    """The least-squares problem: the residuals of every trial's simulation at ``x`` on its grid."""

    def __init__(self, targets: list[_Target], sims: _Simulations) -> None:
        self.targets, self.sims = targets, sims
        self.size = sum(len(t) for target in targets for t, _ in target.channels.values())
        self.failed: list[tuple[float, ...]] = []

    def residuals(self, x: np.ndarray) -> np.ndarray:
        """All residuals at ``x``; a run that lost its alignment event gets a flat penalty."""
        sims = self.sims(x)
        try:
            return np.concatenate([_residuals(t, s)[0] for t, s in zip(self.targets, sims, strict=True)])
        except InputError:
            # the run at x lost the event it is aligned by (e.g. never left the water): a penalty, so
            # the optimiser steps back instead of the fit failing
            self.failed.append(tuple(float(v) for v in x))
            return np.full(self.size, FAILED_RESIDUAL)

    def summary(self, x: np.ndarray) -> dict[str, Any]:
        """``rms``, ``cost`` and per-channel RMS (in the channels' units) at ``x``."""
        per = [_residuals(t, s) for t, s in zip(self.targets, self.sims(x), strict=True)]
        r = np.concatenate([p[0] for p in per])
        channels: dict[str, float] = {}
        for name in SCALES:
            vals = [
                p[1][name] ** 2 * len(t.channels[name][0])
                for p, t in zip(per, self.targets, strict=True)
                if name in p[1]
            ]
            counts = [len(t.channels[name][0]) for t in self.targets if name in t.channels]
            if counts:
                channels[name] = float(math.sqrt(sum(vals) / sum(counts)))
        return {"rms": float(np.sqrt(np.mean(r**2))), "cost": float(0.5 * np.sum(r**2)), "channels": channels}


def _solve(problem: _Problem, x0: np.ndarray, *, start: str, max_sim_runs: int) -> Any:
    """:func:`scipy.optimize.least_squares` from ``x0`` (or the best grid point), within the budget."""
    from scipy.optimize import least_squares

    x_start = x0
    if start == "grid":
        x_start = _grid_start(x0, lambda x: float(np.sum(problem.residuals(x) ** 2)))
    lower = np.where(x0 > 0, 0.0, -np.inf)
    x_scale = np.where(x0 != 0, np.abs(x0), 1.0)
    budget = max(0, max_sim_runs - problem.sims.runs) // len(problem.sims.protocols)
    return least_squares(
        problem.residuals,
        x_start,
        jac="2-point",
        diff_step=DIFF_STEP,
        bounds=(lower, np.full_like(x0, np.inf)),
        x_scale=x_scale,
        method="trf",
        max_nfev=max(2, budget // (len(x0) + 1)),
    )


def _uncertainty(
    sol: Any, targets: list[_Target]
) -> tuple[np.ndarray, np.ndarray, float, list[dict[str, float]], float]:
    """Standard errors from the Jacobian: ``(stderr_iid, stderr, variance_factor, lag1, t_quantile)``.

    ``stderr`` is ``stderr_iid`` inflated for the residuals' lag-1 correlation
    (:func:`_residual_correlation`); ``t_quantile`` is Student's t at
    :data:`CI_LEVEL` for the degrees of freedom left after the parameters and
    one x offset per trial.
    """
    from scipy.stats import t as student_t

    r, jac = sol.fun, sol.jac
    m, p = len(r), len(sol.x)
    nuisance = sum("x_mm" in t.channels for t in targets)  # one x origin per trial
    dof = max(m - p - nuisance, 1)
    s2 = float(np.sum(r**2) / dof)
    try:
        cov = s2 * np.linalg.inv(jac.T @ jac)
        stderr_iid = np.sqrt(np.clip(np.diag(cov), 0, None))
    except np.linalg.LinAlgError:
        stderr_iid = np.full(p, np.inf)
    lag1, factor = _residual_correlation(r, targets)
    stderr = stderr_iid * math.sqrt(factor)
    return stderr_iid, stderr, factor, lag1, float(student_t.ppf(0.5 + CI_LEVEL / 2, dof))


def _fitted_robot_data(robot_path: str | Path | None, values: dict[str, Any]) -> dict[str, Any]:
    """The robot config as parsed TOML with the fixed overrides and the fitted values set."""
    data = read_toml(Path(robot_path) if robot_path else DEFAULT_ROBOT)
    for key, value in values.items():
        set_dotted(data, key, value, origin="fit", param=None)
    data.pop("source", None)
    return data


def _residual_correlation(r: np.ndarray, targets: list[_Target]) -> tuple[list[dict[str, float]], float]:
    """Lag-1 autocorrelation of each residual series (trial × channel) and the variance factor.

    The factor is the sample-weighted mean of ``(1 + ρ) / (1 − ρ)`` (ρ clipped to
    [0, 0.995]): the variance inflation of a least-squares estimate with AR(1)
    residuals and smooth sensitivities.
    """
    lag1, weights, total = [], [], 0
    for target in targets:
        row = {}
        for name, (t, _) in target.channels.items():
            block = r[total : total + len(t)]
            total += len(t)
            d = block - block.mean()
            denom = float(np.sum(d * d))
            rho = float(np.sum(d[:-1] * d[1:]) / denom) if denom > 0 and len(d) > 2 else 0.0
            row[name] = rho
            clipped = min(max(rho, 0.0), 0.995)
            weights.append((len(t), (1 + clipped) / (1 - clipped)))
        lag1.append(row)
    n = sum(w[0] for w in weights)
    factor = sum(k * f for k, f in weights) / n if n else 1.0
    return lag1, float(factor)


def _trial_seed(side: Side) -> int:
    """A simulated trial's own seed, else 0."""
    for trial in side.trials:
        value = trial.meta.extra.get("seed")
        if trial.meta.source == "sim" and isinstance(value, int) and not isinstance(value, bool):
            return value
    return 0


def _grid_start(x0: np.ndarray, cost: Callable[[np.ndarray], float]) -> np.ndarray:
    """The best point of the grid x0 * (1 + {-span, 0, +span}) per parameter (x0 itself if p is large)."""
    if len(x0) > GRID_MAX_PARAMS:
        return x0
    steps = np.array([-GRID_SPAN, 0.0, GRID_SPAN])
    axes = [v * (1 + steps) if v != 0 else steps for v in x0]
    best, best_cost = x0, cost(x0)
    for point in itertools.product(*axes):
        x = np.array(point)
        c = cost(x)
        if c < best_cost:
            best, best_cost = x, c
    return best


# ----------------------------------------------------------------------------- output
def toml_dumps(data: dict[str, Any], *, header: str = "") -> str:
    """Serialise parsed TOML (tables of scalars, lists and inline tables) back to TOML text.

    Examples
    --------
    >>> print(toml_dumps({"name": "r", "motor": {"kv": 1.5, "on": True, "lim": {"a": [1, 2]}}}))
    name = "r"
    <BLANKLINE>
    [motor]
    kv = 1.5
    on = true
    lim = { a = [1, 2] }
    <BLANKLINE>
    """
    lines = [f"# {h}" for h in header.splitlines()] if header else []
    scalars = {k: v for k, v in data.items() if not isinstance(v, dict)}
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    lines += [f"{_key(k)} = {_value(v)}" for k, v in scalars.items()]
    for name, table in tables.items():
        lines += ["", f"[{_key(name)}]"]
        lines += [f"{_key(k)} = {_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def _key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise InputError(f"toml: expected a finite number, found {value}")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + " }"
    raise InputError(f"toml: expected a TOML value, found {type(value).__name__}")


def write_fit(result: FitResult, out_dir: str | Path, *, robot_name: str = "robot_fitted.toml") -> list[Path]:
    """Write ``fit.json`` and the fitted robot config into ``out_dir``; returns the paths."""
    out = Path(out_dir)
    fitted = ", ".join(
        f"{n} = {v:.4g} [{lo:.4g}, {hi:.4g}]"
        for n, v, lo, hi in zip(result.names, result.values, result.ci_low, result.ci_high, strict=True)
    )
    header = (
        f"Fitted by `trackkit fit` from {result.robot_source}\n"
        f"to {', '.join(t.label for t in result.trials)}\n"
        f"{fitted} ({CI_LEVEL:.0%} CI); RMS residual {result.residual_before['rms']:.4g} -> "
        f"{result.residual_after['rms']:.4g}"
    )
    robot_path = write_text(out / robot_name, toml_dumps(result.robot_data, header=header))
    result.robot_path = robot_path
    json_path = write_json(out / "fit.json", result.to_dict())
    return [json_path, robot_path]
