"""The mirror plane of a sector run on LIGGGHTS: a primitive wall of a type of its own on
which a grain meets what it would meet in the whole heap, its own image. Head-on, the grain
at v against the plane and two grains at ±v against each other rebound alike; pulled off,
the plane holds the grain with the grain pair's pull-off force."""

from dataclasses import replace

import pytest

from dem_orch import physics as ph
from dem_orch.calibration import measure_pulloff, measure_restitution
from dem_orch.engines import detect
from dem_orch.run import calibrate_case, calibration_conditions

pytestmark = pytest.mark.engine("liggghts")


@pytest.fixture(scope="module")
def profile():
    return detect("liggghts")


def _pair_and_plane(profile, make_case, cohesive):
    b1 = make_case(profile, preset="default")
    damping = calibrate_case(b1)["pp"]["input"]
    case = b1 if cohesive else replace(b1, mix=b1.mix.replace(gamma=0.0))
    model = case.resolve()
    c = case.template.contacts(model, {"pp": damping, "pw": damping})
    return case, model, c["pp"], c["pm"]


@pytest.mark.parametrize("cohesive", [False, True], ids=["no cohesion", "cohesion"])
def test_the_grain_rebounds_from_the_plane_as_from_its_image(profile, make_case, cohesive):
    case, model, pp, pm = _pair_and_plane(profile, make_case, cohesive)
    assert (pm.cohesion_energy_density > 0) == cohesive and pm.mu_s == 0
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
    pair = measure_pulloff(profile, "pp", pp, radius, case.glass.density, t_r)
    plane = measure_pulloff(profile, "pw", pm, radius, case.glass.density, t_r)
    assert pair == pytest.approx(pp.pulloff_force, rel=0.05)
    assert plane == pytest.approx(pair, rel=0.02)
