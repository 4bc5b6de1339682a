"""Seeded random scenes of the robot with exact ground truth, to find where tracking fails.

:func:`random_scene` draws, from one integer seed, a motion of the robot (side
view: a swim, a pitch-up, a ballistic leap with re-entry; top view: a straight
swim or a turn) and a set of nuisances over ranges deliberately wider than a
tracker is expected to handle (:data:`RANGES`), places a camera, and computes the
ground truth; :func:`render_scene` draws the video, :func:`iter_frames` yields the
same frames in memory (before the codec), :func:`scene_set` makes a list of short
scenes for tests.

Ground truth is exact by construction: the robot is drawn from the same dense
trajectory (5 kHz) the truth is read from, through
:func:`trackkit.vision.render.pose_polygons` and :func:`~trackkit.vision.render.coverage`
(area-coverage anti-aliasing, motion blur centred on the frame time). The truth of a
frame is the **body reference point** (hull outline centroid, docs/conventions.md)
in image pixels, including the frame's camera-shake offset; lab coordinates
(``x_mm``, ``z_mm``/``y_mm``) are without the shake. The expected metrics are
computed from the dense trajectory over the frames' time window with the
definitions of :mod:`trackkit.analysis.leap` and :mod:`trackkit.analysis.swim`
(exact velocities instead of smoothed ones).

Nuisances (:class:`SceneNuisances`): robot contrast (8–60 grey levels, either
polarity) against the smooth part of the background; a plain, static textured or
flowing textured background (a stream bed of pebbles drifting by); dark and bright
patches larger than the robot (moving with the bed); a lighting gradient; periodic
flicker (period in frames, e.g. 3); a tether 1–3 mm thick from the tail to an
anchor beyond the frame border in any direction (top view: first trailing along
the tail's past path); motion blur, defocus, sensor noise, codec (mp4v, MJPG,
FFV1); glare spots, drifting debris, bubbles, splash droplets at the water line
crossings; a small camera shake; passers-by of the wrong size or shape.

Examples
--------
>>> sc = random_scene(3, view="top", n_frames=5)
>>> len(sc.truth), sc.view, sc.nuisances.polarity in ("dark", "bright")
(5, 'top', True)
>>> random_scene(3, view="top", n_frames=5).nuisances == sc.nuisances
True
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from trackkit.atomic import atomic_path, write_json
from trackkit.config import Robot, load_robot
from trackkit.constants import G_M_S2
from trackkit.errors import InputError
from trackkit.geometry import hull_outline_mm
from trackkit.vision.render import (
    Camera,
    VideoFile,
    caustics_gain,
    coverage,
    draw_meniscus,
    draw_particles,
    lighting_gradient,
    pose_polygons,
    splash_particles,
)
from trackkit.vision.silhouette import silhouette_mm

VIEWS = ("side", "top")
MOTIONS = {"side": ("swim", "pitch_up", "leap"), "top": ("swim", "turn")}
CODECS = {"mp4v": ".mp4", "MJPG": ".avi", "FFV1": ".mkv"}
BACKGROUNDS = ("plain", "static", "flow")
DISTRACTORS = ("small_disc", "large_disc", "stick", "square", "scaled_robot")
_DT_S = 2e-4  # dense truth step
_MAX_SIZE = (1280, 720)

#: The ranges the randomiser draws from (continuous: (low, high); choices: a tuple).
RANGES: dict[str, tuple] = {
    "px_per_mm": (0.7, 3.0),
    "fps": (60.0, 1000.0),
    "contrast_gl": (8.0, 60.0),
    "polarity": ("dark", "bright"),
    "background": BACKGROUNDS,
    "texture_gl": (3.0, 25.0),
    "flow_px_frame": (0.2, 3.0),
    "patches": (1, 4),
    "patch_gain": (0.5, 2.0),
    "gradient_gl": (0.0, 60.0),
    "split_contrasts": (2.5, 4.0),
    "flicker": (0.1, 0.3),
    "flicker_period_frames": (2.0, 12.0),
    "tether_mm": (1.0, 3.0),
    "tether_dir_deg": (0.0, 360.0),
    "tether_trail_mm": (50.0, 400.0),
    "tether_length_mm": (40.0, 300.0),
    "tether_gain": (0.5, 1.2),
    "blur_subframes": (1, 7),
    "exposure": (0.2, 1.0),
    "defocus_px": (0.3, 1.5),
    "noise_gl": (0.5, 8.0),
    "codec": tuple(CODECS),
    "quality": (50, 95),
    "glare": (1, 4),
    "debris": (3, 30),
    "bubbles": (3, 25),
    "shake_px": (0.2, 1.5),
    "distractors": (1, 3),
    "caustics": (0.05, 0.3),
}


@dataclass(frozen=True)
class SceneNuisances:
    """The nuisance parameters of one scene (0 / "plain" / False switches one off).

    Attributes
    ----------
    contrast_gl : float
        Robot grey level minus the smooth background level, in magnitude.
    polarity : str
        ``dark`` (robot darker than the background) or ``bright``.
    background : str
        ``plain``, ``static`` (textured bed) or ``flow`` (the textured bed drifts).
    texture_gl, flow_px_frame, flow_dir_deg : float
        Texture standard deviation (grey levels); drift speed (px/frame) and direction.
    patches : int
        Dark and bright patches 1.2–3 body lengths across, on the bed.
    patch_gain : float
        Patch amplitude as a multiple of the robot contrast.
    gradient_gl : float
        Peak-to-peak lighting gradient and vignette.
    split_gl, split_dir_deg : float
        A step in the background across a line through the centre (normal at
        ``split_dir_deg``), larger than twice the contrast: the robot is darker than one
        side and brighter than the other (polarity by region).
    flicker, flicker_period_frames : float
        Relative amplitude and period (frames) of a global brightness flicker.
    tether_mm : float
        Tether thickness (0 = no tether).
    tether_dir_deg : float
        Direction from the robot to the tether's anchor beyond the frame border
        (counter-clockwise on screen, 0 = +x, 90 = up).
    tether_trail_mm : float
        Length trailing along the tail's past path before heading to the anchor.
    tether_length_mm : float
        0: the tether reaches the frame border; else its whole length (a loose end in view).
    tether_gain : float
        Tether contrast as a multiple of the robot contrast.
    blur_subframes, exposure : int, float
        Sub-exposures and exposure (fraction of the frame period) of the motion blur.
    defocus_px : float
        Gaussian optical blur sigma.
    noise_gl : float
        Sensor noise sigma.
    codec : str
        ``mp4v``, ``MJPG`` or ``FFV1``; ``quality`` is MJPG's.
    glare, debris, bubbles, distractors : int
        Counts of glare spots, drifting specks, bubbles and passers-by (discs, a stick, a
        square, the robot's own silhouette at 0.4–0.6 or 1.7–2.5 times its size).
    splash : bool
        Droplets and bubbles at the water-line crossings (side view).
    meniscus : bool
        Meniscus band at the water line, water climbing the body (side view).
    shake_px : float
        Camera shake amplitude (image translation, px).
    caustics : float
        Moving caustics amplitude (top view).
    """

    contrast_gl: float = 40.0
    polarity: str = "dark"
    background: str = "plain"
    texture_gl: float = 0.0
    flow_px_frame: float = 0.0
    flow_dir_deg: float = 0.0
    patches: int = 0
    patch_gain: float = 1.0
    gradient_gl: float = 0.0
    split_gl: float = 0.0
    split_dir_deg: float = 0.0
    flicker: float = 0.0
    flicker_period_frames: float = 3.0
    tether_mm: float = 0.0
    tether_dir_deg: float = 90.0
    tether_trail_mm: float = 0.0
    tether_length_mm: float = 0.0
    tether_gain: float = 1.0
    blur_subframes: int = 1
    exposure: float = 0.5
    defocus_px: float = 0.0
    noise_gl: float = 0.0
    codec: str = "FFV1"
    quality: int = 90
    glare: int = 0
    debris: int = 0
    bubbles: int = 0
    splash: bool = False
    meniscus: bool = False
    shake_px: float = 0.0
    distractors: int = 0
    caustics: float = 0.0


CLEAN = SceneNuisances()


@dataclass(frozen=True, eq=False)
class Scene:
    """One random scene: parameters, camera, ground truth and expected metrics.

    Attributes
    ----------
    seed : int
        The seed everything was drawn from.
    view, motion : str
        ``side``/``top``; the motion kind (:data:`MOTIONS`).
    fps, px_per_mm : float
        Frame rate and scale.
    nuisances : SceneNuisances
        What was drawn.
    camera : Camera
        Lab mm to image px (without shake); the image size is ``camera.width × height``.
    waterline_px : float or None
        Row of the still water surface (side view), None in the top view.
    body_length_mm : float
        Robot body length (for BL units).
    truth : DataFrame
        Per frame: ``frame, t_s, x_px, y_px, angle_deg, x_mm, z_mm|y_mm,
        pitch_deg|heading_deg, shake_x_px, shake_y_px``.
    metrics : dict
        Expected metrics (:mod:`trackkit.analysis.leap` or ``swim`` keys; NaN where
        the window holds no leap).
    motion_track : DataFrame
        The dense trajectory drawn from (``t_s`` absolute).
    t0_s : float
        Time of frame 0 in ``motion_track``.
    path : Path or None
        The rendered video, once :func:`render_scene` wrote it.
    """

    seed: int
    view: str
    motion: str
    fps: float
    px_per_mm: float
    nuisances: SceneNuisances
    camera: Camera
    waterline_px: float | None
    body_length_mm: float
    truth: pd.DataFrame = field(repr=False)
    metrics: dict = field(repr=False)
    motion_track: pd.DataFrame = field(repr=False)
    t0_s: float = 0.0
    path: Path | None = None

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return len(self.truth)

    @property
    def size(self) -> tuple[int, int]:
        """Image (width, height) in px."""
        return self.camera.width, self.camera.height

    @property
    def suffix(self) -> str:
        """Video file suffix of the scene's codec."""
        return CODECS[self.nuisances.codec]

    @property
    def travel_bl(self) -> float:
        """Path length of the reference point over the frames, in body lengths (slow targets: < 1)."""
        v = self.truth["z_mm" if self.view == "side" else "y_mm"].to_numpy(float)
        return float(
            np.hypot(np.diff(self.truth["x_mm"].to_numpy(float)), np.diff(v)).sum() / self.body_length_mm
        )

    def track_options(self, **overrides):
        """The :class:`~trackkit.vision.track.TrackOptions` a user who knows the scene would give:
        its view, scale, water line (side view) and frame rate, plus ``overrides``.

        Examples
        --------
        >>> sc = random_scene(3, "top", 4, max_size=(160, 120))
        >>> sc.track_options(polarity="dark").waterline, sc.track_options().fps == sc.fps
        ('none', True)
        """
        from trackkit.vision.track import TrackOptions  # the tracker is the layer above the scenes

        return TrackOptions(
            view=self.view,
            px_per_mm=self.px_per_mm,
            waterline=self.waterline_px if self.view == "side" and self.waterline_px is not None else "none",
            fps=self.fps,
            **overrides,
        )

    def describe(self) -> dict:
        """Everything drawn, as a flat JSON-able dict."""
        return {
            "seed": self.seed,
            "view": self.view,
            "motion": self.motion,
            "fps": self.fps,
            "px_per_mm": self.px_per_mm,
            "n_frames": self.n_frames,
            "size": list(self.size),
            "waterline_px": self.waterline_px,
            "travel_bl": self.travel_bl,
            **asdict(self.nuisances),
        }


# ---------------------------------------------------------------- motion


def _smoothstep(u):
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (u * (6 * u - 15) + 10)


def _smoothstep_scalar(u: float) -> float:
    """:func:`_smoothstep` of one float (the same operations, without numpy's per-call cost)."""
    u = min(max(float(u), 0.0), 1.0)
    return u * u * u * (u * (6 * u - 15) + 10)


def side_motion(
    kind: str,
    *,
    duration_s: float,
    direction: int = 1,
    z0_mm: float = -90.0,
    speed0_m_s: float = 0.9,
    speed1_m_s: float = 1.6,
    climb_deg: float = 55.0,
    t_ramp_s: float = 0.16,
    z_level_mm: float | None = None,
    wave_mm: float = 0.0,
    wave_hz: float = 2.0,
) -> pd.DataFrame:
    """Dense side-view trajectory: ``t_s, x_mm, z_mm, pitch_deg, vx_m_s, vz_m_s`` (z = 0 water line).

    Under water the velocity follows a commanded velocity (time constant 30 ms):
    speed ``speed0 → speed1`` and climb angle ``0 → climb_deg`` over ``t_ramp_s``
    (``pitch_up`` levels off at ``z_level_mm``; ``swim`` adds a vertical wave); in the
    air only gravity acts, blended with the emerged fraction over z = −25..+25 mm; after
    re-entry the robot levels off. The body axis follows the path (pitch = direction
    of travel; ``direction=-1`` swims toward −x, pitch measured nose-up).

    Examples
    --------
    >>> tr = side_motion("leap", duration_s=0.6)
    >>> bool(tr["z_mm"].max() > 50), bool(tr["z_mm"].iloc[-1] < 0)
    (True, True)
    """
    n = int(round(duration_s / _DT_S)) + 1
    t = np.arange(n) * _DT_S
    x, z, vx, vz = 0.0, z0_mm, speed0_m_s, 0.0
    out = np.empty((n, 4))
    surfaced = False
    levelled = False
    w = 2 * math.pi * wave_hz
    for i, ti in enumerate(t):
        s = _smoothstep_scalar(ti / t_ramp_s)
        speed = speed0_m_s + (speed1_m_s - speed0_m_s) * s
        ang = math.radians(climb_deg) * s
        if kind == "pitch_up" and z_level_mm is not None and z >= z_level_mm:
            levelled = True
        if kind == "swim":
            tvx, tvz = speed, wave_mm * 1e-3 * w * math.cos(w * ti)
        elif levelled or (surfaced and z < 0.0):  # after re-entry the robot levels off
            tvx, tvz = speed0_m_s, 0.0
        else:
            tvx, tvz = speed * math.cos(ang), speed * math.sin(ang)
        if z > 0:
            surfaced = True
        awx, awz = (tvx - vx) / 0.03, (tvz - vz) / 0.03
        beta = _smoothstep_scalar((z + 25.0) / 50.0)
        ax = (1 - beta) * awx
        az = (1 - beta) * awz - beta * G_M_S2
        out[i] = (x, z, vx, vz)
        vx += ax * _DT_S
        vz += az * _DT_S
        x += 1000 * vx * _DT_S
        z += 1000 * vz * _DT_S
    df = pd.DataFrame(out, columns=["x_mm", "z_mm", "vx_m_s", "vz_m_s"])
    df["x_mm"] *= direction
    df["vx_m_s"] *= direction
    df.insert(0, "t_s", t)
    # nose-up pitch of the direction of travel, whichever way the robot swims
    df["pitch_deg"] = np.degrees(np.unwrap(np.arctan2(df["vz_m_s"], np.abs(df["vx_m_s"]))))
    df["angle_deg"] = df["pitch_deg"] if direction > 0 else 180.0 - df["pitch_deg"]
    return df


def top_motion(
    kind: str,
    *,
    duration_s: float,
    course0_deg: float = 0.0,
    speed0_m_s: float = 0.25,
    speed1_m_s: float = 0.45,
    peak_rate_deg_s: float = 240.0,
    t_peak_s: float = 0.5,
    width_s: float = 0.14,
) -> pd.DataFrame:
    """Dense top-view trajectory: ``t_s, x_mm, y_mm, heading_deg, rudder_deg, speed_m_s, turn_rate_deg_s``.

    Speed ramps ``speed0 → speed1`` over the first 80 % of the run; a ``turn`` has a
    Gaussian yaw-rate pulse (signed ``peak_rate_deg_s``) with the body yawed into the
    turn by up to 4° and the rudder deflected; a ``swim`` keeps its course.

    Examples
    --------
    >>> tr = top_motion("turn", duration_s=1.0, peak_rate_deg_s=200.0)
    >>> round(float(tr["turn_rate_deg_s"].abs().max()) / 200.0, 1)
    1.0
    """
    n = int(round(duration_s / _DT_S)) + 1
    t = np.arange(n) * _DT_S
    speed = speed0_m_s + (speed1_m_s - speed0_m_s) * _smoothstep(t / (0.8 * duration_s))
    peak = peak_rate_deg_s if kind == "turn" else 0.0
    rate = peak * np.exp(-0.5 * ((t - t_peak_s) / width_s) ** 2)
    course = np.radians(
        course0_deg + np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * _DT_S)])
    )
    vx, vy = speed * np.cos(course), speed * np.sin(course)
    x = 1000 * np.concatenate([[0.0], np.cumsum(0.5 * (vx[1:] + vx[:-1]) * _DT_S)])
    y = 1000 * np.concatenate([[0.0], np.cumsum(0.5 * (vy[1:] + vy[:-1]) * _DT_S)])
    unit = rate / abs(peak) if peak else 0.0 * rate
    slip = 4.0 * unit
    heading = np.degrees(course) + slip
    return pd.DataFrame(
        {
            "t_s": t,
            "x_mm": x,
            "y_mm": y,
            "heading_deg": heading,
            "angle_deg": heading,
            "rudder_deg": -30.0 * unit,
            "vx_m_s": vx,
            "vy_m_s": vy,
            "speed_m_s": speed,
            "turn_rate_deg_s": rate + np.gradient(slip, t),
        }
    )


