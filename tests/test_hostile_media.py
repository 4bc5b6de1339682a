"""Odd media for trackkit track: non-UTF-8 names, 16-bit frames, truncated and empty files, no video."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from trackkit.cli import build_app

REPO = Path(__file__).resolve().parent.parent
TOP = REPO / "datasets" / "video" / "top_turn.mp4"


def _track(*args: str):
    return CliRunner().invoke(build_app(), ["track", *args, "--view", "top", "--json"])


def _one_line_error(result) -> str:
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in result.stderr, lines
    return lines[0]


def test_a_file_name_that_is_not_utf8_is_tracked(tmp_path):
    name = os.fsdecode(os.fsencode(str(tmp_path)) + b"/clip\xff\xfe.mp4")
    try:
        shutil.copy(TOP, name)
    except (OSError, UnicodeEncodeError):
        pytest.skip("this filesystem refuses non-UTF-8 names")
    result = _track(name)  # crashed inside cv2.VideoCapture (exit 139) before
    assert result.exit_code == 0, result.output
    assert '"tracked_frames"' in result.stdout or "frames" in result.stdout


def test_16_bit_grey_frames_are_read_or_refused_in_one_line(tmp_path):
    path = tmp_path / "grey16.mkv"
    params = [cv2.VIDEOWRITER_PROP_DEPTH, cv2.CV_16U, cv2.VIDEOWRITER_PROP_IS_COLOR, 0]
    writer = cv2.VideoWriter(
        str(path), cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*"FFV1"), 30.0, (96, 64), params
    )
    if not writer.isOpened():
        pytest.skip("this OpenCV cannot write 16-bit FFV1")
    for k in range(12):
        img = np.full((64, 96), 40000, np.uint16)
        cv2.circle(img, (20 + 4 * k, 32), 6, 5000, -1)
        writer.write(img)
    writer.release()
    result = _track(str(path), "--target", "blob", "--px-per-mm", "1")
    if result.exit_code != 0:  # an LUT assertion ended as an internal error before
        _one_line_error(result)


@pytest.mark.parametrize("content", [b"", b"\x00" * 4096, None])
def test_empty_truncated_and_non_video_files_are_one_line(tmp_path, content):
    path = tmp_path / "bad.mp4"
    if content is None:
        path.write_bytes(TOP.read_bytes()[:3000])  # truncated: 'moov atom not found'
    else:
        path.write_bytes(content)
    line = _one_line_error(_track(str(path)))
    assert str(path) in line
