"""The Python API: the toolkit's main jobs as plain functions (``import trackkit as tk``).

Thin adapters over the library functions (the CLI calls the same ones), in the
style of trackpy's ``tp.locate``/``tp.link``. Every entry point accepts a
name, a path or a loaded object:

- a robot: ``None`` (the bundled robot), a TOML path, or a loaded :class:`Robot`;
- a protocol: a bundled name (``"leap"``), a TOML path, or a :class:`Protocol`;
- a trial or a recording: a path, a loaded :class:`Trial`, or the name of a
  bundled sample (``"sine_A20_f0.33"``, ``"side_leap"``, ``"measured_leap"``,
  ``"session"``; see ``datasets/``).

``robot`` is always an optional keyword. Each call runs with third-party noise
silenced (:func:`trackkit.quiet.quiet`); the caller's warning filters are
restored afterwards.

Examples
--------
>>> import trackkit as tk
>>> tk.load_robot().body.length_mm
65.0
>>> tk.step_metrics("pitchup_30")["target_deg"]
30.0
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import trackkit as _package
from trackkit.bundled import bundled_path
from trackkit.config import Protocol, Robot
from trackkit.config import load_protocol as _load_protocol
from trackkit.config import load_robot as _load_robot
from trackkit.errors import InputError
from trackkit.quiet import quiet
from trackkit.results import with_definitions
from trackkit.trial import Trial
from trackkit.trial import read_trial as _read_trial
from trackkit.vision.track import TrackResult

if TYPE_CHECKING:
    from trackkit.analysis.leap import SideMetrics
    from trackkit.analysis.sine import SineMetrics
    from trackkit.analysis.step import StepMetrics
    from trackkit.analysis.swim import TopMetrics
    from trackkit.analysis.taps import TapMetrics

#: Bundled sample folders (below ``datasets/``) and the suffixes their names may omit.
SAMPLES = {
    "telemetry": (".csv",),
    "video": (".mp4",),
    "dyno": (".toml", ".csv"),
    "measured_leap": ("",),
}


# ----------------------------------------------------------------------------- resolving inputs
def _sample_names(folder: str) -> list[str]:
    root = bundled_path("datasets", folder)
    suffixes = SAMPLES[folder]
    return sorted(p.stem for p in root.iterdir() if p.suffix in suffixes and not p.stem.endswith("_truth"))


def _path_or_sample(spec: str | Path, folders: Sequence[str], what: str) -> Path:
    """An existing path, else the bundled sample of that name (in ``folders``)."""
    path = Path(spec)
    if path.exists():
        return path
    text = str(spec)
    if "/" not in text and "\\" not in text:
        if text == "measured_leap" and "measured_leap" in folders:
            return bundled_path("datasets", "measured_leap")
        for folder in folders:
            for suffix in SAMPLES[folder]:
                if suffix and (bundled_path("datasets", folder) / f"{text}{suffix}").is_file():
                    return bundled_path("datasets", folder, f"{text}{suffix}")
    names = [n for f in folders for n in (_sample_names(f) if f != "measured_leap" else ["measured_leap"])]
    raise InputError(f"{text}: expected a {what} file or a bundled sample name in {names}, found neither")


def load_robot(robot: str | Path | Robot | None = None, *, overrides: dict[str, Any] | None = None) -> Robot:
    """The robot config: ``None`` (bundled), a TOML path, or a loaded :class:`Robot` (returned as is).

    Examples
    --------
    >>> load_robot(overrides={"controller.kp": 8.0}).controller.kp
    8.0
    """
    if isinstance(robot, Robot):
        if overrides:
            raise InputError(
                f"robot {robot.name!r}: expected a robot file or None to apply overrides "
                f"{sorted(overrides)}, found a loaded Robot (load it with these overrides instead)"
            )
        return robot
    return _load_robot(robot, overrides=overrides)


def load_protocol(
    protocol: str | Path | Protocol,
    *,
    case: str | None = None,
    overrides: dict[str, Any] | None = None,
) -> Protocol:
    """A protocol: a bundled name, a TOML path, or a loaded :class:`Protocol`; optionally one case.

    Examples
    --------
    >>> load_protocol("pitch_up", case="up60").find_phase("PITCH_UP").pitch_target_deg
    60.0
    """
    if isinstance(protocol, Protocol):
        if overrides:
            raise InputError(
                f"protocol {protocol.name!r}: expected a name or a file to apply overrides "
                f"{sorted(overrides)}, found a loaded Protocol"
            )
        return protocol.with_case(case) if case else protocol
    from sim2d.sweep import case_overrides

    keys = case_overrides(_load_protocol(protocol), case) if case else {}
    keys.update(overrides or {})
    return _load_protocol(protocol, overrides=keys or None)


def read_trial(trial: str | Path | Trial) -> Trial:
    """A trial file (CSV or Parquet with its sidecar), or a loaded :class:`Trial` (returned as is).

    A bundled sample name reads the sample's track (``"measured_leap"``).

    Examples
    --------
    >>> read_trial("measured_leap").meta.protocol
    'leap'
    """
    if isinstance(trial, Trial):
        return trial
    path = _path_or_sample(trial, ("measured_leap",), "trial")
    return _read_trial(path / "track.csv" if path.is_dir() else path)


def read_telemetry(log: str | Path | Trial, *, robot: str | Path | Robot | None = None) -> Trial:
    """A 14-field telemetry log (path or bundled name) as a Trial; a Trial is returned as is.

    Examples
    --------
    >>> read_telemetry("taps_controlled").meta.source
    'telemetry'
    """
    if isinstance(log, Trial):
        return log
    from trackkit.io.telemetry import read_telemetry as _read_telemetry

    with quiet():
        return _read_telemetry(_path_or_sample(log, ("telemetry",), "telemetry log"), load_robot(robot))


def _protocol_or_none(protocol: str | Path | Protocol | None) -> Protocol | None:
    return None if protocol is None else load_protocol(protocol)


# ----------------------------------------------------------------------------- analyses
def sine_metrics(
    log: str | Path | Trial,
    *,
    freq_hz: float | None = None,
    protocol: str | Path | Protocol | None = None,
    robot: str | Path | Robot | None = None,
) -> SineMetrics:
    """Sinusoidal pitch tracking of a telemetry log (:func:`trackkit.analysis.sine.sine_metrics`).

    Examples
    --------
    >>> round(sine_metrics("sine_A20_f0.33")["freq_hz"], 2)
    0.33
    """
    from trackkit.analysis.sine import sine_metrics as _sine_metrics

    trial = read_telemetry(log, robot=robot)
    with quiet():
        return _sine_metrics(trial, freq_hz=freq_hz, protocol=_protocol_or_none(protocol))


def tap_metrics(
    log: str | Path | Trial,
    *,
    baseline: str | Path | Trial | None = None,
    band_deg: float = 1.0,
    protocol: str | Path | Protocol | None = None,
    robot: str | Path | Robot | None = None,
) -> TapMetrics:
    """Tap rejection of a telemetry log, against an uncontrolled ``baseline`` if given.

    See :func:`trackkit.analysis.taps.tap_metrics`.
    """
    from trackkit.analysis.taps import tap_metrics as _tap_metrics

    trial = read_telemetry(log, robot=robot)
    base = read_telemetry(baseline, robot=robot) if baseline is not None else None
    with quiet():
        return _tap_metrics(trial, baseline=base, band_deg=band_deg, protocol=_protocol_or_none(protocol))


def step_metrics(log: str | Path | Trial, *, robot: str | Path | Robot | None = None) -> StepMetrics:
    """Pitch-up step response of a telemetry log (:func:`trackkit.analysis.step.step_metrics`)."""
    from trackkit.analysis.step import step_metrics as _step_metrics

    trial = read_telemetry(log, robot=robot)
    with quiet():
        return _step_metrics(trial)


def analyse_dyno(session: Any, *, robot: str | Path | Robot | None = None) -> Any:
    """A bollard dynamometer session: a session TOML, a loaded Session, or a bundled name (``"session"``).

    Returns :class:`trackkit.dyno.SessionResult` (``to_dict()`` is the JSON of ``trackkit dyno``).
    """
    from trackkit import dyno

    rob = load_robot(robot)
    with quiet():
        if isinstance(session, dyno.Session):
            return dyno.analyse(session, robot=rob)
        path = _path_or_sample(session, ("dyno",), "dyno session")
        if path.suffix.lower() != ".toml":
            raise InputError(
                f"{path}: expected a dyno session TOML (a single log needs its calibration and "
                "propeller: trackkit.dyno.analyse_file), found a log"
            )
        return dyno.analyse_session(path, robot=rob)


def bseries(
    *,
    blades: int,
    diameter_mm: float,
    pitch_ratio: float = 0.6,
    area_ratio: float = 0.40,
    reynolds_correction: bool = False,
    robot: str | Path | Robot | None = None,
) -> Any:
    """The bollard (J = 0) operating point of a Wageningen B-series propeller on the robot's motor.

    Returns :class:`trackkit.propeller.OperatingPoint` (``to_dict()`` is the JSON of
    ``trackkit bseries``).

    Examples
    --------
    >>> round(bseries(blades=2, diameter_mm=20).rpm) > 0
    True
    """
    from trackkit.config import Propeller
    from trackkit.propeller import bollard_point

    motor = load_robot(robot).motor
    with quiet():
        prop = Propeller(blades, diameter_mm, pitch_ratio, area_ratio)
        return bollard_point(prop, motor, reynolds_correction=reynolds_correction)


# ----------------------------------------------------------------------------- simulation, comparison, fit
@dataclasses.dataclass(frozen=True)
class SimResult:
    """One simulated run, as trials.

    Attributes
    ----------
    track : Trial
        The side-view track (``source="sim"``).
    telemetry : Trial
        The simulated 14-field log, decoded like a real one (``source="telemetry"``).
    metrics : SideMetrics or TopMetrics
        The track's side metrics (``leap_height_bl``, ...; a top-view protocol: swim metrics),
        read like a dict; the definitions are ``metrics.definitions``.
    events : dict
        Event times, phases, timeouts (see :class:`sim2d.runner.SimResult`).
    run : sim2d.runner.SimResult
        Everything the simulator produced (raw telemetry frame, truth figures, configs).
    """

    track: Trial
    telemetry: Trial
    metrics: SideMetrics | TopMetrics | None
    events: dict[str, Any]
    run: Any

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``trackkit sim --json``: protocol, metrics, events, truth."""
        return {
            "protocol": self.run.protocol.name,
            "metrics": with_definitions(self.metrics) if self.metrics is not None else {},
            "events": self.events,
            "truth": self.run.truth,
        }


