"""Many jobs from one manifest, one results table; local process pool or a Dask cluster.

A manifest is a TOML file::

    out = "batch-out"              # job folders and the table (relative to the manifest)
    [defaults]                     # merged into every job that accepts the key
    robot = "my_robot.toml"

    [[job]]
    name = "leap"                  # optional, default "<kind>-<n>"
    # kind: sim, compare, fit, track, sine, taps, step, dyno (see KINDS for each one's keys)
    kind = "sim"
    protocol = "leap"
    set = { "hydro.thrust_scale" = 1.1 }
    sweep = { "hydro.drag_scale" = [0.9, 1.0, 1.1] }   # one job per value (cartesian product)

Every kind is one entry of :data:`KINDS` (:class:`JobKind`): its runner (a library
call that writes its files into the job's folder and returns a flat dict of
results), its required and optional parameters, and which parameters name input
files. Paths are relative to the manifest.

Resuming: each job has a content hash (SHA-256 of its kind, the trackkit
version, its parameters and the *bytes* of every input file, bundled protocol
and robot config it names). A
job whose folder holds a successful ``result.json`` with the same hash is not run
again (status ``cached``); change an input file or a parameter and it reruns.

A cached result is trusted only while the files the job wrote are still there
with the same content: ``result.json`` lists each output file's SHA-256, and a
deleted or changed output makes the job run again.

Results: ``<out>/results.csv`` and ``<out>/results.json``, one row per job in
manifest order: ``job``, ``kind``, ``status`` (``ran``, ``cached``, ``failed`` or
``cancelled``), ``hash`` (first 12 hex digits), ``error``, the sweep values, then
the job's results (nested keys joined with dots). A failed job does not stop the
others and is retried next time. The table is always written, also when the run
is interrupted (the jobs not finished are ``cancelled``).

Execution: locally every job runs in a child process of its own, ``workers`` at a
time (default the CPU count), so a job that raises, or that aborts or crashes
its process, is a ``failed`` row naming the error while the other jobs go on.
Ctrl-C or SIGTERM stops the running jobs and cancels the queued ones; a child
never outlives the batch (:mod:`trackkit.procs`). With ``scheduler`` the jobs run
on a Dask distributed cluster (an address ``tcp://HOST:PORT`` or a
``distributed.Client``); the manifest, its inputs and ``out`` must then be on a
filesystem the workers share.

Job names become folder names with only letters, digits and ``_.=-`` (a name
that would start with a dot, such as ``..``, gets a leading ``_``), so no job
writes outside ``<out>/jobs``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import re
import signal
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from trackkit import __version__
from trackkit.atomic import atomic_path, write_json
from trackkit.config import DEFAULT_ROBOT, load_protocol, load_robot, protocol_path
from trackkit.errors import InputError, Interrupted
from trackkit.procs import run_isolated
from trackkit.results import with_definitions
from trackkit.schema import read_toml

STATUSES = ("ran", "cached", "failed", "cancelled")


# ----------------------------------------------------------------------------- job kinds
@dataclass(frozen=True)
class JobKind:
    """How to run one kind of job.

    Attributes
    ----------
    run : callable
        ``run(params, job_dir) -> dict`` of results; may write files into ``job_dir``.
    required : tuple of str
        Parameters a job must give.
    optional : dict
        Other accepted parameters and their defaults.
    files : tuple of str
        Parameters naming input files or folders (a string or a list of strings);
        they are resolved against the manifest's folder and hashed by content.
    doc : str
        One line for ``trackkit batch --help`` and the docs.
    reads : callable, optional
        ``reads(params) -> list of paths``: further files the job reads (e.g. the
        logs a dynamometer session names), hashed by content too.
    """

    run: Callable[[dict[str, Any], Path], dict[str, Any]]
    required: tuple[str, ...]
    optional: dict[str, Any]
    files: tuple[str, ...]
    doc: str
    reads: Callable[[dict[str, Any]], list[Path]] | None = None

    @property
    def accepted(self) -> set[str]:
        return set(self.required) | set(self.optional)


def split_overrides(values: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split ``--set`` style keys into (robot, protocol) overrides.

    Keys starting with ``phase.``, ``initial.`` or ``protocol.`` go to the protocol
    (``protocol.`` is stripped), all others to the robot.

    Examples
    --------
    >>> split_overrides({"hydro.thrust_scale": 1.1, "phase.BURST.base_duty_pct": 80})
    ({'hydro.thrust_scale': 1.1}, {'phase.BURST.base_duty_pct': 80})
    """
    robot, protocol = {}, {}
    for key, value in values.items():
        head = key.split(".", 1)[0]
        if head in ("phase", "initial"):
            protocol[key] = value
        elif head == "protocol":
            protocol[key.split(".", 1)[1]] = value
        else:
            robot[key] = value
    return robot, protocol