def truth_metrics(
    track: pd.DataFrame, view: str, body_length_mm: float, outline_mm: np.ndarray | None = None
) -> dict:
    """Expected metrics of a dense trajectory (exact velocities) with the analyses' definitions.

    Side view (:mod:`trackkit.analysis.leap`): the airborne segment is an up-crossing of
    z = 0 and the next down-crossing, both inside the track (else the leap metrics are
    NaN); ``flight_g_m_s2`` is −2c of the parabola fitted to the heights of its fully
    airborne samples (the whole ``outline_mm``, body frame, at the sample's pitch, above
    the water line; without an outline, all of the segment's samples). Top
    view (:mod:`trackkit.analysis.swim`): ``max_turn_rate_deg_s`` of the body heading,
    ``min_turn_radius_bl`` of the path, over speeds ≥ 20 % of the maximum.

    Examples
    --------
    >>> tr = side_motion("leap", duration_s=0.6)
    >>> m = truth_metrics(tr, "side", 65.0)
    >>> 0.5 < m["leap_height_bl"] < 3 and 0.0 < m["flight_time_s"] < 0.4
    True
    """
    bl = body_length_mm
    t = track["t_s"].to_numpy(float)
    if view == "side":
        x, z = track["x_mm"].to_numpy(float), track["z_mm"].to_numpy(float)
        vx, vz = track["vx_m_s"].to_numpy(float), track["vz_m_s"].to_numpy(float)
        speed = np.hypot(vx, vz)
        from trackkit.analysis.leap import KEYS

        out = dict.fromkeys(KEYS, math.nan)
        out["max_speed_bl_s"] = float(speed.max()) * 1000 / bl
        above = z > 0
        ups = np.flatnonzero(~above[:-1] & above[1:]) + 1
        best: tuple[int, int, float] | None = None  # (first sample above water, first back below, apex z_mm)
        for up in ups:
            rest = np.flatnonzero(~above[up:])
            if not len(rest):
                continue
            dn = up + int(rest[0])
            apex = float(z[up:dn].max())
            if best is None or apex > best[2]:
                best = (int(up), int(dn), apex)
        if best is None:
            return out
        i_up, i_dn, apex = best

        def cross(i: int) -> float:
            return float(t[i - 1] + (0 - z[i - 1]) / (z[i] - z[i - 1]) * (t[i] - t[i - 1]))

        t_up, t_dn = cross(i_up), cross(i_dn)
        evx, evz = float(np.interp(t_up, t, vx)), float(np.interp(t_up, t, vz))
        fit = np.arange(i_up, i_dn)
        if outline_mm is not None:
            # fully airborne: the whole hull outline, at the sample's pitch, above the water line;
            # the contiguous stretch around the apex
            th = np.radians(track["pitch_deg"].to_numpy(float)[fit])
            low = z[fit] + np.min(
                outline_mm[:, 0][None, :] * np.sin(th)[:, None]
                + outline_mm[:, 1][None, :] * np.cos(th)[:, None],
                axis=1,
            )
            k = int(np.argmax(z[fit]))
            if low[k] > 0:
                a = k - int(np.argmax(low[k::-1] <= 0)) + 1 if (low[: k + 1] <= 0).any() else 0
                b = k + int(np.argmax(low[k:] <= 0)) if (low[k:] <= 0).any() else len(fit)
                fit = fit[a:b]
            else:
                fit = fit[:0]
        c = np.polyfit(t[fit] - t_up, z[fit], 2)[0] if len(fit) >= 4 else math.nan
        out.update(
            leap_height_bl=apex / bl,
            leap_length_bl=abs(float(np.interp(t_dn, t, x) - np.interp(t_up, t, x))) / bl,
            exit_speed_m_s=math.hypot(evx, evz),
            exit_angle_deg=math.degrees(math.atan2(evz, abs(evx))),
            flight_time_s=t_dn - t_up,
            flight_g_m_s2=float(-2e-3 * c),
            pitch_at_exit_deg=float(np.interp(t_up, t, track["pitch_deg"].to_numpy(float))),
        )
        return out
    speed = track["speed_m_s"].to_numpy(float)
    rate = track["turn_rate_deg_s"].to_numpy(float)
    vmax = float(speed.max())
    moving = speed >= 0.2 * vmax
    # radius of curvature of the path (the course, not the body heading): |v| / |d course / dt|
    course = np.unwrap(np.arctan2(track["vy_m_s"].to_numpy(float), track["vx_m_s"].to_numpy(float)))
    course_rate = np.abs(np.gradient(course, t)) if len(t) > 1 else np.zeros_like(t)
    with np.errstate(divide="ignore"):
        radius_mm = np.where(moving & (course_rate > 1e-9), 1000 * speed / course_rate, np.inf)
    return {
        "max_speed_bl_s": vmax * 1000 / bl,
        "mean_speed_bl_s": float(np.trapezoid(speed, t) / (t[-1] - t[0])) * 1000 / bl
        if t[-1] > t[0]
        else math.nan,
        "max_turn_rate_deg_s": float(np.abs(rate).max()),
        "min_turn_radius_bl": float(radius_mm.min()) / bl if np.isfinite(radius_mm).any() else math.nan,
    }