def simulate(
    protocol: str | Path | Protocol,
    *,
    case: str | None = None,
    seed: int = 0,
    set: dict[str, Any] | None = None,  # noqa: A002 - the CLI's --set, by name
    robot: str | Path | Robot | None = None,
) -> SimResult:
    """Simulate a protocol on the robot (sim2d, firmware in the loop), like ``trackkit sim``.

    Parameters
    ----------
    protocol : str, path or Protocol
        ``"leap"``, a TOML file, or a loaded protocol.
    case : str, optional
        A named case of the protocol.
    seed : int
        IMU noise and bias seed; the same seed gives the same run.
    set : dict, optional
        Dotted overrides as ``--set``: ``phase.``/``initial.``/``protocol.`` keys go
        to the protocol, the others to the robot (``{"hydro.drag_scale": 1.2}``).
    robot : str, path or Robot, optional
        Default: the bundled robot.

    Examples
    --------
    >>> res = simulate("taps", case="controlled")
    >>> res.track.meta.source, res.telemetry.meta.source
    ('sim', 'telemetry')
    """
    from sim2d.runner import simulate as _simulate
    from sim2d.sweep import split_overrides
    from trackkit.io.telemetry import telemetry_trial

    robot_sets, protocol_sets = split_overrides(set or {})
    rob = load_robot(robot, overrides=robot_sets or None)
    proto = load_protocol(protocol, case=case, overrides=protocol_sets or None)
    with quiet():
        run = _simulate(proto, rob, seed=seed)
        telemetry = telemetry_trial(run.telemetry, rob, origin=f"sim {proto.name} seed {seed}")
    return SimResult(track=run.track, telemetry=telemetry, metrics=run.metrics, events=run.events, run=run)


