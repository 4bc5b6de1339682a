"""Reading video: open and validate, stream grey frames from a decoder process, frame timing.

Frames are decoded in a child process into a small shared-memory ring (decoding
and tracking overlap on two cores without sharing an interpreter lock),
converted to grey there, and handed out one at a time: memory stays bounded
whatever the video length.

Luma fast path: the tracker needs only brightness, so where the container's
pixel format is planar YUV (mp4v, H.264, MJPG, most FFV1 files) the reader asks
FFmpeg for the decoded frame without its YUV -> BGR conversion and takes the Y
plane as the grey image. That is ``cvtColor(BGR2GRAY)`` of the converted frame in
video range (16..235 instead of 0..255; checked on the first frame when the video
is opened; any other format falls back to BGR + cvtColor). The tracker's
thresholds follow the measured noise and contrast, so the range does not matter,
and the path skips the costliest part of a plain ``read()``. The decoder runs one thread,
so decoding and tracking each keep a core of a 2-core machine.

Start-up: :func:`prefetch` opens a video and starts its decoder process at once, so
a fresh ``trackkit track`` process decodes its first frames while it is still
importing the tracker (pandas and the rest); the :class:`VideoSource` that later asks
for the same frames takes that decoder over, and the probe of the file (first frame,
luma check) is not repeated.

Timing: the container's per-frame timestamps (``CAP_PROP_POS_MSEC``) when they
are strictly increasing, else ``frame / fps`` with the container's fps; a given
``fps`` overrides both. Warnings (collected in :attr:`VideoSource.warnings`):
duplicated consecutive frames, and a frame count that differs from the
container's.
"""

from __future__ import annotations

import atexit
import multiprocessing as mp
import os
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Iterator
from multiprocessing import shared_memory
from pathlib import Path

import cv2
import numpy as np

from trackkit.errors import InputError
from trackkit.procs import die_with_parent


class VideoSource:
    """A video file opened for streaming.

    Parameters
    ----------
    path : path-like
        Any file OpenCV's FFmpeg backend reads.
    fps : float, optional
        Frame rate to use instead of the container's.
    start, end : int, optional
        First frame and the frame after the last (0-based, ``end`` exclusive).

    Examples
    --------
    >>> VideoSource("/nonexistent.mp4")
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: /nonexistent.mp4: expected a readable video file, found nothing there
    """

    def __init__(
        self, path: str | Path, *, fps: float | None = None, start: int = 0, end: int | None = None
    ) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise InputError(f"{self.path}: expected a readable video file, found nothing there")
        if not os.access(self.path, os.R_OK):
            raise InputError(f"{self.path}: expected a readable video file, found no read permission")
        self.cv_path = opencv_path(self.path)
        self.width, self.height, self.container_fps, self.container_frames, self.luma = _probe(
            self.path, self.cv_path
        )
        if fps is not None and not fps > 0:
            raise InputError(f"expected a positive frame rate, found {fps}", param="fps")
        if fps is None and not self.container_fps > 0:
            raise InputError(
                "expected a frame rate in the container, found none (give the frame rate)",
                param="fps",
                where=str(self.path),
            )
        self.fps = float(fps) if fps is not None else self.container_fps
        self.fps_from = "--fps" if fps is not None else "container"
        if start < 0 or (end is not None and end <= start):
            raise InputError(f"expected 0 <= start < end, found {start}, {end}", param="start")
        self.start, self.end = start, end
        self.warnings: list[str] = []
        self.frames_read = 0
        self.timestamps_ms: list[float] = []

    def frames(self, queue_size: int | None = None) -> Iterator[tuple[int, np.ndarray]]:
        """Yield ``(frame_index, grey uint8 image)`` for the selected frames, decoded in a child process.

        The decoder process writes grey frames into a shared-memory ring of
        ``queue_size`` slots (default: 64 MB of grey frames, 8 to 64 slots; a decoder
        started by :func:`prefetch` for the same frames is taken over instead) and runs
        ahead by at most that many frames; each yielded image is the caller's own
        copy. A process rather than a thread, so decoding and tracking do not take
        turns on the interpreter lock; a single-producer single-consumer ring with
        two counters, so no message is pickled per frame.
        """
        started = _PREFETCHED.pop(self._decoder_key(), None) if queue_size is None else None
        slots = queue_size or _slots(self.width, self.height, 64 << 20, 64)
        ring, proc = started or self._start_decoder(slots)
        stamps: list[float] = []
        n = 0
        dups: list[int] = []
        try:
            for k, gray, dup, stamp in ring.consume(proc):
                stamps.append(stamp)
                if dup:
                    dups.append(k)
                n += 1
                yield k, gray
        finally:
            _stop_decoder(ring, proc)
        if ring.error:
            raise InputError(f"{self.path}: expected a decodable video, found a decoder error ({ring.error})")
        self.frames_read = n
        self.timestamps_ms = stamps
        if dups:
            self.warnings.append(
                f"{len(dups)} duplicated frame(s) (identical to the previous one), first at frame {dups[0]}"
            )
        expected = self.container_frames - self.start if self.end is None else None
        if self.end is not None:
            expected = min(self.end, self.container_frames or self.end) - self.start
        if self.container_frames and expected is not None and n != expected:
            self.warnings.append(f"read {n} frames, the container says {expected}")

    def _decoder_key(self) -> tuple:
        """What identifies this source's decoded frames: the file (and its version) and the range."""
        try:
            st = self.path.stat()
        except OSError:
            return (str(self.path), None)
        return (str(self.path.resolve()), st.st_mtime_ns, st.st_size, self.start, self.end)

    def _start_decoder(self, slots: int):
        """A decoder process writing this source's selected frames into a new ring of ``slots`` frames."""
        ring = _Ring(slots, (self.height, self.width))
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context("spawn")
        proc = ctx.Process(
            target=_decode_into_ring,
            args=(str(self.cv_path), self.luma, self.start, self.end, ring.name, slots, ring.shape),
            daemon=True,
        )
        proc.start()
        return ring, proc

    def times_s(self, frame_idx: np.ndarray) -> tuple[np.ndarray, str]:
        """Times of the given frames from the first selected frame, s, and where they came from."""
        idx = np.asarray(frame_idx, dtype=float)
        if self.fps_from == "container" and len(self.timestamps_ms) == self.frames_read > 1:
            ts = np.asarray(self.timestamps_ms) / 1000.0
            if np.all(np.diff(ts) > 0):
                k = (idx - self.start).astype(int)
                return ts[k] - ts[0], "container timestamps"
        return (idx - self.start) / self.fps, f"frame index / {self.fps:g} fps ({self.fps_from})"