# ---------------------------------------------------------------- drawing parameters


def _u(rng: np.random.Generator, key: str, log: bool = False) -> float:
    lo, hi = RANGES[key]
    if log:
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    return float(rng.uniform(lo, hi))


def _i(rng: np.random.Generator, key: str) -> int:
    lo, hi = RANGES[key]
    return int(rng.integers(lo, hi + 1))


def draw_nuisances(rng: np.random.Generator, view: str) -> SceneNuisances:
    """Draw every nuisance (each one on with probability about one half) from :data:`RANGES`.

    Examples
    --------
    >>> nz = draw_nuisances(np.random.default_rng(0), "side")
    >>> 8.0 <= nz.contrast_gl <= 60.0
    True
    """

    def on(p: float = 0.5) -> bool:
        return bool(rng.random() < p)

    bg = str(rng.choice(BACKGROUNDS))
    contrast = _u(rng, "contrast_gl", log=True)
    textured = bg != "plain"
    return SceneNuisances(
        contrast_gl=contrast,
        polarity="dark" if on(0.6) else "bright",
        background=bg,
        texture_gl=_u(rng, "texture_gl") if textured else 0.0,
        flow_px_frame=_u(rng, "flow_px_frame") if bg == "flow" else 0.0,
        flow_dir_deg=float(rng.uniform(0, 360)),
        patches=_i(rng, "patches") if on(0.4) else 0,
        patch_gain=_u(rng, "patch_gain"),
        gradient_gl=_u(rng, "gradient_gl"),
        split_gl=contrast * _u(rng, "split_contrasts") if on(0.2) else 0.0,
        split_dir_deg=float(rng.uniform(0, 360)),
        flicker=_u(rng, "flicker") if on(0.35) else 0.0,
        flicker_period_frames=_u(rng, "flicker_period_frames") if on(0.5) else 3.0,
        tether_mm=_u(rng, "tether_mm") if on(0.6) else 0.0,
        tether_dir_deg=float(rng.uniform(20, 160))
        if (view == "side" and on(0.7))
        else _u(rng, "tether_dir_deg"),
        tether_trail_mm=_u(rng, "tether_trail_mm") if view == "top" else 0.0,
        tether_length_mm=_u(rng, "tether_length_mm") if on(0.3) else 0.0,
        tether_gain=_u(rng, "tether_gain"),
        blur_subframes=_i(rng, "blur_subframes"),
        exposure=_u(rng, "exposure"),
        defocus_px=_u(rng, "defocus_px") if on(0.4) else 0.0,
        noise_gl=_u(rng, "noise_gl"),
        codec=str(rng.choice(RANGES["codec"])),
        quality=_i(rng, "quality"),
        glare=_i(rng, "glare") if on(0.35) else 0,
        debris=_i(rng, "debris") if on(0.35) else 0,
        bubbles=_i(rng, "bubbles") if on(0.35) else 0,
        splash=view == "side" and on(0.6),
        meniscus=view == "side" and on(0.8),
        shake_px=_u(rng, "shake_px") if on(0.35) else 0.0,
        distractors=_i(rng, "distractors") if on(0.35) else 0,
        caustics=_u(rng, "caustics") if (view == "top" and on(0.5)) else 0.0,
    )


