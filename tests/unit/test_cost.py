"""The cost model on synthetic runs whose particle-steps are known, its scaling with the
fidelity, the file of measured runs, and the command's refusals."""

import json

import pytest
from click.testing import CliRunner

from dem_orch import cost as cm
from dem_orch.cli import cli
from dem_orch.errors import InputError
from dem_orch.fidelity import Fidelity


def _run(tmp_path, name="ubox_small-B1-test-s1-lammps-x", scale=2.0, dt=1e-4, engine=7.0,
         processes=1, sector=None):
    """A finished run: 100 grains filled over steps 0–1000, 80 from the strike-off (step
    1000) to 1500, then 80 flowing to step 3500 with 20 leaving at step 3000."""
    d = tmp_path / name
    d.mkdir()
    (d / "state.json").write_text(json.dumps({
        "scene": {"name": "ubox_small"}, "processes": processes,
        "fidelity": {"size_scale": scale, "shear_modulus": 1e7, "dt_fraction": 0.45}
        | ({} if sector is None else {"sector": sector})}))
    (d / "metrics.json").write_text(json.dumps({
        "engine_key": "lammps-20210929u2", "dt": dt, "particles_placed": 100,
        "particles": 80, "engine_time": engine}))
    (d / "stages.json").write_text(json.dumps({
        "fill": {"start": 0, "end": 1000}, "strike": {"start": 1000, "end": 1500},
        "flow": {"start": 1500, "end": 3500}}))
    rows = ([(s, 100) for s in range(0, 1001, 500)] + [(1000, 80), (1500, 80)]
            + [(1500, 80), (2000, 80), (3000, 80), (3000, 60), (3500, 60)])
    lines = ["Step v_tsim Atoms c_ke v_vrms"] + [f"{s} {s * dt:.6g} {n} 0.1 0.2"
                                                 for s, n in rows]
    (d / "log.lammps").write_text("\n".join(["LAMMPS (29 Sep 2021)", *lines, "Total wall"]))
    return d


def test_a_run_is_measured_stage_by_stage_in_particle_steps(tmp_path):
    got = cm.measure(_run(tmp_path))
    assert got.stages["fill"] == {"time": pytest.approx(0.1), "particle_steps": 100 * 1000}
    assert got.stages["strike"]["particle_steps"] == 80 * 500
    # 1500 steps at 80 grains, then 500 at 60 after 20 left.
    assert got.stages["flow"]["particle_steps"] == 80 * 1500 + 60 * 500
    assert got.particle_steps == 100_000 + 40_000 + 150_000
    assert got.cost_per_particle_step == pytest.approx(7.0 / 290_000)
    assert (got.grains_placed, got.grains, got.scene) == (100, 80, "ubox_small")


def test_a_run_predicts_itself_and_halving_the_grains_size_costs_sixteen_times(tmp_path):
    ref = cm.measure(_run(tmp_path))
    same = cm.predict(ref, Fidelity("x", 2.0, 1e7, 0.45, 0.05))
    assert same.engine_time == pytest.approx(7.0) and same.grains == 80
    half = cm.predict(ref, Fidelity("x", 1.0, 1e7, 0.45, 0.05))
    # 8 times the grains at half the timestep.
    assert (half.grains_placed, half.grains) == (800, 640)
    assert half.dt == pytest.approx(0.5e-4)
    assert half.engine_time == pytest.approx(16 * 7.0)
    # Four times stiffer grains: half the Rayleigh time; a third larger fraction of it.
    stiff = cm.predict(ref, Fidelity("x", 2.0, 4e7, 0.6, 0.05))
    assert stiff.dt == pytest.approx(1e-4 / 2 * 0.6 / 0.45)


def test_the_file_keeps_one_run_per_scene_build_and_size_scale(tmp_path):
    path = tmp_path / "costs.json"
    assert cm.load(path) == []
    a = cm.measure(_run(tmp_path, "a"))
    b = cm.measure(_run(tmp_path, "b", engine=9.0))
    c = cm.measure(_run(tmp_path, "c", scale=1.0, dt=0.5e-4))
    cm.record([a, c], path)
    kept = cm.record([b], path)
    assert [r.run for r in kept] == ["b", "c"] and cm.load(path) == kept
    assert [r.run for r in cm.references_for(kept, "ubox_small", "lammps-20250722u4")] == [
        "b", "c"]
    assert cm.references_for(kept, "ubox_small", "liggghts-3.8.0") == []
    path.write_text("{not json")
    with pytest.raises(InputError, match="costs.json: unreadable"):
        cm.load(path)


