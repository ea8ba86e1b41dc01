"""Dump parsing: round trip, truncation by a killed run, and files that are not dumps."""

import numpy as np
import pytest

from dem_orch.dumps import Frame, read_frames
from dem_orch.errors import EngineError

BOX = np.array([[-0.5, 0.5], [-0.5, 0.5], [-0.01, 0.7]])


def frame(step, n=4):
    k = np.arange(n, dtype=float)
    return Frame(step, BOX, {"x": 0.01 * k, "y": -0.02 * k, "z": 0.005 + k * 1e-3,
                             "radius": np.full(n, 0.004), "vz": -0.125 * k})


def test_round_trip_keeps_steps_columns_and_values(tmp_path):
    path = tmp_path / "f.dump"
    path.write_text(frame(0).to_dump() + frame(100, 3).to_dump())
    got = read_frames(path)
    assert [f.step for f in got] == [0, 100]
    assert len(got[1]) == 3
    assert list(got[0].columns) == ["x", "y", "z", "radius", "vz"]
    np.testing.assert_allclose(got[0]["vz"], [0, -0.125, -0.25, -0.375])
    np.testing.assert_allclose(got[0].box, BOX)


@pytest.mark.parametrize("cut", [-1, -3, -30, -200])
def test_a_frame_cut_off_by_a_kill_is_dropped(tmp_path, cut):
    text = frame(0).to_dump() + frame(100).to_dump()
    path = tmp_path / "f.dump"
    path.write_text(text[:cut])
    got = read_frames(path)
    assert [f.step for f in got] == [0]


def test_empty_frame_is_read(tmp_path):
    path = tmp_path / "f.dump"
    path.write_text(frame(0, 0).to_dump())
    (f,) = read_frames(path)
    assert len(f) == 0


def test_a_file_that_is_not_a_dump_is_refused(tmp_path):
    path = tmp_path / "log.lammps"
    path.write_text("LAMMPS (29 Sep 2021)\nunits si\n")
    with pytest.raises(EngineError, match="expected 'ITEM: TIMESTEP'"):
        read_frames(path)


def test_missing_file_is_an_engine_error(tmp_path):
    with pytest.raises(EngineError, match="cannot read dump"):
        read_frames(tmp_path / "none.dump")


def test_rows_ending_in_a_space_as_liggghts_writes_them(tmp_path):
    text = frame(0).to_dump()
    lines = text.splitlines()
    path = tmp_path / "f.dump"
    path.write_text("\n".join(line + " " if i >= 9 else line
                              for i, line in enumerate(lines)) + "\n")
    (f,) = read_frames(path)
    np.testing.assert_allclose(f["radius"], 0.004)
    assert list(f.columns) == ["x", "y", "z", "radius", "vz"]


def test_non_finite_values_are_kept_for_the_stability_check(tmp_path):
    path = tmp_path / "f.dump"
    path.write_text(frame(0).to_dump().replace("-0.375", "nan"))
    (f,) = read_frames(path)
    assert np.isnan(f["vz"][-1])
