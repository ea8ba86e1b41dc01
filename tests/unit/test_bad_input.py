"""Bad input at the boundary: each is refused with one line naming the field, the value and
the allowed range (or the fix), a non-zero exit, and no traceback; none reaches an engine."""

import shutil
from pathlib import Path

import pytest

from dem_orch.cli import main
from dem_orch.paths import CASES

MIXES = (CASES / "mixes.csv").read_text()
SCENE = (CASES / "scenes" / "slump_small.toml").read_text()


def _mix_file(tmp: Path, old: str, new: str) -> str:
    assert old in MIXES
    path = tmp / "mixes.csv"
    path.write_text(MIXES.replace(old, new, 1))
    return str(path)


def _scene_file(tmp: Path, old: str, new: str) -> str:
    assert old in SCENE
    path = tmp / "bad_scene.toml"
    path.write_text(SCENE.replace(old, new, 1))
    return str(path)


B1_ROW = next(line for line in MIXES.splitlines() if line.startswith("B1,"))
HEADER = MIXES.splitlines()[0]

# (id, extra CLI arguments or a builder taking tmp_path, expected words of the message)
CASES_TABLE = [
    ("unknown mix", ["--mix", "Z9"], ["unknown mix 'Z9'", "B1"]),
    ("unknown fill mix", ["--fill-from", "Z9"], ["unknown mix 'Z9'", "B1"]),
    ("missing mix", [], ["Missing option '--mix'"]),
    ("unknown preset", ["--fidelity", "ultra"], ["unknown fidelity preset 'ultra'", "default"]),
    ("size scale 0", ["--size-scale", "0"], ["size_scale = 0.0", "0.25 <= size_scale <= 4"]),
    ("size scale 10", ["--size-scale", "10"], ["size_scale = 10.0"]),
    ("size scale not a number", ["--size-scale", "abc"], ["'abc' is not a valid float"]),
    ("negative modulus", ["--shear-modulus", "-1"], ["shear_modulus = -1.0", "1e5 <= G"]),
    ("dt above T_R", ["--dt-fraction", "1.5"], ["dt_fraction = 1.5", "0 < dt_fraction <= 1"]),
    ("dt zero", ["--dt-fraction", "0"], ["dt_fraction = 0.0"]),
    ("dump interval 5 s", ["--dump-interval", "5"], ["dump_interval = 5.0"]),
    ("negative seed", ["--seed", "-1"], ["--seed", ">= 0"]),
    ("unknown engine", ["--engine", "gromacs"], ["unknown engine 'gromacs'", "lammps"]),
    ("missing engine path", ["--engine-path", "/nonexistent/lmp"],
     ["'/nonexistent/lmp' not found"]),
    ("unknown scene", ["--scene", "nosuch"], ["unknown scene 'nosuch'", "slump"]),
    ("missing scene file", ["--scene", "nowhere/x.toml"], ["scene file nowhere/x.toml not found"]),
    ("restitution 1.3", ["--set", "mix.e_pp=1.3"], ["e_pp = 1.3", "0 < e < 1"]),
    ("restitution 0", ["--set", "mix.e_pw=0"], ["e_pw = 0.0", "0 < e < 1"]),
    ("negative friction", ["--set", "mix.mu_s_pp=-0.1"], ["mu_s_pp = -0.1", "μ"]),
    ("negative rolling friction", ["--set", "mix.mu_r_pw=-1"], ["mu_r_pw = -1.0"]),
    ("negative surface energy", ["--set", "mix.gamma=-1"], ["gamma = -1.0", "0 <= γ"]),
    ("unknown mix parameter", ["--set", "mix.bogus=1"], ["unknown mix parameter", "e_pp"]),
    ("set without group", ["--set", "e_pp=0.5"], ["expected mix.<parameter>=<value>"]),
    ("set without value", ["--set", "mix.e_pp="], ["expected mix.<parameter>=<value>"]),
    ("set not a number", ["--set", "mix.e_pp=abc"], ["e_pp = 'abc' is not a finite number"]),
    ("set a list", ["--set", "mix.gamma=[1, 2]"], ["gamma = [1, 2] is not a finite number"]),
    ("set text for a length", ["--set", "scene.lift_speed=fast"],
     ["lift_speed = 'fast' is out of range", "positive"]),
    ("set true for a length", ["--set", "scene.lift_speed=true"], ["lift_speed = True"]),
    ("set the scene's name", ["--set", "scene.name=x"],
     ["scene.name is not a parameter", "--scene"]),
    ("set the mix's name", ["--set", "mix.name=A1"], ["mix.name is not a parameter", "--mix"]),
    ("zero lift speed", ["--set", "scene.lift_speed=0"], ["lift_speed = 0.0", "positive"]),
    ("cone that does not close", ["--set", "scene.cone_top_diameter=0.3"],
     ["cone_top_diameter = 0.3", "< cone_bottom_diameter"]),
    ("plate smaller than cone", ["--set", "scene.plate_size=0.1"],
     ["plate_size = 0.1", "> cone_bottom_diameter"]),
    ("unknown scene parameter", ["--set", "scene.wind=3"], ["unknown parameters", "wind"]),
    ("mix file restitution 1.3", lambda t: ["--mix-file", _mix_file(
        t, B1_ROW, B1_ROW.replace(B1_ROW.split(",")[-7], "1.3", 1))], ["B1", "1.3", "0 < e < 1"]),
    ("mix file not a number", lambda t: ["--mix-file", _mix_file(
        t, B1_ROW, B1_ROW.replace(B1_ROW.split(",")[-1], "sticky", 1))],
     ["gamma_J_m2 = 'sticky' is not a number"]),
    ("mix file missing column", lambda t: ["--mix-file", _mix_file(
        t, HEADER, HEADER.replace("gamma_J_m2", "gamma"))],
     ["missing column gamma_J_m2 and unknown column gamma"]),
    ("mix file name with a newline", lambda t: ["--mix-file", _mix_file(
        t, B1_ROW, '"B1\nshell touch pwned"' + B1_ROW[2:])], ["contains '\\n'", "use 1–40"]),
    ("mix file name outside the output", lambda t: ["--mix-file", _mix_file(
        t, B1_ROW, "../../B1" + B1_ROW[2:])], ["mix name '../../B1' starts with '.'"]),
    ("mix file very long name", lambda t: ["--mix-file", _mix_file(
        t, B1_ROW, "B" * 3000 + B1_ROW[2:])], ["is 3000 characters long, more than 40"]),
    ("mix file duplicate name", lambda t: ["--mix-file", _mix_file(
        t, B1_ROW, B1_ROW + "\n" + B1_ROW)], ["mix B1 again"]),
    ("mix file missing", ["--mix-file", "/nonexistent/mixes.csv"], ["cannot read mix file"]),
    ("mix file row without name", lambda t: ["--mix-file", _mix_file(
        t, B1_ROW, "," + B1_ROW.split(",", 1)[1])], ["a row without a mix name"]),
    ("scene file bad TOML", lambda t: ["--scene", _scene_file(t, "[lift]", "[lift")],
     ["is not valid TOML"]),
    ("scene file missing key", lambda t: ["--scene", _scene_file(
        t, "speed = 0.06", "")], ["[lift] is missing speed"]),
    ("scene file unknown key", lambda t: ["--scene", _scene_file(
        t, "speed = 0.06", "speed = 0.06\ncolour = 1")], ["[lift] has unknown keys", "colour"]),
    ("scene file negative height", lambda t: ["--scene", _scene_file(
        t, "cone_height = 0.150", "cone_height = -0.150")], ["cone_height = -0.15"]),
    ("scene file fill caps", lambda t: ["--scene", _scene_file(
        t, "max_time = 2.0", "max_time = 0.1")], ["fill_min_time", "< fill_max_time"]),
]


