"""The result of one simulated run (:class:`SimResult`) and the telemetry log's fields.

Its own module, below :mod:`sim2d.runner` (which makes results) and
:mod:`sim2d.render` / :mod:`sim2d.plane` (which draw or make them), so that
none of them imports another in a circle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import pandas as pd

from trackkit.config import Protocol, Robot
from trackkit.trial import Trial

if TYPE_CHECKING:
    from trackkit.analysis.leap import SideMetrics
    from trackkit.analysis.swim import TopMetrics

TELEMETRY_FIELDS = (
    "t_ms", "ax", "ay", "az", "gx", "gy", "gz", "pwm_top", "pwm_bot", "pwm_rud",
    "phase", "pitch_est", "pitch_ref", "u",
)  # fmt: skip


@dataclass
class SimResult:
    """Everything one simulated run produced.

    Attributes
    ----------
    track : Trial
        Side view (``source="sim"``): ``t_s, x_mm, z_mm, pitch_deg, vx_m_s, vz_m_s,
        speed_m_s, speed_bl_s, pitch_rate_deg_s, phase, com_x_mm, com_z_mm,
        submerged_frac, thrust_top_gf, thrust_bot_gf, duty_top_pct, duty_bot_pct``.
    telemetry : DataFrame
        The 14-field log (:data:`TELEMETRY_FIELDS`), raw counts.
    metrics : SideMetrics, TopMetrics or None
        :func:`trackkit.analysis.leap.leap_metrics` of the track (a top-view run:
        :func:`trackkit.analysis.swim.swim_metrics`; None when not computed); read
        like a dict, its definitions are ``metrics.definitions``.
    events : dict
        First time (s) of each event (``surface_exit_s``, ...), ``phases``
        (``[[name, start_s], ...]``), ``phase_ends`` (``[[name, event, t_s], ...]``
        for phases ended by their event), ``timeouts`` (phases that timed out) and
        ``end_s``.
    truth : dict
        Simulator-only figures (see :func:`truth_figures`).
    """

    track: Trial
    telemetry: pd.DataFrame
    metrics: SideMetrics | TopMetrics | None
    events: dict[str, Any]
    truth: dict[str, Any]
    protocol: Protocol
    robot: Robot
    seed: int = 0
    settings: dict[str, Any] = field(default_factory=dict)
