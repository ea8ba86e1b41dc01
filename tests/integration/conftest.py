"""Fixtures that build real cases on the engines installed here."""

import os
from pathlib import Path

import pytest

from dem_orch.engines.profiles import find_engines, probe
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.case import Case
from dem_orch.engines import template
from dem_orch.engines.base import Resume
from dem_orch.scenes import load_scene


def lammps_builds() -> list[str]:
    """Every LAMMPS executable found (Debian `lmp`, and $DEM_ORCH_LMP, e.g. PyPI's)."""
    return find_engines("lammps")


@pytest.fixture(params=lammps_builds() or [None], ids=lambda p: p or "none")
def lammps_profile(request):
    if request.param is None:
        pytest.skip("no LAMMPS executable found")
    return probe("lammps", request.param)


@pytest.fixture(scope="module")
def first_lammps():
    """The first LAMMPS build found (Debian's, the one the goldens belong to), for tests of
    what does not differ between builds."""
    builds = lammps_builds()
    if not builds:
        pytest.skip("no LAMMPS executable found")
    return probe("lammps", builds[0])


def run_plan(case, model, plan, directory: Path) -> tuple[str, dict]:
    """Render ``plan`` with the build's own calibrated damping (an input means another thing
    under each damping model), run it in ``directory`` and return the engine's screen text
    and the stage markers' steps, {("start"|"end", stage): step}."""
    from dem_orch.engines.base import stage_marker
    from dem_orch.execute import run_engine
    from dem_orch.run import calibrate_case
    damping = {k: v["input"] for k, v in calibrate_case(case, model).items()}
    path = case.template.render(plan, model, damping).write(directory)
    text, _ = run_engine(case.profile, path, timeout=600)
    steps = {}
    for line in text.splitlines():
        m = stage_marker(line)
        if m:
            steps[(m[0], m[1])] = m[2]
    return text, steps


def _make_case(profile, mix="B1", scene="slump_small", preset="test", seed=1, **fidelity):
    materials = load_materials()
    fid = load_preset(preset)
    if fidelity:
        fid = fid.replace(**fidelity)
    return Case(mix=load_mix(mix), scene=load_scene(scene), fidelity=fid, profile=profile,
                glass=materials["glass"], steel=materials["steel"], psd=load_psd(), seed=seed)


@pytest.fixture(scope="session")
def make_case():
    """Builds a Case: (profile, mix, scene, preset, seed, **fidelity overrides)."""
    return _make_case


@pytest.fixture
def finished_b1(shared_runs):
    """``finished_b1(profile)``: the metrics of B1 on the half-size slump at the test preset,
    seed 1, on ``profile``, from the shared run root (the CLI's own test case): run once for
    every test that only compares with it or starts from a copy of it."""
    from dem_orch.run import run_case
    return lambda profile: run_case(_make_case(profile), shared_runs / "lammps", progress=False)


def _check_small_heap(m: dict, full: bool = True) -> None:
    """Physical bounds of a finished run on the half-size scene (150 mm cone, 100 mm base):
    a cohesive heap slumps but does not vanish, and spreads beyond the base but not past the
    plate; every size class is present in about its volume fraction. ``full``: the strike-off
    leaves the top within one largest grain (20 mm at the test preset) of the cone top. The
    run's own ``fill_complete`` says the same whatever ``full``."""
    assert 0.0 < m["slump"] < 0.150
    assert 0.100 < m["slump_flow"] < 0.500
    assert 100 < m["particles"] < 1000
    assert m["lost_grains"] <= 0.01 * m["particles"]
    assert m["fill_complete"] == (m["initial_top"] >= 0.150 - 0.020)
    if full:
        assert m["initial_top"] == pytest.approx(0.150, abs=0.02)
    for want, got in zip(m["size_fractions_target"], m["size_fractions_achieved"]):
        assert got == pytest.approx(want, abs=0.08)


def _check_resumed_past(resumed: dict, whole: dict, engine: str) -> None:
    """Only the rest of the run was simulated again: the resumed engine's first thermo row
    is at the restart's step, past the fill and a fifth of the lift. Counted in steps: the
    wall times of two runs on a shared core vary by more than the saving (on a busy machine
    a resume that skipped half the steps took 85 % of the uninterrupted run's time, and one
    on LIGGGHTS 104 %)."""
    from dem_orch.run import read_stages
    tpl = template(engine)
    point = resumed["resumed_from"]
    step = point["step"]
    log = Path(resumed["run_dir"]) / tpl.log_name(Resume("", point["stage"], step))
    first = int(tpl.thermo_rows(log.read_text(), 5)[0][0])
    end = read_stages(Path(whole["run_dir"]))["lift"]["end"]
    print(f"\nresumed at step {step} of {end}: engine time {resumed['engine_time']:.2f} s vs "
          f"{whole['engine_time']:.2f} s uninterrupted")
    assert first == step
    assert step / end > 0.2


@pytest.fixture
def check_resumed_past():
    """``check_resumed_past(resumed, whole, engine)``: see ``_check_resumed_past``."""
    return _check_resumed_past


@pytest.fixture
def check_small_heap():
    """The physical bounds every engine's half-size run must meet (``_check_small_heap``)."""
    return _check_small_heap


@pytest.fixture(scope="session")
def shared_runs(tmp_path_factory):
    """A run root for the module fixtures that run one case only to read its results: B1 on
    the half-size slump at the test preset is the CLI's own test case and the J-Ring's paired
    slump, on each engine. One root for every xdist worker, so that the case runs once: a
    second caller waits on the run directory's lock and reuses the result, as a user's second
    invocation does. Tests that kill, force or edit a run keep their own directories."""
    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shared-runs"
    root.mkdir(exist_ok=True)
    return root