def _side(item: Any, robot: Robot) -> Any:
    from trackkit.analysis.compare import Side, load_side

    if isinstance(item, SimResult):
        return load_side([item.track, item.telemetry], robot=robot, sync=False)
    if isinstance(item, TrackResult):
        return load_side(item.trial, robot=robot)
    if isinstance(item, (Trial, Side, list)):
        return load_side(item, robot=robot)
    path = Path(item)
    if not path.exists() and "+" not in str(item):
        path = _path_or_sample(item, ("measured_leap", "telemetry"), "trial")
    return load_side(path if path.exists() else item, robot=robot)


def compare(a: Any, b: Any, *, event: str = "auto", robot: str | Path | Robot | None = None) -> Any:
    """Two trials side by side, B aligned onto A by a physical event (``trackkit compare``).

    ``a`` and ``b`` are paths, Trials, :class:`SimResult`/:class:`TrackResult` objects or
    bundled sample names. Returns :class:`trackkit.analysis.compare.Comparison`.
    """
    from trackkit.analysis.compare import compare as _compare

    rob = load_robot(robot)
    with quiet():
        return _compare(_side(a, rob), _side(b, rob), event=event, robot=rob)


def fit(
    measured: Any,
    *,
    params: Sequence[str] | None = None,
    seed: int | None = None,
    robot: str | Path | None = None,
    **options: Any,
) -> Any:
    """Fit simulator parameters to measured trials (``trackkit fit``).

    ``measured`` is one trial or a list (paths, Trials, bundled names). ``robot`` is
    the starting robot file (default: bundled); the fitted config is written from it,
    so a loaded :class:`Robot` is refused. ``options`` go to
    :func:`trackkit.fitting.fit_trials`. Returns :class:`trackkit.fitting.FitResult`.
    """
    from trackkit.fitting import DEFAULT_PARAMS, fit_trials

    if isinstance(robot, Robot):
        raise InputError(
            f"robot {robot.name!r}: expected a robot TOML path or None for fit (the fitted config is "
            "written from the file), found a loaded Robot"
        )
    rob = load_robot(robot)
    items = measured if isinstance(measured, (list, tuple)) else [measured]
    sides = [_side(m, rob) for m in items]
    with quiet():
        return fit_trials(sides, params or DEFAULT_PARAMS, robot_path=robot, seed=seed, **options)


