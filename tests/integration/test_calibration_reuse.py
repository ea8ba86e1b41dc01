"""A finished result stands only for the damping inputs it ran with: after a recalibration
to other inputs it is run again (the run's hash covers its deck's sources, not the
calibration's)."""

import json
import shutil

import pytest

from dem_orch.run import calibration_changed, run_case

pytestmark = pytest.mark.engine


def test_a_result_run_with_other_damping_inputs_is_run_again(first_lammps, make_case,
                                                             finished_b1, tmp_path, capsys):
    case = make_case(first_lammps)
    first = finished_b1(first_lammps)
    directory = case.directory(tmp_path)
    shutil.copytree(first["run_dir"], directory)
    assert calibration_changed(case, directory) is None
    assert run_case(case, tmp_path, progress=False).get("cached")
    # As if the calibration had been redone to another input since the run.
    record = json.loads((directory / "calibration.json").read_text())
    record["pp"]["input"] *= 1.5
    (directory / "calibration.json").write_text(json.dumps(record))
    assert "it ran with damping inputs" in calibration_changed(case, directory)
    capsys.readouterr()
    again = run_case(case, tmp_path, progress=False)
    assert not again.get("cached")
    assert "finished result not reused: it ran with damping inputs" in capsys.readouterr().err
    # Run again with the inputs the case calibrates to: the same result as the first time.
    assert again["slump_flow"] == pytest.approx(first["slump_flow"], abs=1e-9)
    assert calibration_changed(case, directory) is None
