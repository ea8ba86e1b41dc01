"""`dem-run plot`: the curves of finished runs of one scene on one PNG."""

import json

import numpy as np
import pandas as pd
import pytest
from matplotlib.image import imread

from dem_orch.cli import main
from dem_orch.errors import InputError
from dem_orch.report import overlay, run_label


def finished_run(directory, scene, engine, final):
    directory.mkdir()
    (directory / "metrics.json").write_text(json.dumps(
        {"mix": "B1", "scene": scene, "fidelity": "default",
         "engine": f"{engine} (/opt/bin/{engine.split()[0]})"}))
    t = np.linspace(0.0, 2.0, 41)
    pd.DataFrame({"t": t, "slump_flow": final * (1 - np.exp(-3 * t)),
                  "h2": final * t / 2}).to_csv(directory / "curve.csv", index=False)
    return directory


def test_runs_of_one_scene_share_one_plot_labelled_by_build(tmp_path):
    a = finished_run(tmp_path / "a", "slump", "lammps 29 Sep 2021 update 2", 0.49)
    b = finished_run(tmp_path / "b", "slump", "liggghts LIGGGHTS-PUBLIC 3.8.0", 0.51)
    png = overlay([a, b], tmp_path / "both.png")
    assert imread(png).shape[0] > 100
    assert run_label(json.loads((a / "metrics.json").read_text())) == \
        "lammps 29 Sep 2021 update 2, default"


def test_runs_of_two_scenes_are_refused(tmp_path):
    a = finished_run(tmp_path / "a", "slump", "lammps 29 Sep 2021", 0.49)
    b = finished_run(tmp_path / "b", "ubox", "lammps 29 Sep 2021", 0.1)
    with pytest.raises(InputError, match="scenes slump, ubox; one plot holds one scene"):
        overlay([a, b], tmp_path / "mixed.png")


def test_a_directory_without_a_finished_run_is_one_line_and_exit_2(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit) as exit_:
        main(["plot", str(tmp_path / "empty"), "--out", str(tmp_path / "x.png")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "not a finished run" in err
    assert not (tmp_path / "x.png").exists()