#: Bytes of grey frames a prefetched decoder may run ahead by (the tracker holds up to
#: :data:`trackkit.vision.background.BUFFER_BYTES` of leading frames for its background anyway).
PREFETCH_BYTES = 128 << 20

_PREFETCHED: dict[tuple, tuple] = {}
_PROBES: dict[tuple, tuple[int, int, float, int, bool]] = {}


def prefetch(path: str | Path, *, start: int = 0, end: int | None = None) -> bool:
    """Open ``path`` and start decoding its frames ``start..end`` now, for a :class:`VideoSource` made later.

    The decoder runs ahead by up to :data:`PREFETCH_BYTES` of frames while the caller
    goes on (imports, set-up); the first :meth:`VideoSource.frames` over the same file
    and range takes it over. Anything that is not a readable video is left for that
    source to report: this returns False and starts nothing. A decoder nobody took over
    is stopped when the process exits, or by the next call: one prefetched decoder at a
    time, so a long-lived process (a test session, a notebook) whose commands ended before
    reading their video (bad input) never holds more than one idle ring.

    Examples
    --------
    >>> prefetch("/nonexistent.mp4")
    False
    """
    try:
        src = VideoSource(path, fps=1.0, start=start, end=end)  # the frame rate plays no part in decoding
        key = src._decoder_key()
    except (InputError, OSError):
        _stop_prefetched()
        return False
    for stale in [k for k in _PREFETCHED if k != key]:
        _stop_decoder(*_PREFETCHED.pop(stale))
    if key not in _PREFETCHED:
        if not _PREFETCHED:
            atexit.register(_stop_prefetched)
        _PREFETCHED[key] = src._start_decoder(_slots(src.width, src.height, PREFETCH_BYTES, 256))
    return True


def _stop_decoder(ring: _Ring, proc) -> None:
    """Stop a decoder process (terminated after 5 s) and unlink its ring's shared memory."""
    ring.stop()
    proc.join(timeout=5.0)
    if proc.is_alive():
        proc.terminate()
        proc.join()
    ring.release(unlink=True)


def _stop_prefetched() -> None:
    while _PREFETCHED:
        _stop_decoder(*_PREFETCHED.popitem()[1])


