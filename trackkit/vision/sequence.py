"""Image sequences as a frame source: a glob (``frames/*.png``) or a ``%0Nd`` pattern.

:class:`ImageSequence` streams grey frames like :class:`trackkit.vision.source.VideoSource`
(same attributes and methods the tracker uses); an image sequence has no
container, so its frame rate must be given (``--fps``). :func:`open_source`
picks the right one for a path.
"""

from __future__ import annotations

import glob
import re
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from trackkit.errors import InputError

#: File name endings read as images.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".pgm", ".ppm")
_PRINTF = re.compile(r"%0?(\d*)d")


def is_image_sequence(pattern: str | Path) -> bool:
    """Whether ``pattern`` names an image sequence (a ``%0Nd`` pattern or a glob of images).

    Examples
    --------
    >>> is_image_sequence("shots/img_%04d.png"), is_image_sequence("run/*.tif"), is_image_sequence("a.mp4")
    (True, True, False)
    """
    text = str(pattern)
    if not text.lower().endswith(IMAGE_SUFFIXES):
        return False
    return bool(_PRINTF.search(text)) or any(ch in text for ch in "*?[")


def sequence_files(pattern: str | Path) -> list[Path]:
    """The files of a sequence, in frame order (``%0Nd``: counting up from the first that exists).

    Examples
    --------
    >>> sequence_files("/nonexistent/img_%04d.png")
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: /nonexistent/img_%04d.png: expected image files, found none
    """
    text = str(pattern)
    if _PRINTF.search(text):
        files: list[Path] = []
        first = next((i for i in range(0, 2) if Path(text % i).is_file()), None)
        if first is not None:
            i = first
            while Path(text % i).is_file():
                files.append(Path(text % i))
                i += 1
    else:
        files = [Path(p) for p in sorted(glob.glob(text))]
    if not files:
        raise InputError(f"{text}: expected image files, found none")
    return files


class ImageSequence:
    """Grey frames from image files (see the module notes).

    Examples
    --------
    >>> ImageSequence("/nonexistent/*.png", fps=100.0)
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: /nonexistent/*.png: expected image files, found none
    """

    def __init__(
        self, pattern: str | Path, *, fps: float | None = None, start: int = 0, end: int | None = None
    ) -> None:
        self.path = Path(pattern)
        self.files = sequence_files(pattern)
        if fps is None:
            raise InputError(
                "expected a frame rate for an image sequence, found none (no container)",
                param="fps",
                where=str(pattern),
            )
        if not fps > 0:
            raise InputError(f"expected a positive frame rate, found {fps}", param="fps")
        if start < 0 or (end is not None and end <= start):
            raise InputError(f"expected 0 <= start < end, found {start}, {end}", param="start")
        first = self._read(0)
        self.height, self.width = first.shape
        self.fps, self.fps_from = float(fps), "--fps"
        self.container_fps = 0.0
        self.container_frames = len(self.files)
        self.start, self.end = start, end
        self.warnings: list[str] = []
        self.frames_read = 0
        self.timestamps_ms: list[float] = []

    def _read(self, i: int) -> np.ndarray:
        img = cv2.imread(str(self.files[i]), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise InputError(f"{self.files[i]}: expected an image OpenCV can read, found none")
        return img

    def frames(self, queue_size: int | None = None) -> Iterator[tuple[int, np.ndarray]]:
        """Yield ``(frame_index, grey uint8 image)`` for the selected frames.

        Examples
        --------
        >>> import tempfile
        >>> d = Path(tempfile.mkdtemp())
        >>> for i in range(3):
        ...     _ = cv2.imwrite(str(d / f"f{i:02d}.png"), np.full((4, 6), 10 * i, np.uint8))
        >>> [(k, int(g[0, 0])) for k, g in ImageSequence(d / "f%02d.png", fps=50.0).frames()]
        [(0, 0), (1, 10), (2, 20)]
        """
        stop = len(self.files) if self.end is None else min(self.end, len(self.files))
        n = 0
        for k in range(self.start, stop):
            img = self._read(k)
            if img.shape != (self.height, self.width):
                raise InputError(
                    f"{self.files[k]}: expected a {self.width}x{self.height} image like the first, "
                    f"found {img.shape[1]}x{img.shape[0]}"
                )
            n += 1
            yield k, img
        self.frames_read = n

    def times_s(self, frame_idx: np.ndarray) -> tuple[np.ndarray, str]:
        """Times of the given frames from the first selected frame, s, and where they came from."""
        idx = np.asarray(frame_idx, dtype=float)
        return (idx - self.start) / self.fps, f"frame index / {self.fps:g} fps (--fps)"


def open_source(path: str | Path, *, fps: float | None = None, start: int = 0, end: int | None = None):
    """An :class:`ImageSequence` for a sequence pattern, else a :class:`~trackkit.vision.source.VideoSource`.

    Examples
    --------
    >>> type(open_source("/nonexistent.mp4"))
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: /nonexistent.mp4: expected a readable video file, found nothing there
    """
    if is_image_sequence(path):
        return ImageSequence(path, fps=fps, start=start, end=end)
    from trackkit.vision.source import VideoSource

    return VideoSource(path, fps=fps, start=start, end=end)
