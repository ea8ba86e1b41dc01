"""Contact probes (``dem_orch.probes``) on every LAMMPS build found: a cohesive wall caps
friction at the normal force the build's profile declares, and the builds compute every
grain–grain term and a wall's normal force alike."""

import numpy as np
import pytest

from dem_orch import physics as ph
from dem_orch import probes
from dem_orch.engines.profiles import probe

from conftest import lammps_builds

pytestmark = pytest.mark.engine

#: the weight of one mean grain: a grain of the spread's last layer, resting on the plate,
#: where the two caps differ most
ONE_GRAIN = 1


def _resolved(case):
    model = case.resolve()
    c = case.template.contacts(model)
    return model, c["pp"], c["pw"]


def test_the_wall_friction_cap_is_the_one_the_profile_declares(lammps_profile, make_case):
    case = make_case(lammps_profile, preset="default")
    model, pp, pw = _resolved(case)
    g = probes.geometry(model, pp, pw, ONE_GRAIN)
    ft, fn = probes.slide_plateau(probes.run(lammps_profile,
                                             probes.render("wall-slide", g, pp, pw)))
    pulloff = ph.pulloff_force(case.mix.gamma, g.r_mean, "study")
    caps = {"net": fn, "net+2pulloff": fn + 2 * pulloff}
    assert 0 < fn < g.load   # pressed, and pulled back by the cohesion
    # The probe tells the two caps apart by far more than it resolves.
    assert caps["net+2pulloff"] > 1.2 * caps["net"]
    declared = lammps_profile.capabilities.wall_friction_load
    assert ft / pw.mu_s == pytest.approx(caps[declared], rel=1e-3)


def test_the_builds_compute_grain_contacts_and_wall_loads_alike(make_case):
    """Fed the same contact (the damping every build takes, viscoelastic, and DMT walls, each
    build typing the wall modulus its own formula needs), the builds' forces and torques agree
    to the dumped digits on every grain–grain probe and on a wall's normal force."""
    builds = [probe("lammps", path) for path in lammps_builds()]
    if len(builds) < 2:
        pytest.skip("one LAMMPS build found; set DEM_ORCH_LMP to a second one")
    data = {}
    for profile in builds:
        case = make_case(probes.same_model(profile), preset="default")
        model, pp, pw = _resolved(case)
        g = probes.geometry(model, pp, pw)
        data[profile.key] = {
            name: probes.run(profile, probes.render(name, g, pp, pw))
            for name in ("pair-normal", "pair-slide", "pair-roll", "pair-orbit",
                         "wall-normal")}
    first, *others = data.values()
    for other in others:
        for name, a in first.items():
            b = other[name]
            assert a.shape == b.shape, name
            cols = slice(0, 6) if name.startswith("pair") else slice(2, 3)
            scale = np.abs(a[:, cols]).max()
            assert scale > 0, name
            assert np.abs(a[:, cols] - b[:, cols]).max() <= 1e-6 * scale, name