def _slots(width: int, height: int, nbytes: int, most: int) -> int:
    """Ring slots for ``nbytes`` of grey frames (8 to ``most``)."""
    return int(min(most, max(8, nbytes // max(width * height, 1))))


def _probe(path: Path, cv_path: Path) -> tuple[int, int, float, int, bool]:
    """Width, height, container fps and frame count, and whether the luma path applies (cached per file)."""
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    if key in _PROBES:
        return _PROBES[key]
    cap = cv2.VideoCapture(str(cv_path))
    ok, first = cap.read() if cap.isOpened() else (False, None)
    if not ok or first is None:
        cap.release()
        raise InputError(f"{path}: expected a video OpenCV can decode, found no readable frame")
    if first.dtype != np.uint8 or first.ndim not in (2, 3):
        cap.release()
        raise InputError(
            f"{path}: expected 8-bit grey or colour frames, found {first.dtype} frames of shape "
            f"{first.shape} (convert the video to 8 bits)"
        )
    fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
    frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    cap.release()
    _PROBES[key] = (int(first.shape[1]), int(first.shape[0]), fps, frames, _probe_luma(cv_path, first))
    return _PROBES[key]


_LINKS: dict[str, Path] = {}


def opencv_path(path: str | Path) -> Path:
    """A path OpenCV can open for ``path``: itself, or for a name that is not UTF-8 an ASCII symlink to it.

    OpenCV takes file names as UTF-8 C strings; a name that is not valid UTF-8
    (Python holds its bytes as surrogate escapes) crashes its FFmpeg backend. Such
    a file is opened through a link in a private temporary folder, removed when
    the process exits.

    Examples
    --------
    >>> opencv_path("clip.mp4")
    PosixPath('clip.mp4')
    """
    path = Path(path)
    try:
        str(path).encode("utf-8")
        return path
    except UnicodeEncodeError:
        pass
    key = os.fsencode(path.resolve()).hex()
    if key not in _LINKS:
        folder = Path(tempfile.mkdtemp(prefix="trackkit-"))
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
        suffix = "".join(c for c in path.suffix if c.isascii() and (c.isalnum() or c == "."))
        link = folder / f"video{suffix}"
        link.symlink_to(path.resolve())
        _LINKS[key] = link
    return _LINKS[key]


#: Video-range luma (16..235) to full range (0..255), rounded.
_VIDEO_TO_FULL = np.clip(np.round((np.arange(256) - 16.0) * 255.0 / 219.0), 0, 255).astype(np.uint8)


def _open(path: Path, *, luma: bool) -> cv2.VideoCapture:
    """A single-threaded FFmpeg capture; with ``luma`` it returns the decoded Y plane, unconverted."""
    params = [cv2.CAP_PROP_N_THREADS, 1]
    if luma:
        params += [cv2.CAP_PROP_CONVERT_RGB, 0]
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)  # "BGR conversion turned OFF"
    try:
        cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG, params)
    finally:
        cv2.utils.logging.setLogLevel(level)
    return cap


def _probe_luma(path: Path, first_bgr: np.ndarray) -> bool:
    """Whether the raw decoded frame is a Y plane that matches the grey of the BGR frame."""
    if first_bgr.ndim != 3:
        return False
    h, w = first_bgr.shape[:2]
    cap = _open(path, luma=True)
    try:
        ok, raw = cap.read() if cap.isOpened() else (False, None)
    finally:
        cap.release()
    if (
        not ok
        or raw is None
        or raw.ndim != 2
        or raw.dtype != np.uint8
        or raw.shape[1] != w
        or raw.shape[0] < h
    ):
        return False  # e.g. 16-bit grey: the converted 8-bit BGR path reads it
    gray = cv2.cvtColor(first_bgr, cv2.COLOR_BGR2GRAY)
    diff = cv2.absdiff(cv2.LUT(np.ascontiguousarray(raw[:h]), _VIDEO_TO_FULL), gray)
    return float(np.percentile(diff, 99.9)) <= 3.0


#: ``sys.getrefcount(recent[j])`` of an array only the ring's list of recent frames refers to
#: (the list's reference and the call's argument).
_UNREFERENCED = 2


class _Ring:
    """Shared-memory ring of grey frames with a producer and a consumer counter.

    Layout: ``n`` frame slots, then per slot ``(k, dup, t_ms)``, then the counters
    ``produced, consumed, finished, stop``. The producer fills slot
    ``produced % n`` only while ``produced - consumed < n``; each side writes only
    its own counter, so no lock is needed.
    """

    _POLL_S = 0.0002

    def __init__(self, n: int, shape: tuple[int, int], name: str | None = None) -> None:
        self.n, self.shape = n, shape
        frame_bytes = n * shape[0] * shape[1]
        size = frame_bytes + n * 3 * 8 + 4 * 8
        create = name is None
        self.shm = shared_memory.SharedMemory(name=name, create=create, size=size if create else 0)
        self.name = self.shm.name
        self.frames = np.ndarray((n, *shape), np.uint8, buffer=self.shm.buf)
        self.meta = np.ndarray((n, 3), np.float64, buffer=self.shm.buf, offset=frame_bytes)
        self.ctl = np.ndarray(4, np.int64, buffer=self.shm.buf, offset=frame_bytes + n * 3 * 8)
        if name is None:
            self.ctl[:] = 0
        self.error = ""

    def produce_slot(self) -> np.ndarray | None:
        """Wait for a free slot and return it (None when the consumer asked to stop)."""
        while self.ctl[0] - self.ctl[1] >= self.n:
            if self.ctl[3]:
                return None
            time.sleep(self._POLL_S)
        return None if self.ctl[3] else self.frames[self.ctl[0] % self.n]

    def publish(self, k: int, dup: bool, t_ms: float) -> None:
        """Mark the slot returned by :meth:`produce_slot` as filled."""
        self.meta[self.ctl[0] % self.n] = (k, float(dup), t_ms)
        self.ctl[0] += 1

    def finish(self) -> None:
        self.ctl[2] = 1

    def consume(self, proc) -> Iterator[tuple[int, np.ndarray, bool, float]]:
        """Yield ``(k, copy of the frame, dup, t_ms)`` until the producer finishes.

        Each copy is the caller's own array. Its memory is reused for a later frame only
        once nothing refers to it any more (the caller let go of it and of every view of
        it): a frame released at once is copied into an array that is already mapped,
        which on a large frame costs a third of copying into a new one.
        """
        recent: list[np.ndarray] = []  # the last few frames handed out, the newest last
        while True:
            while self.ctl[1] == self.ctl[0]:
                if self.ctl[2] and self.ctl[1] == self.ctl[0]:
                    return
                if not proc.is_alive() and self.ctl[1] == self.ctl[0] and not self.ctl[2]:
                    self.error = f"the decoder process ended with exit code {proc.exitcode}"
                    return
                time.sleep(self._POLL_S)
            i = self.ctl[1] % self.n
            k, dup, t_ms = self.meta[i]
            gray = None
            for j in range(len(recent) - 1):
                if sys.getrefcount(recent[j]) <= _UNREFERENCED:
                    gray = recent.pop(j)
                    break
            if gray is None:
                gray = np.empty(self.shape, np.uint8)
            np.copyto(gray, self.frames[i])
            recent = [*recent[-3:], gray]
            self.ctl[1] += 1
            yield int(k), gray, bool(dup), float(t_ms)

    def stop(self) -> None:
        self.ctl[3] = 1

    def release(self, *, unlink: bool = False) -> None:
        del self.frames, self.meta, self.ctl
        self.shm.close()
        if unlink:
            self.shm.unlink()


def _decode_into_ring(
    path: str, luma: bool, start: int, end: int | None, ring_name: str, n_slots: int, shape: tuple[int, int]
) -> None:
    """Decoder process: grey frames of ``path`` into the ring, then mark it finished.

    It dies with its parent (SIGKILL, Ctrl-C, SIGTERM: no orphan left polling the
    ring) and leaves Ctrl-C to the parent, which stops it and unlinks the ring.
    """
    die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    ring = _Ring(n_slots, shape, name=ring_name)
    cap = _open(Path(path), luma=luma)
    prev: np.ndarray | None = None
    k = 0
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)  # "treated as 8UC1" (this process only)
    try:
        while end is None or k < end:
            if not cap.grab():
                break
            if k >= start:
                ok, img = cap.retrieve()
                if not ok:
                    break
                out = ring.produce_slot()
                if out is None:  # the consumer stopped early
                    break
                if luma:
                    out[...] = img[: shape[0]]
                elif img.ndim == 2:
                    out[...] = img
                else:
                    cv2.cvtColor(img, cv2.COLOR_BGR2GRAY, dst=out)
                dup = prev is not None and cv2.norm(out, prev, cv2.NORM_INF) == 0
                ring.publish(k, dup, float(cap.get(cv2.CAP_PROP_POS_MSEC)))
                prev = out
            k += 1
    finally:
        cap.release()
        ring.finish()
        ring.release()
