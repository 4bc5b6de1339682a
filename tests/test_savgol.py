"""The numpy Savitzky–Golay of trackkit.analysis.kinematics equals scipy.signal.savgol_filter (mode="interp").

kinematics avoids importing scipy.signal (about 0.8 s of a fresh ``trackkit track``
process); this checks that nothing changed: every window, order and derivative the
smoother allows, on random walks, to 1e-9 of the signal's scale (the default 9-sample
cubic agrees to ~1e-14), and a polynomial of the fit's degree is reproduced exactly.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_filter

from trackkit.analysis.kinematics import Smoother, _savgol_uniform, smooth_series


@pytest.mark.parametrize("window", [3, 5, 9, 15, 31])
def test_equals_scipy_savgol_interp(window: int) -> None:
    rng = np.random.default_rng(window)
    for order in range(0, min(6, window)):
        for deriv in range(0, min(3, order + 1)):
            for n in (window, window + 1, 57, 300):
                y = rng.normal(size=n).cumsum() * 50.0
                want = savgol_filter(y, window, order, deriv=deriv, delta=0.004, mode="interp")
                got = _savgol_uniform(y, window, order, deriv, 0.004)
                scale = np.abs(want).max()
                assert np.abs(got - want).max() <= 1e-9 * scale, (window, order, deriv, n)


def test_default_smoother_matches_scipy_closely() -> None:
    t = np.arange(400) / 240.0
    y = np.random.default_rng(3).normal(size=400).cumsum()
    for deriv in (0, 1, 2):
        want = savgol_filter(y, 9, 3, deriv=deriv, delta=1 / 240.0, mode="interp")
        got = smooth_series(t, y, smoother=Smoother(window=9, polyorder=3), deriv=deriv)
        assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()


def test_reproduces_its_polynomial_degree() -> None:
    t = np.arange(301) * 0.004
    c = [0.3, -2.0, 5.0, 1.0, -4.0, 2.0]
    y = sum(ci * t**i for i, ci in enumerate(c))
    dy = sum(i * ci * t ** (i - 1) for i, ci in enumerate(c) if i)
    got = _savgol_uniform(y, 31, 5, 1, 0.004)
    assert np.abs(got - dy).max() <= 1e-10 * np.abs(dy).max()