def _load_configs(params: dict[str, Any]):
    robot_sets, protocol_sets = split_overrides(params.get("set") or {})
    robot = load_robot(params.get("robot"), overrides=robot_sets)
    protocol = load_protocol(params["protocol"], overrides=protocol_sets)
    if params.get("case"):
        protocol = protocol.with_case(params["case"])
        if protocol_sets:
            protocol = load_protocol(protocol.source, overrides=protocol_sets)
    return robot, protocol


def _run_sim(params: dict[str, Any], job_dir: Path) -> dict[str, Any]:
    import sim2d

    robot, protocol = _load_configs(params)
    result = sim2d.simulate(protocol, robot, seed=int(params.get("seed", 0)))
    sim2d.write_outputs(result, job_dir, render=bool(params.get("render", False)))
    return result.metrics.to_dict() if result.metrics is not None else {}


def _run_compare(params: dict[str, Any], job_dir: Path) -> dict[str, Any]:
    from trackkit.analysis.compare import compare
    from trackkit.report.compare import write_comparison

    result = compare(params["a"], params["b"], event=params.get("align", "auto"))
    write_comparison(result, job_dir)
    data = result.to_dict()
    return {
        "metrics": {k: {"a": v["a"], "b": v["b"], "pct": v["pct"]} for k, v in data["metrics"].items()},
        "rmse": {k: data["rmse"][k] for k in ("z_of_x_mm", "pitch_deg", "speed_m_s")},
        "offset_s": data["alignment"]["offset_s"],
    }


def _run_fit(params: dict[str, Any], job_dir: Path) -> dict[str, Any]:
    from trackkit.fitting import fit_trials, write_fit

    robot_sets, _ = split_overrides(params.get("set") or {})
    names = params.get("params") or ["added_mass_scale", "thrust_scale", "drag_scale"]
    names = [n.strip() for n in names.split(",")] if isinstance(names, str) else list(names)
    measured = params["measured"]
    result = fit_trials(
        [measured] if isinstance(measured, str) else list(measured),
        names,
        robot_path=params.get("robot"),
        overrides=robot_sets,
        seed=params.get("seed"),
        case=params.get("case"),
        protocol=params.get("protocol"),
        start=params.get("start", "grid"),
    )
    write_fit(result, job_dir)
    return result.table_row()


def _telemetry(params: dict[str, Any]):
    from trackkit.io.telemetry import read_telemetry

    robot = load_robot(params.get("robot"))
    protocol = load_protocol(params["protocol"]) if params.get("protocol") else None
    return read_telemetry(params["input"], robot=robot), protocol, robot


def _run_sine(params: dict[str, Any], job_dir: Path) -> dict[str, Any]:
    from trackkit.analysis.sine import sine_metrics

    trial, protocol, _ = _telemetry(params)
    result = sine_metrics(trial, freq_hz=params.get("freq_hz"), protocol=protocol)
    write_json(job_dir / "sine.json", with_definitions(result))
    return result.to_dict()


def _run_taps(params: dict[str, Any], job_dir: Path) -> dict[str, Any]:
    from trackkit.analysis.taps import tap_metrics
    from trackkit.io.telemetry import read_telemetry

    trial, protocol, robot = _telemetry(params)
    baseline = read_telemetry(params["baseline"], robot=robot) if params.get("baseline") else None
    result = tap_metrics(trial, baseline=baseline, band_deg=float(params["band_deg"]), protocol=protocol)
    write_json(job_dir / "taps.json", with_definitions(result))
    keep = ("tap_times_s", "max_excursion_deg", "recovery_s", "band_deg", "reduction_factor")
    return {k: result[k] for k in keep if k in result}