def _draw_motion(rng: np.random.Generator, view: str, motion: str, duration_s: float) -> pd.DataFrame:
    if view == "side":
        direction = 1 if rng.random() < 0.6 else -1
        if motion == "leap":
            return side_motion(
                "leap",
                duration_s=duration_s,
                direction=direction,
                z0_mm=float(rng.uniform(-110, -60)),
                speed0_m_s=float(rng.uniform(0.5, 1.0)),
                speed1_m_s=float(rng.uniform(1.3, 1.9)),
                climb_deg=float(rng.uniform(35, 65)),
                t_ramp_s=float(rng.uniform(0.1, 0.2)),
            )
        if motion == "pitch_up":
            z0 = float(rng.uniform(-260, -160))
            return side_motion(
                "pitch_up",
                duration_s=duration_s,
                direction=direction,
                z0_mm=z0,
                speed0_m_s=float(rng.uniform(0.3, 0.9)),
                speed1_m_s=float(rng.uniform(0.6, 1.2)),
                climb_deg=float(rng.uniform(15, 45)),
                t_ramp_s=float(rng.uniform(0.1, 0.25)),
                z_level_mm=z0 + float(rng.uniform(50, 100)),
            )
        v = float(rng.uniform(0.15, 0.9))
        return side_motion(
            "swim",
            duration_s=duration_s,
            direction=direction,
            z0_mm=float(rng.uniform(-200, -60)),
            speed0_m_s=v,
            speed1_m_s=v * float(rng.uniform(0.8, 1.3)),
            climb_deg=0.0,
            wave_mm=float(rng.uniform(0, 8)),
            wave_hz=float(rng.uniform(1, 3)),
        )
    return top_motion(
        motion,
        duration_s=duration_s,
        course0_deg=float(rng.uniform(0, 360)),
        speed0_m_s=float(rng.uniform(0.1, 0.4)),
        speed1_m_s=float(rng.uniform(0.2, 0.6)),
        peak_rate_deg_s=float(rng.choice([-1, 1]) * rng.uniform(80, 400)),
        t_peak_s=0.5 * duration_s,
        width_s=float(rng.uniform(0.08, 0.2)),
    )


