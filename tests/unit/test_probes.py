"""The contact probes' decks (``dem_orch.probes``): the paths they drive, checked against the
contact mechanics they are built from."""

import math
import re

import pytest

from dem_orch import physics as ph
from dem_orch import probes
from dem_orch.engines.lammps import Contact


def _contact(**kw) -> Contact:
    base = dict(cohesion="jkr", E=2.5e7, nu=0.25, gamma=0.185, damping="viscoelastic",
                damping_input=2e6, kt=2.3e7, x_gamma_t=0.93, mu_s=0.192, mu_roll=0.172,
                k_roll=868.0, gamma_roll=1.68, e_eff=1.33e7, restitution=0.249)
    return Contact(**(base | kw))


PP = _contact()
PW = _contact(cohesion="dmt", E=4e7, gamma=0.139, kt=4.6e7, mu_s=0.228, mu_roll=0.106,
              k_roll=1318.0, e_eff=2.67e7)
G = probes.Geometry(r_small=3.75e-3, r_mean=9.78e-3, density=2500.0, overlap_pp=1e-4,
                    overlap_pw=4e-5, load=0.96, dt=6.1e-5, skin=3.75e-3)


def _legs(text: str) -> list[list[float]]:
    return [[float(v) for v in m.group(2).split()]
            for m in re.finditer(r"^fix\s+leg\d+ mover move (\w+) (.*)$", text, re.M)]


def test_the_loaded_overlap_presses_the_load_by_hertz():
    overlap = probes.loaded_overlap(0.96, 1.33e7, 2.7e-3)
    assert 4 / 3 * 1.33e7 * math.sqrt(2.7e-3) * overlap ** 1.5 == pytest.approx(0.96)


def test_the_slip_distance_brings_mindlins_spring_to_the_cap():
    x = probes.slip_distance(PP, 0.96, 2.7e-3, 1e-4)
    assert PP.kt * math.sqrt(2.7e-3 * 1e-4) * x == pytest.approx(PP.mu_s * 0.96)


def test_a_slide_goes_past_the_slip_distance_and_back():
    text = probes.render("pair-slide", G, PP, PW).text
    (out, back) = _legs(text)
    r_eff = ph.effective_radius(G.r_small, G.r_mean)
    travel = out[0] * probes.LEG * G.dt
    assert travel == pytest.approx(probes.PAST_SLIP * probes.slip_distance(
        PP, G.load, r_eff, G.overlap_pp))
    assert back == [-out[0], 0, 0]
    assert re.findall(r"^run\s+(\d+)$", text, re.M) == [str(probes.LEG)] * 2


def test_the_normal_probe_pulls_the_pair_past_the_neck():
    text = probes.render("pair-normal", G, PP, PW).text
    (leg,) = _legs(text)
    r_eff = ph.effective_radius(G.r_small, G.r_mean)
    neck = ph.jkr_pulloff_distance(PP.gamma, r_eff, PP.e_eff)
    # The second grain starts overlapping the first by overlap_pp and ends neck × 3 clear.
    z0 = float(re.findall(r"^create_atoms\s+1 single 0 0 (\S+)", text, re.M)[1])
    z1 = z0 + leg[2] * probes.LEG * G.dt
    assert z1 - (G.r_small + G.r_mean) == pytest.approx(probes.PAST_NECK * neck)
    assert G.r_small + G.r_mean - z0 == pytest.approx(G.overlap_pp)


def test_the_orbits_travel_past_the_skin():
    for name, radius in (("pair-orbit", G.r_small + G.r_mean - G.overlap_pp),
                         ("region-orbit", (probes.CYLINDER_RADII - 1) * G.r_mean
                          + G.overlap_pw)):
        legs = _legs(probes.render(name, G, PP, PW).text)
        turned = sum(2 * math.pi / leg[-1] * probes.LEG * G.dt for leg in legs)
        assert turned * radius == pytest.approx(probes.ORBIT_SKINS * G.skin), name


def test_the_cylinder_wall_touches_the_grain_by_the_wall_overlap():
    text = probes.render("region-orbit", G, PP, PW).text
    axis, radius = (float(v) for v in re.search(
        r"^region\s+wall cylinder z (\S+) 0 (\S+)", text, re.M).groups())
    # The grain sits at the origin; its far side is inside the cylinder's wall.
    assert radius - (-axis) - G.r_mean == pytest.approx(-G.overlap_pw)


@pytest.mark.parametrize("name", probes.PROBES)
def test_each_probe_carries_the_contact_it_probes(name):
    text = probes.render(name, G, PP, PW).text
    want, other = ("jkr", "dmt") if name.startswith("pair") else ("dmt", "jkr")
    assert f" {want} " in text and f" {other} " not in text
    assert "dump            probe all custom 1 probe.dump" in text


def test_an_unknown_probe_is_refused_by_name():
    with pytest.raises(ValueError, match="unknown probe 'pair-twist'"):
        probes.render("pair-twist", G, PP, PW)


def test_each_lammps_build_names_its_wall_cap():
    """What a run's table says of its walls is the build's declared cap."""
    from dem_orch.engines.profiles import CAPABILITIES
    said = {c.wall_friction_load: c.summary() for _, c in CAPABILITIES["lammps"]}
    assert said.keys() == {"net", "net+2pulloff"}
    assert "walls, friction and rolling capped at μ·|F_n| (" in said["net"]
    assert "walls, friction and rolling capped at μ·|F_n + 2F_pulloff| (" in \
        said["net+2pulloff"]