def _run_step(params: dict[str, Any], job_dir: Path) -> dict[str, Any]:
    from trackkit.analysis.step import step_metrics

    trial, _, _ = _telemetry(params)
    result = step_metrics(trial)
    write_json(job_dir / "step.json", with_definitions(result))
    return result.to_dict()


def _run_dyno(params: dict[str, Any], job_dir: Path) -> dict[str, Any]:
    from trackkit.dyno import analyse_session

    result = analyse_session(params["session"], robot=load_robot(params.get("robot")))
    data = result.to_dict()
    write_json(job_dir / "dyno.json", data)
    keep = ("thrust_gf", "thrust_gf_sd", "current_a", "power_w", "model_thrust_gf")
    return {"runs": {Path(run["file"]).stem: {k: run.get(k) for k in keep} for run in data["runs"]}}


def _dyno_reads(params: dict[str, Any]) -> list[Path]:
    folder = Path(params["session"]).parent  # the session's logs (and calibration) live beside it
    return sorted(p for p in folder.iterdir() if p.is_file())


def _run_track(params: dict[str, Any], job_dir: Path) -> dict[str, Any]:
    from trackkit.analysis.kinematics import Smoother
    from trackkit.report.track import write_outputs
    from trackkit.vision.track import TrackOptions, parse_roi, track_video

    waterline = params["waterline"]  # "auto", "none" or an image row (px)
    options = TrackOptions(
        view=params["view"],
        target=params["target"],
        px_per_mm=params.get("px_per_mm"),
        calib=Path(params["calib"]) if params.get("calib") else None,
        waterline=float(waterline) if isinstance(waterline, int | float) else waterline,
        polarity=params["polarity"],
        roi=parse_roi(params.get("roi")),
        fps=params.get("fps"),
        start=int(params["start"]),
        end=params.get("end"),
        smoother=Smoother(window=int(params["smooth"])) if params.get("smooth") else None,
    )
    robot = load_robot(params.get("robot"))
    result = track_video(params["input"], options, robot)
    write_outputs(result, job_dir, robot=robot)  # the same files as `trackkit track --out`
    metrics = {k: v for k, v in result.metrics.items() if k != "definitions"}  # the tracker's dict
    return {**metrics, "tracked_frames": result.info.frames_tracked}


_TELEMETRY_OPTS = {"robot": None, "protocol": None}

#: Every job kind, by name. Adding a kind is one entry here.
KINDS: dict[str, JobKind] = {
    "sim": JobKind(
        _run_sim,
        required=("protocol",),
        optional={"robot": None, "case": None, "set": {}, "seed": 0, "render": False},
        files=("robot",),
        doc="simulate a protocol (sim2d.simulate); results: the leap metrics",
    ),
    "compare": JobKind(
        _run_compare,
        required=("a", "b"),
        optional={"align": "auto"},
        files=("a", "b"),
        doc="compare two trials (trackkit.analysis.compare); results: metrics a/b/pct, rmse, offset",
    ),
    "fit": JobKind(
        _run_fit,
        required=("measured",),
        optional={
            "params": None,
            "robot": None,
            "set": {},
            "seed": None,
            "case": None,
            "protocol": None,
            "start": "grid",
        },
        files=("measured", "robot"),
        doc="fit simulator parameters to measured trials (trackkit.fitting); results: values, CIs, residuals",
    ),
    "track": JobKind(
        _run_track,
        required=("input",),
        optional={
            "view": "side",
            "target": "robot",
            "px_per_mm": None,
            "calib": None,
            "waterline": "auto",
            "polarity": "auto",
            "roi": None,
            "fps": None,
            "start": 0,
            "end": None,
            "smooth": None,
            "robot": None,
        },
        files=("input", "calib", "robot"),
        doc="track a video (trackkit.vision.track.track_video, files as trackkit track); results: metrics",
    ),
    "sine": JobKind(
        _run_sine,
        required=("input",),
        optional={"freq_hz": None, **_TELEMETRY_OPTS},
        files=("input", "robot"),
        doc="sinusoidal tracking of a telemetry log (trackkit.analysis.sine); results: the sine keys",
    ),
    "taps": JobKind(
        _run_taps,
        required=("input",),
        optional={"baseline": None, "band_deg": 1.0, **_TELEMETRY_OPTS},
        files=("input", "baseline", "robot"),
        doc="tap rejection of a telemetry log (trackkit.analysis.taps); results: the taps keys",
    ),
    "step": JobKind(
        _run_step,
        required=("input",),
        optional={**_TELEMETRY_OPTS},
        files=("input", "robot"),
        doc="pitch-up step of a telemetry log (trackkit.analysis.step); results: the step keys",
    ),
    "dyno": JobKind(
        _run_dyno,
        required=("session",),
        optional={"robot": None},
        files=("session", "robot"),
        doc="dynamometer session (trackkit.dyno); results: per-run thrust, current, power, model",
        reads=_dyno_reads,
    ),
}


