"""Quiet third-party libraries: only trackkit's own messages reach the user.

Two sources of noise are silenced here, in one place:

- OpenCV's log (``[ WARN:0@0.1] global cap_ffmpeg_impl.hpp … retrieveFrame
  Unknown/unsupported picture format``) and FFmpeg's own log. The environment
  variables are set before ``cv2`` is first imported (``import trackkit`` does
  it), and the log level is also set at run time if ``cv2`` is already loaded.
  A value the user has set in the environment is kept.
- numpy's ``RuntimeWarning`` (``invalid value encountered in divide``, ``Mean of
  empty slice``): trackkit measures and reports the quality of its results
  itself (NaN metrics, ``warnings`` lists in the results), so these carry no
  extra information for the user.

The CLI calls :func:`quiet_process` once at start-up (it owns the process);
the Python API runs each call inside :func:`quiet` so that a caller's own
warning filters are left as they were.

Examples
--------
>>> import warnings, numpy as np
>>> with warnings.catch_warnings():
...     warnings.simplefilter("error")
...     with quiet():
...         value = np.float64(0.0) / np.float64(0.0)
>>> bool(np.isnan(value))
True
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings
from collections.abc import Iterator

_ENV = {
    "OPENCV_LOG_LEVEL": "ERROR",  # OpenCV's own log: errors only
    "OPENCV_FFMPEG_LOGLEVEL": "-8",  # FFmpeg's AV_LOG_QUIET
    "OPENCV_VIDEOIO_DEBUG": "0",
}


def silence_opencv() -> None:
    """Silence OpenCV's and FFmpeg's logs (environment, and ``cv2`` if already imported).

    Examples
    --------
    >>> silence_opencv()
    >>> "OPENCV_FFMPEG_LOGLEVEL" in os.environ
    True
    """
    for key, value in _ENV.items():
        if not os.environ.get(key):  # unset or empty; a user's own setting is kept
            os.environ[key] = value
    cv2 = sys.modules.get("cv2")
    if cv2 is not None and os.environ["OPENCV_LOG_LEVEL"] == _ENV["OPENCV_LOG_LEVEL"]:
        with contextlib.suppress(AttributeError):
            cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)


def _ignore_library_warnings() -> None:
    warnings.filterwarnings("ignore", category=RuntimeWarning)


def quiet_process() -> None:
    """Silence third-party noise for the whole process (the CLI's start-up)."""
    silence_opencv()
    _ignore_library_warnings()


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Run a block with OpenCV silenced and numpy's RuntimeWarnings ignored.

    The caller's warning filters are restored afterwards.
    """
    silence_opencv()
    with warnings.catch_warnings():
        _ignore_library_warnings()
        yield


__all__ = ["quiet", "quiet_process", "silence_opencv"]