def _window(track: pd.DataFrame, view: str, motion: str, n_frames: int, fps: float) -> tuple[float, float]:
    """Frame window (start, end) in the dense track: centred on the event of the motion."""
    span = (n_frames - 1) / fps
    t = track["t_s"].to_numpy(float)
    if view == "side" and motion == "leap":
        z = track["z_mm"].to_numpy(float)
        above = np.flatnonzero(z > 0)
        centre = 0.5 * (t[above[0]] + t[above[-1]]) if len(above) else t[len(t) // 2]
    else:
        centre = 0.5 * t[-1]
    t0 = min(max(centre - span / 2, 0.0), t[-1] - span)
    return max(t0, 0.0), max(t0, 0.0) + span


def _interp(track: pd.DataFrame, cols: list[str], tt: np.ndarray) -> dict[str, np.ndarray]:
    t = track["t_s"].to_numpy(float)
    return {c: np.interp(tt, t, track[c].to_numpy(float)) for c in cols}


def _fit_camera(
    xs: np.ndarray,
    vs: np.ndarray,
    view: str,
    px_per_mm: float,
    bl_mm: float,
    max_size: tuple[int, int],
    rng: np.random.Generator,
) -> Camera:
    """A camera seeing the window's path with at least 0.9 BL around it, plus up to 3.2 BL more
    field of view (drawn, off-centre) where ``max_size`` leaves room; the scale is lowered when even
    the least field of view would not fit."""
    margin = 0.9 * bl_mm
    lo_v, hi_v = float(vs.min()) - margin, float(vs.max()) + margin
    if view == "side":  # the water line, some air and some water are always in view
        lo_v, hi_v = min(lo_v, -0.5 * bl_mm), max(hi_v, 0.5 * bl_mm)
    lo_x, hi_x = float(xs.min()) - margin, float(xs.max()) + margin
    s = min(px_per_mm, (max_size[0] - 4) / (hi_x - lo_x), (max_size[1] - 4) / (hi_v - lo_v))
    extra = rng.uniform(0.0, 3.2, 2) * bl_mm
    split = rng.uniform(0.0, 1.0, 2)
    ex = min(float(extra[0]), (max_size[0] - 4) / s - (hi_x - lo_x))
    ev = min(float(extra[1]), (max_size[1] - 4) / s - (hi_v - lo_v))
    lo_x, hi_x = lo_x - split[0] * ex, hi_x + (1 - split[0]) * ex
    lo_v, hi_v = lo_v - split[1] * ev, hi_v + (1 - split[1]) * ev
    w = int(min(max_size[0], max(128, 16 * math.ceil((hi_x - lo_x) * s / 16))))
    h = int(min(max_size[1], max(96, 16 * math.ceil((hi_v - lo_v) * s / 16))))
    return Camera(s, float(w / 2 - s * 0.5 * (lo_x + hi_x)), float(h / 2 + s * 0.5 * (lo_v + hi_v)), w, h)


def draw_settings(seed: int, view: str | None = None) -> tuple[str, str, float, float, SceneNuisances]:
    """The drawn settings of scene ``seed``: view, motion, fps, px_per_mm and nuisances (cheap, no motion).

    Examples
    --------
    >>> view, motion, fps, s, nz = draw_settings(7, "top")
    >>> view, motion in MOTIONS["top"], 60.0 <= fps <= 1000.0
    ('top', True, True)
    """
    rng = np.random.default_rng([int(seed), 0])
    drawn_view = str(rng.choice(VIEWS))
    view = view or drawn_view
    if view not in VIEWS:
        raise InputError(f"scene: expected view in {VIEWS}, found {view!r}")
    motion = str(rng.choice(MOTIONS[view]))
    fps = float(round(_u(rng, "fps", log=True)))  # whole fps: every codec time base takes them
    px_per_mm = _u(rng, "px_per_mm", log=True)
    return view, motion, fps, px_per_mm, draw_nuisances(rng, view)


def random_scene(
    seed: int,
    view: str | None = None,
    n_frames: int | None = None,
    *,
    max_size: tuple[int, int] = _MAX_SIZE,
    robot: Robot | None = None,
    clean: bool = False,
    **overrides,
) -> Scene:
    """Draw one scene from ``seed`` (deterministic), its camera and its exact ground truth.

    Parameters
    ----------
    seed : int
        Seed of every draw (parameters, particles, noise).
    view : {"side", "top"}, optional
        Default: drawn.
    n_frames : int, optional
        Frames; default: the whole motion (0.9 s side, 1.2 s top) at the drawn fps, at most 400.
    max_size : (width, height)
        Largest image; the scale is lowered (below the drawn one) when the window's
        motion would not fit.
    robot : Robot, optional
        Default: the lab's robot config.
    clean : bool
        Start from :data:`CLEAN` (no nuisance) instead of drawn nuisances.
    **overrides
        Any field of :class:`SceneNuisances`, or ``motion``, ``fps``, ``px_per_mm``.

    Returns
    -------
    Scene

    Examples
    --------
    >>> sc = random_scene(1, view="side", n_frames=8, motion="leap", fps=100.0, px_per_mm=1.0, tether_mm=2.0)
    >>> sc.motion, sc.fps, sc.nuisances.tether_mm, sc.truth.columns[:4].tolist()
    ('leap', 100.0, 2.0, ['frame', 't_s', 'x_px', 'y_px'])
    """
    view, motion, fps, px_per_mm, drawn = draw_settings(seed, view)
    robot = robot or load_robot()
    bl = robot.body.length_mm
    motion = str(overrides.pop("motion", motion))
    if motion not in MOTIONS[view]:
        raise InputError(f"scene: expected motion in {MOTIONS[view]} for the {view} view, found {motion!r}")
    fps = float(overrides.pop("fps", fps))
    px_per_mm = float(overrides.pop("px_per_mm", px_per_mm))
    nz = CLEAN if clean else drawn
    rng = np.random.default_rng([int(seed), 3])
    names = {f.name for f in fields(SceneNuisances)}
    bad = sorted(set(overrides) - names)
    if bad:
        raise InputError(
            f"scene: expected overrides among {sorted(names | {'motion', 'fps', 'px_per_mm'})}, found {bad}"
        )
    nz = replace(nz, **overrides)
    if nz.codec not in CODECS:
        raise InputError(f"scene: expected codec in {list(CODECS)}, found {nz.codec!r}")
    if fps <= 0 or px_per_mm <= 0:
        raise InputError(f"scene: expected fps > 0 and px_per_mm > 0, found {fps}, {px_per_mm}")
    base_s = 0.9 if view == "side" else 1.2
    if n_frames is None:
        n_frames = int(min(400, math.floor(base_s * fps) + 1))
    if n_frames < 2:
        raise InputError(f"scene: expected at least 2 frames, found {n_frames}")
    duration = max(base_s, (n_frames - 1) / fps + 0.05)
    track = _draw_motion(rng, view, motion, duration)
    t0, t1 = _window(track, view, motion, n_frames, fps)
    t_frames = t0 + np.arange(n_frames) / fps
    vcol, acol = ("z_mm", "pitch_deg") if view == "side" else ("y_mm", "heading_deg")
    pose = _interp(track, ["x_mm", vcol, acol, "angle_deg"], t_frames)
    cam = _fit_camera(
        pose["x_mm"], pose[vcol], view, px_per_mm, bl, max_size, np.random.default_rng([int(seed), 4])
    )
    shake = _shake(np.random.default_rng([int(seed), 2]), n_frames, fps, nz.shake_px)
    xp, yp = cam.to_px(pose["x_mm"], pose[vcol])
    truth = pd.DataFrame(
        {
            "frame": np.arange(n_frames),
            "t_s": t_frames - t_frames[0],
            "x_px": xp + shake[:, 0],
            "y_px": yp + shake[:, 1],
            "angle_deg": pose["angle_deg"],
            "x_mm": pose["x_mm"],
            vcol: pose[vcol],
            acol: pose[acol],
            "shake_x_px": shake[:, 0],
            "shake_y_px": shake[:, 1],
        }
    )
    window = track[(track["t_s"] >= t0 - 1e-9) & (track["t_s"] <= t1 + 1e-9)]
    return Scene(
        seed=int(seed),
        view=view,
        motion=motion,
        fps=fps,
        px_per_mm=cam.px_per_mm,
        nuisances=nz,
        camera=cam,
        waterline_px=cam.oy if view == "side" else None,
        body_length_mm=bl,
        truth=truth,
        metrics=truth_metrics(window, view, bl, hull_outline_mm(robot.hull.side) if view == "side" else None),
        motion_track=track,
        t0_s=float(t0),
    )


def scene_set(
    n: int = 30,
    seed: int = 0,
    *,
    n_frames: int = 40,
    max_size: tuple[int, int] = (480, 320),
    **overrides,
) -> list[Scene]:
    """``n`` short scenes, alternating side and top views, seeds ``seed .. seed + n - 1``.

    Examples
    --------
    >>> [s.view for s in scene_set(4, n_frames=3)]
    ['side', 'top', 'side', 'top']
    """
    return [random_scene(seed + i, VIEWS[i % 2], n_frames, max_size=max_size, **overrides) for i in range(n)]


# ---------------------------------------------------------------- rendering


def _shake(rng: np.random.Generator, n: int, fps: float, amp_px: float) -> np.ndarray:
    """Per-frame camera translation (px): two sinusoids per axis, bounded by ``amp_px``."""
    if amp_px <= 0:
        return np.zeros((n, 2))
    t = np.arange(n) / fps
    out = np.zeros((n, 2))
    for k in range(2):
        f = rng.uniform(2.0, 12.0, 2)
        ph = rng.uniform(0, 2 * math.pi, 2)
        out[:, k] = 0.6 * np.sin(2 * math.pi * f[0] * t + ph[0]) + 0.4 * np.sin(
            2 * math.pi * f[1] * t + ph[1]
        )
    return amp_px * out


def _texture(rng: np.random.Generator, shape: tuple[int, int], s: float) -> np.ndarray:
    """Zero-mean, unit-std stream-bed texture: pebbles 3–15 mm plus fine grain."""
    h, w = shape
    tex = np.zeros((h, w), np.float32)
    r_mm = 4.0
    n = int(min(6000, 1.2 * h * w / (math.pi * (r_mm * s) ** 2)))
    cx, cy = rng.uniform(0, w, n), rng.uniform(0, h, n)
    ax = np.maximum(rng.uniform(1.5, 7.5, n) * s, 1.0)
    ay = ax * rng.uniform(0.5, 1.0, n)
    ang = rng.uniform(0, 180, n)
    val = rng.normal(0, 1, n)
    for i in range(n):
        cv2.ellipse(
            tex,
            ((float(cx[i]), float(cy[i])), (float(2 * ax[i]), float(2 * ay[i])), float(ang[i])),
            float(val[i]),
            -1,
        )
    tex = cv2.GaussianBlur(tex, (0, 0), max(0.6, 0.4 * s)).astype(np.float32, copy=False)
    tex += 0.4 * cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 1.0)
    tex -= float(tex.mean())
    return tex / max(float(tex.std()), 1e-6)