def test_stage_lengths_follow_the_power_law_through_the_two_nearest_size_scales(tmp_path):
    # At ×2 every stage lasts 1000 × 1e-4 s per 1000 steps; at ×1 the same steps at half the
    # timestep: each stage half as long, a power law of exponent 1 in the size scale.
    coarse = cm.measure(_run(tmp_path, "coarse"))
    fine = cm.measure(_run(tmp_path, "fine", scale=1.0, dt=0.5e-4, engine=20.0))
    for ref in (coarse, fine):
        itself = cm.predict([coarse, fine], Fidelity("x", ref.size_scale, 1e7, 0.45, 0.05))
        assert itself.particle_steps == pytest.approx(ref.particle_steps)
        assert itself.reference is ref
    mid = cm.predict([coarse, fine], Fidelity("x", 1.5, 1e7, 0.45, 0.05))
    assert mid.stage_times["flow"] == pytest.approx(0.2 * 1.5 / 2)
    assert mid.length_scales == (1.0, 2.0)
    # Beyond the scales measured, the nearest run's lengths: ×4 as ×2, ×0.5 as ×1.
    far = cm.predict([coarse, fine], Fidelity("x", 4.0, 1e7, 0.45, 0.05))
    assert far.stage_times["fill"] == pytest.approx(0.1) and far.length_scales == (2.0,)
    near = cm.predict([coarse, fine], Fidelity("x", 0.5, 1e7, 0.45, 0.05))
    assert near.stage_times["flow"] == pytest.approx(0.1) and near.length_scales == (1.0,)
    # From the coarse run alone the lengths stay its own, and real sizes cost 16 times more.
    alone = cm.predict([coarse], Fidelity("x", 1.0, 1e7, 0.45, 0.05))
    assert alone.stage_times["flow"] == pytest.approx(0.2)
    assert alone.particle_steps == pytest.approx(16 * coarse.particle_steps)


def test_the_time_per_particle_step_is_a_one_core_runs(tmp_path):
    one = cm.measure(_run(tmp_path, "one"))
    two = cm.measure(_run(tmp_path, "two", scale=1.0, dt=0.5e-4, engine=20.0, processes=2))
    pr = cm.predict([one, two], Fidelity("x", 1.0, 1e7, 0.45, 0.05))
    # The nearest run gives the steps; the one-core run the seconds per particle-step.
    assert pr.reference is two and pr.timing is one
    assert pr.engine_time == pytest.approx(two.particle_steps * 7.0 / one.particle_steps)
    # With no one-core run, a two-rank run's wall time counts twice, as core time.
    only = cm.predict([two], Fidelity("x", 1.0, 1e7, 0.45, 0.05))
    assert only.engine_time == pytest.approx(2 * 20.0)


@pytest.mark.parametrize("damage", ["metrics.json", "stages.json", "log.lammps"])
def test_a_run_without_its_records_is_refused_naming_the_file(tmp_path, damage):
    d = _run(tmp_path)
    (d / damage).unlink()
    with pytest.raises(InputError, match=damage.replace(".", r"\.")):
        cm.measure(d)


def test_the_command_checks_a_run_against_its_reference(tmp_path, monkeypatch):
    monkeypatch.setattr(cm, "COSTS", tmp_path / "costs.json")
    ref, finer = _run(tmp_path, "ref"), _run(tmp_path, "finer", scale=1.0, dt=0.5e-4,
                                                engine=100.0)
    runner = CliRunner()
    result = runner.invoke(cli, ["cost", "--record", str(ref), "--check", str(finer)])
    assert result.exit_code == 0, result.output
    # The synthetic finer run has the reference's particle-steps, not 16 times them.
    assert "112 / 100 s" in result.output and "1.12" in result.output
    # Kept too, it is still predicted from the others alone, not from itself.
    result = runner.invoke(cli, ["cost", "--record", str(finer), "--check", str(finer)])
    assert result.exit_code == 0, result.output
    assert "112 / 100 s" in result.output
    # The table below is scaled from the coarse run alone.
    (tmp_path / "costs.json").write_text(json.dumps({"runs": [
        r for r in json.loads((tmp_path / "costs.json").read_text())["runs"]
        if r["run"] == "ref"]}))
    result = runner.invoke(cli, ["cost", "--scene", "ubox_small,ubox"])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    (small_real,) = [ln for ln in lines if ln.split()[:2] == ["ubox_small", "real"]]
    # Real sizes at the real preset's 0.3 T_R: 16 × 7 s, and 0.45 / 0.3 as many steps.
    assert "800 → 640" in small_real and "168 s" in small_real
    # The standard box has no measured run here, and its bars refuse the test preset's ×2.
    (box_test,) = [ln for ln in lines if ln.split()[:2] == ["ubox", "test"]]
    assert "refused: grains too coarse" in box_test
    (box_default,) = [ln for ln in lines if ln.split()[:2] == ["ubox", "default"]]
    assert "no measured lammps run" in box_default


def test_a_sector_run_is_checked_as_the_sector_it_modelled(tmp_path, monkeypatch):
    monkeypatch.setattr(cm, "COSTS", tmp_path / "costs.json")
    whole = _run(tmp_path, "whole", scale=1.0, dt=0.5e-4, engine=20.0)
    # A quarter at ×0.5 holds 8 / 4 = 2 times the whole's grains at ×1 (200, not the whole's
    # 800), at half the timestep: 4 times its particle-steps, 80 s. The synthetic quarter
    # placed 100 grains and took 40 s.
    quarter = _run(tmp_path, "quarter", scale=0.5, dt=0.25e-4, engine=40.0, sector=90.0)
    result = CliRunner().invoke(cli, ["cost", "--record", str(whole), "--check", str(quarter)])
    assert result.exit_code == 0, result.output
    (row,) = [ln for ln in result.output.splitlines() if ln.startswith("quarter")]
    assert "200 / 100" in row and "80 / 40 s" in row and "2.00" in row


def test_checking_a_run_of_a_scene_never_measured_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(cm, "COSTS", tmp_path / "costs.json")
    result = CliRunner().invoke(cli, ["cost", "--check", str(_run(tmp_path))])
    assert result.exit_code != 0
    assert "no other measured run of scene ubox_small" in result.output
