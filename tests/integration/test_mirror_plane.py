"""The mirror plane of a sector run, on every LAMMPS build found and on LIGGGHTS: a grain
meets the plane as it would meet its own image in the whole heap. Head-on, the grain at v
against the plane and two grains at ±v against each other rebound alike; pulled off, the
plane holds the grain with the grain pair's pull-off force, the study's."""

from dataclasses import replace

import pytest

from dem_orch import physics as ph
from dem_orch.calibration import measure_pulloff, measure_restitution
from dem_orch.engines import detect
from dem_orch.run import calibrate_case, calibration_conditions

from conftest import lammps_builds


@pytest.fixture(params=[pytest.param(("lammps", path), id=path,
                                     marks=pytest.mark.engine("lammps"))
                        for path in lammps_builds()]
                + [pytest.param(("liggghts", None), id="liggghts",
                                marks=pytest.mark.engine("liggghts"))])
def profile(request):
    engine, path = request.param
    return detect(engine, path)


def _pair_and_plane(profile, make_case, cohesive):
    b1 = make_case(profile, preset="default")
    # B1's calibrated grain-pair damping, with or without its surface energy: one input for
    # both contacts.
    damping = calibrate_case(b1)["pp"]["input"]
    case = b1 if cohesive else replace(b1, mix=b1.mix.replace(gamma=0.0))
    model = case.resolve()
    c = case.template.contacts(model, {"pp": damping, "pw": damping})
    return case, model, c["pp"], c["pm"]


def _dmt_walls(profile):
    return profile.engine == "lammps" and profile.capabilities.wall_cohesion != "jkr"


@pytest.mark.parametrize("cohesive", [False, True], ids=["no cohesion", "cohesion"])
def test_the_grain_rebounds_from_the_plane_as_from_its_image(profile, make_case, cohesive):
    if cohesive and _dmt_walls(profile):
        pytest.skip(f"{profile.describe()}: DMT walls, another cohesion law than the "
                    "grain pair's JKR")
    case, model, pp, pm = _pair_and_plane(profile, make_case, cohesive)
    assert pm.mu_s == 0
    cond = calibration_conditions(case, model)
    pair = measure_restitution(profile, "pp", pp, cond)
    # The pair closes at the relative speed, the grain on the plane at half of it.
    plane = measure_restitution(profile, "pw", pm, replace(cond, speed=cond.speed / 2))
    assert 0.05 < pair < 0.6
    assert plane == pytest.approx(pair, abs=2e-3)


def test_the_plane_pulls_off_with_the_pair_force(profile, make_case):
    case, model, pp, pm = _pair_and_plane(profile, make_case, True)
    radius = model.psd.d_mean_volume / 2
    t_r = ph.rayleigh_time(radius, case.glass.density, case.fidelity.shear_modulus,
                           case.glass.poisson)
    study = ph.pulloff_force(case.mix.gamma, ph.effective_radius(radius, radius), "study")
    pair = measure_pulloff(profile, "pp", pp, radius, case.glass.density, t_r)
    plane = measure_pulloff(profile, "pw", pm, radius, case.glass.density, t_r)
    assert pair == pytest.approx(study, rel=0.05)
    # On DMT walls (LAMMPS 2021) the plane holds the pair's force by another law (6.94
    # against 6.82 mN); everywhere else by the pair's own, to the pull's resolution (LAMMPS
    # 2025's JKR: 7.00 against 6.91 mN; LIGGGHTS' SJKR: 6.825 against 6.823 mN).
    assert plane == pytest.approx(pair, rel=0.03 if _dmt_walls(profile) else 0.02)