# ----------------------------------------------------------------------------- plan
def safe_folder_name(name: str) -> str:
    """A job name as a folder name that stays inside its parent.

    Examples
    --------
    >>> safe_folder_name("leap[hydro.drag_scale=1.1]")
    'leap_hydro.drag_scale=1.1_'
    >>> safe_folder_name(".."), safe_folder_name("a/../../b"), safe_folder_name("")
    ('_..', 'a_.._.._b', '_')
    """
    safe = re.sub(r"[^A-Za-z0-9_.=-]+", "_", name)
    return "_" + safe if not safe or safe.startswith(".") else safe


@dataclass(frozen=True)
class Job:
    """One resolved job: ``params`` hold absolute paths; ``sweep`` the swept values."""

    name: str
    kind: str
    params: dict[str, Any]
    sweep: dict[str, Any] = field(default_factory=dict)
    hash: str = ""

    @property
    def folder(self) -> str:
        """The job's folder name under ``<out>/jobs``."""
        return safe_folder_name(self.name)


@dataclass(frozen=True)
class Plan:
    """A parsed manifest: its jobs and the output folder."""

    manifest: Path
    out_dir: Path
    jobs: list[Job]
    workers: int | None = None


def _file_hash(path: Path) -> str:
    digest = hashlib.sha256()
    if path.is_dir():
        for sub in sorted(p for p in path.rglob("*") if p.is_file()):
            digest.update(str(sub.relative_to(path)).encode())
            digest.update(_file_hash(sub).encode())
        return digest.hexdigest()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _resolve(value: Any, base: Path, origin: str) -> Any:
    if isinstance(value, list):
        return [_resolve(v, base, origin) for v in value]
    if not isinstance(value, str):
        raise InputError(f"{origin}: expected a file path (string), found {value!r}")
    path = Path(value) if Path(value).is_absolute() else base / value
    if not path.exists() and "+" in value:  # files of one trial joined with '+' (as compare takes them)
        return "+".join(_resolve(part, base, origin) for part in value.split("+") if part)
    if not path.exists():
        raise InputError(f"{origin}: expected an input file, found nothing at {path}")
    return str(path)


def _joined(path: str) -> list[str]:
    """The files of a ``a+b`` joined side (one path when it names an existing file)."""
    return [path] if Path(path).exists() or "+" not in path else [p for p in path.split("+") if p]