def _args(spec, tmp_path):
    extra = spec(tmp_path) if callable(spec) else spec
    base = [] if "--mix" in extra or spec == [] else ["--mix", "B1"]
    if spec == []:
        return ["slump"]
    return ["slump", *base, *extra]


@pytest.mark.parametrize("name, spec, words", CASES_TABLE, ids=[c[0] for c in CASES_TABLE])
def test_bad_input_is_refused_in_one_line(name, spec, words, tmp_path, capsys, monkeypatch):
    # Never reach an engine, even when one is installed: the input must fail first.
    monkeypatch.setattr(shutil, "which", lambda *a, **k: None)
    monkeypatch.setenv("DEM_ORCH_LMP", "/nonexistent/lmp-should-not-run")
    with pytest.raises(SystemExit) as exit_:
        main(_args(spec, tmp_path))
    assert exit_.value.code not in (0, None)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("dem-run: error: ")
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])


def test_the_table_is_large_enough():
    assert len(CASES_TABLE) >= 25


def test_missing_engine_names_the_install_command(capsys, monkeypatch):
    from dem_orch.engines import profiles
    monkeypatch.setattr(shutil, "which", lambda *a, **k: None)
    monkeypatch.delenv("DEM_ORCH_LMP", raising=False)
    monkeypatch.setattr(profiles, "LOCAL_BUILDS", {})
    with pytest.raises(SystemExit) as exit_:
        main(["slump", "--mix", "B1"])
    assert exit_.value.code == 3
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "no lammps executable found" in line and "apt-get install lammps" in line