# ----------------------------------------------------------------------------- video
def track(
    video: str | Path,
    *,
    view: str = "side",
    target: str = "robot",
    px_per_mm: float | None = None,
    robot: str | Path | Robot | None = None,
    **options: Any,
) -> TrackResult:
    """Track the robot (or a compact blob) in one video, like ``trackkit track``.

    Parameters
    ----------
    video : path or str
        A video file or a bundled sample name (``"side_leap"``, ``"top_turn"``).
    view : {"side", "top"}
    target : {"robot", "blob"}
    px_per_mm : float, optional
        Image scale (else ``calib=`` a calibration file; else pixel units).
    robot : str, path or Robot, optional
        The robot whose silhouette is tracked (default: the bundled robot).
    **options
        Other :class:`trackkit.vision.track.TrackOptions` fields (``waterline``,
        ``polarity``, ``roi``, ``fps``, ``start``, ``end``, ...).

    Returns
    -------
    TrackResult
        ``.trial``, ``.metrics`` and ``.quality``.
    """
    from trackkit.vision.track import TrackOptions, track_video

    path = _path_or_sample(video, ("video",), "video")
    try:
        opts = TrackOptions(view=view, target=target, px_per_mm=px_per_mm, **options)
    except TypeError as exc:
        raise InputError(f"track: expected TrackOptions fields, found {exc}") from None
    with quiet():
        return track_video(path, opts, load_robot(robot))


__all__ = [name for name in _package.__all__ if name != "__version__"]  # the list lives once, there