def _patches(rng: np.random.Generator, shape: tuple[int, int], s: float, bl_mm: float, n: int) -> np.ndarray:
    """``n`` soft ellipses 1.2–3 body lengths across, alternately dark (−1) and bright (+1)."""
    h, w = shape
    out = np.zeros((h, w), np.float32)
    sign = float(rng.choice([-1, 1]))
    for _ in range(n):
        a = rng.uniform(0.6, 1.5) * bl_mm * s
        b = a * rng.uniform(0.5, 1.0)
        c = (float(rng.uniform(0.1, 0.9) * w), float(rng.uniform(0.1, 0.9) * h))
        cv2.ellipse(out, (c, (float(2 * a), float(2 * b)), float(rng.uniform(0, 180))), sign, -1)
        sign = -sign
    return cv2.GaussianBlur(out, (0, 0), max(1.0, 0.05 * bl_mm * s))


@dataclass
class _Mover:
    """A point thing moving at constant velocity (image px, px/s), drawn as a disc or polygon."""

    x: float
    y: float
    vx: float
    vy: float
    r: float
    value: float  # grey-level offset (signed) from the background
    kind: str
    polys: list[np.ndarray] = field(default_factory=list)  # shape about (0, 0), px; empty: a disc


def _distractor(
    rng, kind: str, w: int, h: int, s: float, bl: float, fps: float, n: int, contrast: float, robot_polys
) -> _Mover:
    """A passer-by of the wrong size or shape crossing the frame at constant velocity."""
    speed = rng.uniform(0.0, 400.0) * s  # px/s
    ang = rng.uniform(0, 2 * math.pi)
    if kind == "small_disc":
        d = rng.uniform(0.15, 0.4) * bl * s
        a, b = d / 2, d / 2
    elif kind == "large_disc":
        d = rng.uniform(1.6, 2.8) * bl * s
        a, b = d / 2, d / 2
    elif kind == "stick":
        a, b = rng.uniform(0.8, 1.6) * bl * s, rng.uniform(0.03, 0.08) * bl * s
    elif kind == "square":
        a = b = rng.uniform(0.35, 0.6) * bl * s
    th = np.linspace(0, 2 * math.pi, 48, endpoint=False)
    if kind in ("square", "stick"):
        polys = [np.array([[-a, -b], [a, -b], [a, b], [-a, b]], float)]
    elif kind == "scaled_robot":
        f = rng.uniform(0.4, 0.6) if rng.random() < 0.5 else rng.uniform(1.7, 2.5)
        polys = [p * [f * s, -f * s] for p in robot_polys]
        a = b = 0.5 * f * bl * s
    else:
        polys = [np.column_stack([a * np.cos(th), b * np.sin(th)])]
    rot = rng.uniform(0, 2 * math.pi)
    c, si = math.cos(rot), math.sin(rot)
    polys = [p @ np.array([[c, si], [-si, c]]) for p in polys]
    # start so that it crosses the middle of the frame during the scene
    dur = n / fps
    mx, my = rng.uniform(0.2, 0.8) * w, rng.uniform(0.2, 0.8) * h
    vx, vy = speed * math.cos(ang), speed * math.sin(ang)
    return _Mover(
        mx - vx * dur / 2, my - vy * dur / 2, vx, vy, max(a, b), contrast * rng.uniform(0.6, 1.3), kind, polys
    )


def _composite(
    frame: np.ndarray, cov: np.ndarray, corner: tuple[int, int], value: np.ndarray | float
) -> None:
    ph, pw = cov.shape
    if not (ph and pw):
        return
    x0, y0 = corner
    sl = (slice(y0, y0 + ph), slice(x0, x0 + pw))
    v = value[sl] if isinstance(value, np.ndarray) else value
    frame[sl] = frame[sl] * (1 - cov) + v * cov


