"""The readers on arbitrary bytes and mangled files: a Trial or one InputError line, nothing else."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trackkit.config import load_robot
from trackkit.errors import InputError
from trackkit.io.telemetry import read_telemetry
from trackkit.trial import read_trial

REPO = Path(__file__).resolve().parent.parent
LOG = (REPO / "datasets" / "telemetry" / "pitchup_60.csv").read_bytes()[:6000]
TRACK = (REPO / "datasets" / "measured_leap" / "track.csv").read_bytes()[:6000]
ROBOT = load_robot()
SETTINGS = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def _mangle(data: bytes, cuts: list[tuple[int, bytes]]) -> bytes:
    out = bytearray(data)
    for pos, junk in cuts:
        pos %= max(len(out), 1)
        out[pos : pos + len(junk)] = junk
    return bytes(out)


_cuts = st.lists(
    st.tuples(
        st.integers(0, 10**6),
        st.sampled_from([b"", b",", b"\n", b"nan", b"inf", b"1e308", b"-", b"\xff\xfe", b"\x00", b";", b"x"]),
    ),
    max_size=6,
)


def _read_or_input_error(reader, path: Path) -> None:
    try:
        reader(path)
    except InputError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc)


@SETTINGS
@given(cuts=_cuts)
def test_telemetry_reader_on_mangled_logs(tmp_path, cuts):
    path = tmp_path / "log.csv"
    path.write_bytes(_mangle(LOG, cuts))
    _read_or_input_error(lambda p: read_telemetry(p, robot=ROBOT), path)


@SETTINGS
@given(cuts=_cuts)
def test_trial_reader_on_mangled_tracks(tmp_path, cuts):
    path = tmp_path / "track.csv"
    path.write_bytes(_mangle(TRACK, cuts))
    _read_or_input_error(read_trial, path)


@SETTINGS
@given(data=st.binary(max_size=400))
def test_readers_on_arbitrary_bytes(tmp_path, data):
    path = tmp_path / "junk.csv"
    path.write_bytes(data)
    _read_or_input_error(read_trial, path)
    _read_or_input_error(lambda p: read_telemetry(p, robot=ROBOT), path)


@pytest.mark.parametrize("value", ["1e308", "nan", "inf", "-inf"])
def test_a_huge_or_non_finite_log_value_is_refused(tmp_path, value):
    lines = (REPO / "datasets" / "telemetry" / "pitchup_60.csv").read_text().splitlines()
    row = lines[5].split(",")
    row[11] = value  # pitch_est
    lines[5] = ",".join(row)
    path = tmp_path / "log.csv"
    path.write_text("\n".join(lines[:200]) + "\n")
    with pytest.raises(InputError, match="pitch_est"):
        read_telemetry(path, robot=ROBOT)