def job_hash(kind: str, params: dict[str, Any], files: tuple[str, ...], reads: Sequence[Path] = ()) -> str:
    """SHA-256 of a job's kind, parameters and the contents of its input files.

    File parameters enter by content, not by path; a bundled protocol name enters
    by the content of its file; the robot config by the content of the file used
    (the bundled one when none is given); ``reads`` (files the job reads besides
    its parameters) by content.
    """
    key: dict[str, Any] = {"kind": kind, "version": __version__, "params": {}}
    for name, value in sorted(params.items()):
        if name in files and value is not None:
            paths = value if isinstance(value, list) else [value]
            paths = [part for p in paths for part in _joined(p)]
            key["params"][name] = [_file_hash(Path(p)) for p in paths]
        else:
            key["params"][name] = value
    if "robot" in params and params["robot"] is None:
        key["params"]["robot"] = [_file_hash(DEFAULT_ROBOT)]
    if isinstance(params.get("protocol"), str):
        key["protocol_file"] = _file_hash(protocol_path(params["protocol"]))
    if reads:
        key["reads"] = [_file_hash(Path(p)) for p in reads]
    text = json.dumps(key, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def plan_batch(manifest: str | Path, *, out_dir: str | Path | None = None) -> Plan:
    """Parse and validate a manifest into jobs with their content hashes.

    Raises
    ------
    InputError
        On an unknown kind or key, a missing required parameter, a missing
        input file, a bad sweep or duplicate job names — before anything runs.
    """
    manifest = Path(manifest)
    data = read_toml(manifest)
    origin = str(manifest)
    base = manifest.resolve().parent
    unknown = sorted(set(data) - {"out", "workers", "defaults", "job"})
    if unknown:
        raise InputError(f"{origin}: expected keys out, workers, defaults, [[job]], found unknown {unknown}")
    raw_jobs = data.get("job")
    if not isinstance(raw_jobs, list) or not raw_jobs:
        raise InputError(f"{origin}: expected at least one [[job]] table, found none")
    defaults = data.get("defaults", {})
    all_keys = set().union(*(k.accepted for k in KINDS.values()))
    bad = sorted(set(defaults) - all_keys)
    if bad:
        raise InputError(f"{origin}: [defaults]: expected keys among {sorted(all_keys)}, found unknown {bad}")
    workers = data.get("workers")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise InputError(f"{origin}: expected workers to be a positive integer, found {workers!r}")
    out = Path(out_dir) if out_dir is not None else base / data.get("out", f"{manifest.stem}-out")
    jobs: list[Job] = []
    for i, raw in enumerate(raw_jobs, start=1):
        where = f"{origin}: job {i}"
        if not isinstance(raw, dict):
            raise InputError(f"{where}: expected a table, found {raw!r}")
        kind_name = raw.get("kind")
        if kind_name not in KINDS:
            raise InputError(f"{where}: expected kind in {sorted(KINDS)}, found {kind_name!r}")
        kind = KINDS[kind_name]
        name = str(raw.get("name", f"{kind_name}-{i}"))
        where = f"{origin}: job {name!r}"
        extra = sorted(set(raw) - kind.accepted - {"kind", "name", "sweep"})
        if extra:
            raise InputError(f"{where}: expected keys among {sorted(kind.accepted)}, found unknown {extra}")
        params = dict(kind.optional)
        params.update({k: v for k, v in defaults.items() if k in kind.accepted})
        params.update({k: v for k, v in raw.items() if k not in ("kind", "name", "sweep")})
        missing = [k for k in kind.required if params.get(k) is None]
        if missing:
            raise InputError(f"{where}: expected {missing}, found them missing")
        for fname in kind.files:
            if params.get(fname) is not None:
                params[fname] = _resolve(params[fname], base, f"{where}: {fname}")
        if isinstance(params.get("protocol"), str):
            candidate = base / params["protocol"]
            params["protocol"] = str(candidate) if candidate.is_file() else params["protocol"]
            protocol_path(params["protocol"])  # a bundled name or a file, else a clear error
        sweep = raw.get("sweep", {})
        if not isinstance(sweep, dict) or any(not isinstance(v, list) or not v for v in sweep.values()):
            raise InputError(f"{where}: expected sweep = {{ KEY = [values, ...] }}, found {sweep!r}")
        if sweep and "set" not in kind.accepted:
            raise InputError(f"{where}: expected no sweep for kind {kind_name!r} (it takes no 'set')")
        keys = list(sweep)
        for values in itertools.product(*(sweep[k] for k in keys)) if keys else [()]:
            point = dict(zip(keys, values, strict=True))
            job_params = dict(params)
            if point:
                job_params["set"] = {**(params.get("set") or {}), **point}
            label = name + "".join(f"[{k}={v}]" for k, v in point.items())
            reads = kind.reads(job_params) if kind.reads else []
            digest = job_hash(kind_name, job_params, kind.files, reads)
            jobs.append(Job(label, kind_name, job_params, point, digest))
    names = [j.name for j in jobs]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise InputError(f"{origin}: expected unique job names, found duplicates {dupes}")
    folders = [j.folder for j in jobs]
    if len(set(folders)) != len(folders):
        raise InputError(f"{origin}: expected job names that differ in letters and digits, found {names}")
    return Plan(manifest, out, jobs, workers)


# ----------------------------------------------------------------------------- run
def execute_job(job: Job, job_dir: str | Path) -> dict[str, Any]:
    """Run one job in this process; never raises for a failing job.

    Returns
    -------
    dict
        ``{"name", "kind", "hash", "status": "ran" | "failed", "error", "results"}``.
    """
    job_dir = Path(job_dir)
    job_dir.mkdir(parents=True, exist_ok=True)
    record: dict[str, Any] = {"name": job.name, "kind": job.kind, "hash": job.hash, "error": None}
    try:
        results = KINDS[job.kind].run(dict(job.params), job_dir)
        record.update(status="ran", results=results)
    except InputError as exc:
        record.update(status="failed", error=str(exc), results={})
    except Exception as exc:  # a job's internal error must not stop the batch
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        record.update(status="failed", error=f"internal error: {type(exc).__name__}: {first}", results={})
    return record


def output_hashes(job_dir: Path) -> dict[str, str]:
    """SHA-256 of every file a job wrote into its folder (``result.json`` aside), by relative path."""
    if not job_dir.is_dir():
        return {}
    files = sorted(p for p in job_dir.rglob("*") if p.is_file() and p.name != "result.json")
    return {str(p.relative_to(job_dir)): _file_hash(p) for p in files}


def _cached(job: Job, job_dir: Path) -> dict[str, Any] | None:
    path = job_dir / "result.json"
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    if record.get("hash") != job.hash or record.get("status") != "ran":
        return None
    outputs = record.get("outputs")
    if not isinstance(outputs, dict) or output_hashes(job_dir) != outputs:
        return None  # an output was deleted, changed or added by hand: run it again
    return {**record, "status": "cached"}


def iter_batch(
    plan: Plan, *, workers: int | None = None, scheduler: Any = None
) -> Iterator[tuple[Job, dict[str, Any]]]:
    """Run the plan's jobs that are not cached; yield ``(job, record)`` as each finishes.

    Cached jobs are yielded first. Each finished job's record, with the hashes of
    the files it wrote, is saved as ``<out>/jobs/<job>/result.json`` (the resume
    cache). On Ctrl-C or SIGTERM the running jobs are stopped and the exception
    propagates (the records yielded so far are complete).
    """
    jobs_dir = plan.out_dir / "jobs"
    pending: list[Job] = []
    for job in plan.jobs:
        record = _cached(job, jobs_dir / job.folder)
        if record is not None:
            yield job, record
        else:
            pending.append(job)
    if not pending:
        return
    by_name = {j.name: j for j in pending}

    def finish(record: dict[str, Any]) -> tuple[Job, dict[str, Any]]:
        job = by_name[record["name"]]
        job_dir = jobs_dir / job.folder
        record = {**record, "outputs": output_hashes(job_dir)}
        write_json(job_dir / "result.json", record)
        return job, record

    dirs = [str(jobs_dir / j.folder) for j in pending]
    if scheduler is not None:
        yield from (finish(r) for r in _run_dask(pending, dirs, scheduler))
        return
    n = workers or plan.workers or os.cpu_count() or 1
    yield from (finish(r) for r in _run_isolated(pending, dirs, n))


def _execute(item: tuple[Job, str]) -> dict[str, Any]:
    return execute_job(*item)


def _run_isolated(jobs: list[Job], dirs: list[str], workers: int) -> Iterator[dict[str, Any]]:
    """Run each job in a child process of its own (:func:`trackkit.procs.run_isolated`); yield records.

    A job whose process dies without a record (an abort, a segfault) gives a
    ``failed`` record saying how it ended.
    """
    for index, ok, value in run_isolated(_execute, list(zip(jobs, dirs, strict=True)), workers):
        if ok:
            yield value
        else:
            job = jobs[index]
            error = (
                f"the job's process died ({value[1]})" if value[0] == "died" else f"{value[0]}: {value[1]}"
            )
            yield {
                "name": job.name,
                "kind": job.kind,
                "hash": job.hash,
                "status": "failed",
                "error": error,
                "results": {},
            }


def _run_dask(jobs: list[Job], dirs: list[str], scheduler: Any) -> Iterator[dict[str, Any]]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError(
            "expected dask.distributed to be installed, found it missing "
            "(pip install 'trackkit[distributed]')",
            param="scheduler",
        ) from None
    own = isinstance(scheduler, str)
    if own:
        if not re.match(r"^(tcp|tls|inproc|ucx)://[^:/]+(:\d+)?", scheduler):
            raise InputError(
                f"expected an address like tcp://HOST:PORT, found {scheduler!r}", param="scheduler"
            )
        try:
            client = Client(scheduler, timeout="10s")
        except OSError as exc:
            raise InputError(
                f"expected a reachable Dask scheduler at {scheduler}, found {exc}", param="scheduler"
            ) from None
    else:
        client = scheduler
    try:
        futures = client.map(execute_job, jobs, dirs, pure=False)
        for future in as_completed(futures):
            yield future.result()
    finally:
        if own:
            client.close()


# ----------------------------------------------------------------------------- table
def flatten(results: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested results to one level, keys joined with dots; lists stay as lists.

    Examples
    --------
    >>> flatten({"a": {"b": 1, "c": {"d": 2}}, "e": 3})
    {'a.b': 1, 'a.c.d': 2, 'e': 3}
    """
    out: dict[str, Any] = {}
    for key, value in results.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def table_rows(plan: Plan, records: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per job, in manifest order (see the module docstring for the columns)."""
    rows = []
    for job in plan.jobs:
        record = records[job.name]
        row: dict[str, Any] = {
            "job": job.name,
            "kind": job.kind,
            "status": record["status"],
            "hash": job.hash[:12],
            "error": record.get("error"),
        }
        row.update({f"sweep.{k}": v for k, v in job.sweep.items()})
        row.update(flatten(record.get("results") or {}))
        rows.append(row)
    return rows


def write_table(rows: list[dict[str, Any]], out_dir: Path) -> tuple[Path, Path]:
    """Write ``results.csv`` and ``results.json``; returns their paths."""
    import pandas as pd


    frame = pd.DataFrame(rows)
    for col in frame.columns:
        if frame[col].map(lambda v: isinstance(v, list | tuple)).any():
            frame[col] = frame[col].map(lambda v: json.dumps(v) if isinstance(v, list | tuple) else v)
    csv_path = out_dir / "results.csv"
    with atomic_path(csv_path) as tmp:
        frame.to_csv(tmp, index=False, float_format="%.9g")
    json_path = write_json(out_dir / "results.json", {"jobs": [_clean(r) for r in rows]})
    return csv_path, json_path


def _clean(row: dict[str, Any]) -> dict[str, Any]:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()}


@dataclass
class BatchResult:
    """Rows of the results table and where it was written."""

    rows: list[dict[str, Any]]
    csv_path: Path
    json_path: Path

    @property
    def failed(self) -> list[str]:
        """Names of the jobs that failed."""
        return [r["job"] for r in self.rows if r["status"] == "failed"]


def run_batch(
    manifest: str | Path,
    *,
    out_dir: str | Path | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    on_done: Callable[[Job, dict[str, Any]], None] | None = None,
) -> BatchResult:
    """Plan, run (resuming) and tabulate a manifest.

    Parameters
    ----------
    manifest : path-like
        The manifest TOML.
    out_dir : path-like, optional
        Overrides the manifest's ``out``.
    workers : int, optional
        Local process pool size (default: the manifest's, else the CPU count).
    scheduler : str or distributed.Client, optional
        Run on a Dask cluster instead of the local pool.
    on_done : callable, optional
        Called with ``(job, record)`` as each job finishes (for progress).

    Returns
    -------
    BatchResult
    """
    plan = plan_batch(manifest, out_dir=out_dir)
    records: dict[str, dict[str, Any]] = {}
    try:
        for job, record in iter_batch(plan, workers=workers, scheduler=scheduler):
            records[job.name] = record
            if on_done is not None:
                on_done(job, record)
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: keep what finished, table included
        for job in plan.jobs:
            records.setdefault(job.name, {"status": "cancelled", "error": "interrupted", "results": {}})
        csv_path, _ = write_table(table_rows(plan, records), plan.out_dir)
        done = sum(r["status"] != "cancelled" for r in records.values())
        raise Interrupted(
            f"{done} of {len(plan.jobs)} jobs finished and kept in {plan.out_dir / 'jobs'}, "
            f"{len(plan.jobs) - done} cancelled; table written to {csv_path}",
            signum=getattr(exc, "signum", signal.SIGINT),
        ) from None
    rows = table_rows(plan, records)
    csv_path, json_path = write_table(rows, plan.out_dir)
    return BatchResult(rows, csv_path, json_path)