def _line_coverage(
    pts_px: np.ndarray, width_px: float, shape: tuple[int, int]
) -> tuple[np.ndarray, tuple[int, int]]:
    """Anti-aliased coverage of a thick polyline (image px), 4× supersampled on its bounding patch."""
    h, w = shape
    ss = 4
    pad = width_px + 3
    x0 = int(max(math.floor(pts_px[:, 0].min() - pad), 0))
    y0 = int(max(math.floor(pts_px[:, 1].min() - pad), 0))
    x1 = int(min(math.ceil(pts_px[:, 0].max() + pad), w))
    y1 = int(min(math.ceil(pts_px[:, 1].max() + pad), h))
    if x1 <= x0 or y1 <= y0:
        return np.zeros((0, 0), np.float32), (0, 0)
    canvas = np.zeros(((y1 - y0) * ss, (x1 - x0) * ss), np.uint8)
    p = np.round(((pts_px - [x0, y0] + 0.5) * ss - 0.5) * 16).astype(np.int32)
    cv2.polylines(canvas, [p], False, 255, max(1, int(round(width_px * ss))), cv2.LINE_8, 4)
    cov = cv2.resize(canvas.astype(np.float32) / 255.0, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    return cov, (x0, y0)


def _truncate(pts: np.ndarray, length: float) -> np.ndarray:
    """The first ``length`` (same unit as the points) of a polyline.

    Examples
    --------
    >>> _truncate(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]), 15.0).tolist()
    [[0.0, 0.0], [10.0, 0.0], [10.0, 5.0]]
    """
    seg = np.hypot(*np.diff(pts, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if length >= cum[-1]:
        return pts
    i = int(np.searchsorted(cum, length, side="right"))  # length falls in segment i - 1
    u = (length - cum[i - 1]) / max(seg[i - 1], 1e-12)
    return np.vstack([pts[:i], pts[i - 1] + u * (pts[i] - pts[i - 1])])


def _border_anchor(p: np.ndarray, dir_deg: float, w: int, h: int) -> np.ndarray:
    """The point 20 px beyond the frame border on the ray from ``p`` (image px) at ``dir_deg`` (ccw, y up)."""
    d = np.array([math.cos(math.radians(dir_deg)), -math.sin(math.radians(dir_deg))])
    ts = []
    for k, (lo, hi) in enumerate(((-20.0, w + 19.0), (-20.0, h + 19.0))):
        if abs(d[k]) > 1e-9:
            ts.append(((hi if d[k] > 0 else lo) - p[k]) / d[k])
    return p + max(min(ts), 0.0) * d


def iter_frames(scene: Scene, robot: Robot | None = None) -> Iterator[np.ndarray]:
    """The scene's frames (uint8 grey, before the codec), one per truth row.

    Examples
    --------
    >>> sc = random_scene(2, view="side", n_frames=3, max_size=(320, 240))
    >>> frames = list(iter_frames(sc))
    >>> len(frames), frames[0].shape == (sc.camera.height, sc.camera.width)
    (3, True)
    """
    robot = robot or load_robot()
    nz, cam, view = scene.nuisances, scene.camera, scene.view
    w, h, s = cam.width, cam.height, cam.px_per_mm
    bl = scene.body_length_mm
    rng = np.random.default_rng([scene.seed, 1])
    vcol = "z_mm" if view == "side" else "y_mm"
    tr = scene.motion_track
    tt = tr["t_s"].to_numpy(float)
    cols = {c: tr[c].to_numpy(float) for c in ("x_mm", vcol, "angle_deg")}
    rud = tr["rudder_deg"].to_numpy(float) if "rudder_deg" in tr else None
    t_frames = scene.truth["t_s"].to_numpy(float) + scene.t0_s
    pol = -1.0 if nz.polarity == "dark" else 1.0

    # smooth background level (what the contrast is measured against)
    rows = np.arange(h, dtype=np.float32)[:, None]
    if view == "side":
        depth = np.clip((rows - cam.oy) / max(h - cam.oy, 1), 0, 1)
        level = np.where(rows >= cam.oy, 120.0 - 30.0 * depth, 170.0)
    else:
        level = np.full((h, 1), 130.0)
    smooth = (np.broadcast_to(level, (h, w)) + lighting_gradient(w, h, nz.gradient_gl)).astype(np.float32)
    robot_level = smooth + pol * nz.contrast_gl
    tether_level = smooth + pol * nz.contrast_gl * nz.tether_gain
    if nz.split_gl > 0:
        # a board of another brightness behind one part of the frame (a soft straight edge): the robot
        # keeps its grey level, so its polarity flips where it passes from one part to the other
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        a = math.radians(nz.split_dir_deg)
        d = (xx - w / 2) * math.cos(a) - (yy - h / 2) * math.sin(a)
        smooth = smooth + (nz.split_gl / 2 * np.tanh(d / 2.0)).astype(np.float32)

    # bed texture and patches on a larger canvas that drifts with the flow
    n = len(t_frames)
    fd = math.radians(nz.flow_dir_deg)
    vflow = np.array([math.cos(fd), -math.sin(fd)]) * nz.flow_px_frame
    pad = int(math.ceil(abs(vflow).max() * n)) + 4 if nz.flow_px_frame > 0 else 0
    bed = None
    if nz.texture_gl > 0 or nz.patches > 0:
        bh, bw = h + pad, w + pad
        bed = np.zeros((bh, bw), np.float32)
        if nz.texture_gl > 0:
            bed += nz.texture_gl * _texture(rng, (bh, bw), s)
        if nz.patches > 0:
            bed += nz.patch_gain * nz.contrast_gl * _patches(rng, (bh, bw), s, bl, nz.patches)
        if view == "side":  # the bed is under water; the air behind is a fainter scene
            air = np.zeros((bh, bw), np.float32)
            air[: max(int(cam.oy), 0)] = 1.0
            bed *= 1.0 - 0.5 * air
    start = np.where(vflow > 0, pad - 2, 2).astype(float) if pad else np.zeros(2)

    # polygons of the robot (cached per rudder angle)
    cache: dict[float, list[np.ndarray]] = {}

    # a side-view robot swimming toward -x is seen from its other side: mirrored, top still up
    mirror = view == "side" and float(np.cos(np.radians(cols["angle_deg"][0]))) < 0

    def polys(r: float) -> list[np.ndarray]:
        key = round(r, 1)
        if key not in cache:
            ps = silhouette_mm(robot, view, rudder_deg=key)
            cache[key] = [p * [1.0, -1.0] for p in ps] if mirror else ps
        return cache[key]

    tail_x = robot.thrusters.x_mm - robot.rudder.length_mm
    n_sub = max(1, nz.blur_subframes)
    offsets = (np.linspace(-0.5, 0.5, n_sub) if n_sub > 1 else np.zeros(1)) * nz.exposure / scene.fps

    def at(ts: np.ndarray):
        ts = np.clip(ts, tt[0], tt[-1])
        x = np.interp(ts, tt, cols["x_mm"])
        v = np.interp(ts, tt, cols[vcol])
        a = np.interp(ts, tt, cols["angle_deg"])
        r = np.interp(ts, tt, rud) if rud is not None else np.zeros_like(ts)
        return x, v, a, r

    def tail_px(ts: np.ndarray) -> np.ndarray:
        x, v, a, _ = at(ts)
        ar = np.radians(a)
        px, py = cam.to_px(x + tail_x * np.cos(ar), v + tail_x * np.sin(ar))
        return np.column_stack([px, py])

    # tether anchor: beyond the border, seen from the tail's mean position
    anchor = None
    if nz.tether_mm > 0:
        anchor = _border_anchor(tail_px(t_frames).mean(axis=0), nz.tether_dir_deg, w, h)

    # particles, glare, movers
    parts = splash_particles(tt, cols["x_mm"], cols[vcol], rng) if (view == "side" and nz.splash) else []
    movers: list[_Mover] = []
    for _ in range(nz.distractors):
        kind = str(rng.choice(DISTRACTORS))
        movers.append(
            _distractor(
                rng, kind, w, h, s, bl, scene.fps, n, pol * nz.contrast_gl, silhouette_mm(robot, view)
            )
        )
    specks = []
    for _ in range(nz.debris):
        v = vflow * scene.fps if nz.flow_px_frame > 0 else rng.normal(0, 30.0 * s, 2)
        specks.append(
            _Mover(
                rng.uniform(0, w),
                rng.uniform(0, h),
                float(v[0]),
                float(v[1]),
                max(0.6, rng.uniform(0.5, 2.0) * s),
                -rng.uniform(20, 70),
                "speck",
            )
        )
    bubbles = []
    for _ in range(nz.bubbles):
        if view == "side":
            y = rng.uniform(max(cam.oy, 0), h)
            vy = -rng.uniform(80, 250) * s
        else:
            y, vy = rng.uniform(0, h), rng.normal(0, 20.0 * s)
        bubbles.append(
            _Mover(
                rng.uniform(0, w),
                y,
                float(rng.normal(0, 10.0 * s)),
                float(vy),
                max(0.8, rng.uniform(0.5, 2.5) * s),
                rng.uniform(40, 90),
                "bubble",
            )
        )
    glares = []
    for _ in range(nz.glare):
        y = cam.oy + rng.normal(0, 5 * s) if (view == "side" and rng.random() < 0.5) else rng.uniform(0, h)
        glares.append(
            _Mover(
                rng.uniform(0, w),
                float(y),
                float(rng.normal(0, 15 * s)),
                0.0,
                max(1.5, rng.uniform(2, 10) * s),
                rng.uniform(40, 140),
                "glare",
            )
        )
    ys_c, xs_c = np.mgrid[0 : h // 4 + 1, 0 : w // 4 + 1].astype(np.float32) * 4.0
    phase = rng.uniform(0, 2 * math.pi)
    shake = scene.truth[["shake_x_px", "shake_y_px"]].to_numpy(float)
    one = 16
    for k, tf in enumerate(t_frames):
        frame = smooth.copy()
        if bed is not None:
            o = start - vflow * k
            m = np.array([[1.0, 0.0, o[0]], [0.0, 1.0, o[1]]])
            frame += cv2.warpAffine(
                bed, m, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REFLECT
            )
        dt_s = k / scene.fps
        for mv in movers:
            cov, corner = coverage(
                [[p + [mv.x + mv.vx * dt_s, mv.y + mv.vy * dt_s] for p in mv.polys]], (h, w)
            )
            _composite(frame, cov, corner, smooth + mv.value)
        if anchor is not None:
            if view == "top" and nz.tether_trail_mm > 0:
                # the tail's past path (a path-following tether), then straight to the anchor
                hist_t = tf - np.linspace(0.0, nz.tether_trail_mm / 50.0, 200)
                hist = tail_px(hist_t)
                seg = np.hypot(*np.diff(hist, axis=0).T)
                keep = int(np.searchsorted(np.cumsum(seg), nz.tether_trail_mm * s)) + 2
                pts = hist[:keep]
            else:
                pts = tail_px(np.array([tf]))
            pts = np.vstack(
                [pts, _border_anchor(pts[-1], nz.tether_dir_deg, w, h) if view == "top" else anchor]
            )
            if nz.tether_length_mm > 0:
                pts = _truncate(pts, nz.tether_length_mm * s)
            cov, corner = _line_coverage(pts, nz.tether_mm * s, (h, w))
            _composite(frame, cov, corner, tether_level)
        x, v, a, r = at(tf + offsets)
        if n_sub > 1:
            # sub-exposures closer than 0.5 px apart (tip of the body included) change nothing visible
            move_px = s * (np.hypot(np.ptp(x), np.ptp(v)) + 0.5 * bl * np.radians(np.ptp(a)))
            k_sub = int(min(n_sub, 1 + math.ceil(move_px / 0.5)))
            if k_sub < n_sub:
                x, v, a, r = at(
                    tf + np.linspace(offsets[0], offsets[-1], k_sub) if k_sub > 1 else np.array([tf])
                )
        poses = [
            pose_polygons(polys(float(r[i])), float(x[i]), float(v[i]), float(a[i]), cam)
            for i in range(len(x))
        ]
        cov, corner = coverage(poses, (h, w))
        _composite(frame, cov, corner, robot_level)
        if parts:
            draw_particles(frame, parts, tf, cam)
        if view == "side" and nz.meniscus:
            draw_meniscus(frame, cam, cov, corner, rng)
        for sp in specks + bubbles:
            cx, cy = sp.x + sp.vx * dt_s, sp.y + sp.vy * dt_s
            if sp.kind == "bubble" and view == "side" and cy < cam.oy:
                continue
            cxw, cyw = cx % w, cy % h
            thick = -1 if sp.kind == "speck" else max(1, int(round(0.4 * sp.r)))
            ctr = (int(round(cxw * one)), int(round(cyw * one)))
            base_v = float(smooth[int(cyw) % h, int(cxw) % w])
            cv2.circle(frame, ctr, int(round(sp.r * one)), base_v + sp.value, thick, cv2.LINE_AA, 4)
        for gl in glares:
            gx, gy = (gl.x + gl.vx * dt_s) % w, gl.y
            sig = gl.r
            x0, x1 = int(max(gx - 3 * sig, 0)), int(min(gx + 3 * sig + 1, w))
            y0, y1 = int(max(gy - 3 * sig, 0)), int(min(gy + 3 * sig + 1, h))
            if x1 > x0 and y1 > y0:
                yy, xx = np.mgrid[y0:y1, x0:x1]
                tw = 0.7 + 0.3 * math.sin(2 * math.pi * 9.0 * tf + gl.x)
                frame[y0:y1, x0:x1] += (gl.value * tw) * np.exp(
                    -((xx - gx) ** 2 + (yy - gy) ** 2) / (2 * sig * sig)
                ).astype(np.float32)
        if nz.flicker > 0:
            frame *= 1.0 + nz.flicker * math.sin(2 * math.pi * k / nz.flicker_period_frames + phase)
        if view == "top" and nz.caustics > 0:
            frame *= caustics_gain(xs_c, ys_c, tf, nz.caustics, (w, h))
        if nz.shake_px > 0:
            m = np.array([[1.0, 0.0, -shake[k, 0]], [0.0, 1.0, -shake[k, 1]]])
            frame = cv2.warpAffine(
                frame,
                m,
                (w, h),
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_REPLICATE,
            )
        if nz.defocus_px > 0:
            frame = cv2.GaussianBlur(frame, (0, 0), nz.defocus_px)
        if nz.noise_gl > 0:
            frame += rng.normal(0.0, nz.noise_gl, frame.shape).astype(np.float32)
        yield np.clip(frame + 0.5, 0, 255).astype(np.uint8)


def render_scene(scene: Scene, path: str | Path, robot: Robot | None = None) -> Scene:
    """Write the scene's video (its codec; a directory gets ``scene_<seed>_<view>.<ext>``) and truth files.

    Next to the video: ``<stem>_truth.csv`` (the truth table) and ``<stem>_truth.json``
    (:meth:`Scene.describe`, the camera, the expected metrics). Returns the scene with
    ``path`` set.

    Examples
    --------
    >>> import tempfile
    >>> sc = render_scene(random_scene(4, view="top", n_frames=3, max_size=(320, 240)), tempfile.mkdtemp())
    >>> sc.path.suffix == sc.suffix, sc.path.exists()
    (True, True)
    """
    path = Path(path)
    if path.is_dir():
        path = path / f"scene_{scene.seed}_{scene.view}{scene.suffix}"
    if path.suffix.lower() != scene.suffix:
        raise InputError(
            f"{path}: expected a {scene.suffix} file for codec {scene.nuisances.codec}, found {path.suffix!r}"
        )
    video = VideoFile(path, scene.fps, scene.size, scene.nuisances.quality)
    ok = False
    try:
        for frame in iter_frames(scene, robot):
            video.write(frame)
        ok = True
    finally:
        video.close(ok)
    stem = path.with_suffix("")
    with atomic_path(Path(f"{stem}_truth.csv")) as tmp:
        scene.truth.to_csv(tmp, index=False, float_format="%.5f")
    cam = scene.camera
    write_json(
        Path(f"{stem}_truth.json"),
        {
            **scene.describe(),
            "origin_px": [cam.ox, cam.oy],
            "body_length_mm": scene.body_length_mm,
            "metrics": scene.metrics,
        },
    )
    return replace(scene, path=path)
