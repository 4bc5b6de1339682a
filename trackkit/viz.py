"""Rerun recording (.rrd) of a tracked video: frames, reference point, outline, scalar series.

Entities: ``video/frame`` (JPEG-encoded frames, every frame up to
:data:`MAX_FRAMES`, then evenly spaced ones), ``video/reference_point``,
``video/axis`` (nose direction), ``video/outline`` (robot silhouette at the measured
pose), and the series ``series/speed_bl_s`` and ``series/<rate>`` on the ``time``
timeline (seconds from the first frame).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from trackkit.atomic import atomic_path

MAX_FRAMES = 400


def write_rrd(result, video: str | Path, path: str | Path, *, robot=None) -> Path:
    """Write the recording to ``path`` (atomically) and return it."""
    import cv2
    import rerun as rr

    from trackkit.vision.silhouette import silhouette_mm
    from trackkit.vision.source import opencv_path

    d = result.trial.data
    t = d["t_s"].to_numpy(float)
    by_frame = {int(f): i for i, f in enumerate(d["frame"].to_numpy())}
    keep_every = max(1, int(math.ceil(len(d) / MAX_FRAMES)))
    polys = (
        silhouette_mm(robot, result.info.view)
        if (robot is not None and result.info.target == "robot" and result.info.px_per_mm)
        else []
    )
    scale = result.info.px_per_mm
    with atomic_path(path) as tmp:
        rec = rr.RecordingStream(application_id="trackkit_track")
        rec.save(str(tmp))
        cap = cv2.VideoCapture(str(opencv_path(video)))
        k = 0
        try:
            while True:
                ok, img = cap.read()
                if not ok:
                    break
                i = by_frame.get(k)
                if i is not None and (i % keep_every == 0):
                    rec.set_time("time", duration=float(t[i]))
                    okj, jpg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 80])
                    if okj:
                        rec.log(
                            "video/frame", rr.EncodedImage(contents=jpg.tobytes(), media_type="image/jpeg")
                        )
                    if d["flag"].iat[i] != "lost":
                        x, y = float(d["x_px"].iat[i]), float(d["y_px"].iat[i])
                        a = math.radians(float(d["angle_deg"].iat[i]))
                        rec.log("video/reference_point", rr.Points2D([[x, y]], radii=3.0))
                        L = 0.5 * (result.info.body_length_px or 40.0)
                        rec.log(
                            "video/axis",
                            rr.LineStrips2D([[[x, y], [x + L * math.cos(a), y - L * math.sin(a)]]]),
                        )
                        if polys:
                            c, s = math.cos(a), math.sin(a)
                            strips = []
                            for p in polys:
                                px = x + scale * (c * p[:, 0] - s * p[:, 1])
                                py = y - scale * (s * p[:, 0] + c * p[:, 1])
                                strips.append(np.vstack([np.column_stack([px, py]), [[px[0], py[0]]]]))
                            rec.log("video/outline", rr.LineStrips2D(strips))
                k += 1
        finally:
            cap.release()
        times = rr.TimeColumn("time", duration=t)
        rate = "pitch_rate_deg_s" if result.info.view == "side" else "turn_rate_deg_s"
        for name in ("speed_bl_s", rate):
            if name in d:
                vals = d[name].to_numpy(float)
                rec.log(f"series/{name}", rr.SeriesLines(names=name), static=True)
                rec.send_columns(f"series/{name}", indexes=[times], columns=rr.Scalars.columns(scalars=vals))
        rec.flush()
        rec.disconnect()
    return Path(path)