def test_set_values_are_typed_as_in_a_scene_file():
    from dem_orch.cli import _mix, _scene, _settings
    s = _settings(("scene.standard=en", "scene.depth=0.08", "mix.e_pp=0.3",
                   'scene.gate_width="0.1"'))
    assert s["scene"] == {"standard": "en", "depth": 0.08, "gate_width": "0.1"}
    assert _scene("vfunnel", {"standard": "en"}).top_width == pytest.approx(0.515)
    # 1 and 1.0 are one value of a real parameter: one state, one run directory.
    whole, real = _scene("slump", _settings(("scene.lift_speed=1",))["scene"]), \
        _scene("slump", _settings(("scene.lift_speed=1.0",))["scene"])
    assert whole == real and type(whole.lift_speed) is float
    assert _mix("B1", None, _settings(("mix.gamma=1",))["mix"]).as_dict() == \
        _mix("B1", None, {"gamma": 1.0}).as_dict()
    # An integer parameter keeps its integer, in the J-Ring's own and its slump's fields.
    ring = _scene("jring", _settings(("scene.bars=12",))["scene"])
    assert ring.bars == 12 and type(ring.bars) is int
    assert type(_scene("jring", _settings(("scene.spread_directions=8",))["scene"])
                .slump.spread_directions) is int


def markdown_table() -> str:
    """The table of docs/reliability.md: every case above with its exit code and message,
    as `dem-run slump` prints them here (`python tests/unit/test_bad_input.py`)."""
    import contextlib
    import io
    import tempfile
    rows = ["| input | arguments | exit | message |", "|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as scratch, pytest.MonkeyPatch.context() as m:
        m.setattr(shutil, "which", lambda *a, **k: None)
        m.setenv("DEM_ORCH_LMP", "/nonexistent/lmp-should-not-run")
        for name, spec, _ in CASES_TABLE:
            args = _args(spec, Path(scratch))
            err, code = io.StringIO(), 0
            with contextlib.redirect_stderr(err):
                try:
                    main(args)
                except SystemExit as exc:
                    code = exc.code
            shown = " ".join(a if "\n" not in a else repr(a) for a in args[1:])
            message = err.getvalue().strip().replace(scratch, "<tmp>").replace("|", "\\|")
            rows.append(f"| {name} | `{shown.replace(scratch, '<tmp>')}` | {code} | "
                        f"{message} |")
    return "\n".join(rows)


if __name__ == "__main__":
    print(markdown_table())


@pytest.mark.parametrize("command", [
    ["regress", "--scene", "slump_small", "--preset", "test", "--update-goldens"],
    ["scatter", "--scene", "slump_small", "--preset", "test"],
], ids=["regress --update-goldens", "scatter"])
def test_goldens_and_scatter_refuse_a_shared_fill(command, capsys, monkeypatch):
    """Goldens and the scatter behind their tolerances are of runs on their own fills."""
    monkeypatch.setattr(shutil, "which", lambda *a, **k: None)
    monkeypatch.setenv("DEM_ORCH_LMP", "/nonexistent/lmp-should-not-run")
    with pytest.raises(SystemExit) as exit_:
        main([*command, "--fill-from", "B1"])
    assert exit_.value.code not in (0, None)
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "--fill-from" in lines[0] and "own" in lines[0], lines
