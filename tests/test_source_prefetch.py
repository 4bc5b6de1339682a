"""A decoder started early by trackkit.vision.source.prefetch is taken over by the VideoSource that reads
the same frames: the frames, their order and the timestamps are those of a source that starts its own."""

from __future__ import annotations

import weakref
from pathlib import Path

import cv2
import numpy as np
import pytest

from trackkit.vision import source
from trackkit.vision.source import VideoSource, prefetch


@pytest.fixture()
def clip(tmp_path: Path) -> Path:
    path = tmp_path / "clip.mp4"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), 30.0, (96, 64))
    rng = np.random.default_rng(0)
    for k in range(40):
        img = np.full((64, 96, 3), 120, np.uint8)
        cv2.circle(img, (10 + 2 * k, 32), 6, (30, 30, 30), -1)
        img[rng.integers(0, 64, 20), rng.integers(0, 96, 20)] = 200
        w.write(img)
    w.release()
    return path


def _read(src: VideoSource) -> tuple[list[int], list[np.ndarray]]:
    ks, frames = [], []
    for k, g in src.frames():
        ks.append(k)
        frames.append(g)
    return ks, frames


def test_prefetched_decoder_is_taken_over_with_the_same_frames(clip: Path) -> None:
    want_k, want = _read(VideoSource(clip, start=3, end=30))
    assert prefetch(clip, start=3, end=30)
    assert len(source._PREFETCHED) == 1
    src = VideoSource(clip, start=3, end=30)
    got_k, got = _read(src)
    assert not source._PREFETCHED  # taken over, not left running
    assert got_k == want_k == list(range(3, 30))
    assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
    assert src.frames_read == 27 and len(src.timestamps_ms) == 27


def test_prefetch_of_another_range_is_not_used_and_is_stopped(clip: Path) -> None:
    assert prefetch(clip, start=0, end=10)
    ks, _ = _read(VideoSource(clip, start=5))  # another range: its own decoder
    assert ks == list(range(5, 40))
    assert len(source._PREFETCHED) == 1
    ring, proc = next(iter(source._PREFETCHED.values()))
    source._stop_prefetched()
    assert not source._PREFETCHED and not proc.is_alive()
    with pytest.raises(FileNotFoundError):  # the shared memory is gone
        source.shared_memory.SharedMemory(name=ring.name)


def test_prefetch_leaves_bad_input_to_the_source(tmp_path: Path) -> None:
    bad = tmp_path / "not_a_video.mp4"
    bad.write_bytes(b"no video here")
    assert not prefetch(bad)
    assert not prefetch(tmp_path / "missing.mp4")
    assert not source._PREFETCHED


def test_frames_kept_by_the_caller_are_never_overwritten(clip: Path) -> None:
    ref_k, ref = _read(VideoSource(clip))
    kept = {}
    reused = 0
    seen: list[weakref.ref] = []
    for k, g in VideoSource(clip).frames():
        if k % 5 == 0:
            kept[k] = g  # held: its memory must stay this frame's
        elif k % 7 == 0:
            kept[k] = g[10:20, 5:50]  # a view holds its frame too
        reused += any(w() is g for w in seen)  # an array handed out before, handed out again
        seen.append(weakref.ref(g))
    assert reused > 10  # the frames let go of are recycled
    for k, g in kept.items():
        want = ref[ref_k.index(k)]
        assert np.array_equal(g, want if k % 5 == 0 else want[10:20, 5:50]), k


def test_a_new_prefetch_stops_an_earlier_one_nobody_took_over(clip: Path, tmp_path: Path) -> None:
    """A command that ended on bad input left its decoder running: the next prefetch stops it
    (one idle ring at most in a long-lived process), and a bad one stops it too."""
    assert prefetch(clip, start=0, end=10)
    ring, proc = next(iter(source._PREFETCHED.values()))
    assert prefetch(clip, start=2, end=12)
    assert len(source._PREFETCHED) == 1 and not proc.is_alive()
    with pytest.raises(FileNotFoundError):
        source.shared_memory.SharedMemory(name=ring.name)
    assert not prefetch(tmp_path / "missing.mp4")
    assert not source._PREFETCHED
