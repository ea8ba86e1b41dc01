"""Two-body tests on LIGGGHTS: the build's version is read, the calibrated
coefficientRestitution reproduces the mix's restitution with SJKR cohesion on, the SJKR
mapping reproduces the study's pull-off force, and a sliding grain's friction comes from the
net normal force."""

import math
import re
from dataclasses import replace

import pytest

from dem_orch import physics as ph
from dem_orch.calibration import Conditions, calibrate, measure_pulloff, measure_restitution
from dem_orch.engines import detect, liggghts
from dem_orch.errors import EngineError

pytestmark = pytest.mark.engine("liggghts")


@pytest.fixture(scope="module", autouse=True)
def own_cache(tmp_path_factory):
    # Calibrate afresh, once for this module: an input cached earlier would not test the
    # engine.
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("XDG_CACHE_HOME", str(tmp_path_factory.mktemp("cache")))
        yield


@pytest.fixture(scope="module")
def profile():
    return detect("liggghts")


@pytest.fixture
def b1(profile, make_case):
    """B1 at the default fidelity: contacts, collision conditions, representative radius."""
    case = make_case(profile, preset="default")
    psd = case.psd.scaled(case.fidelity.size_scale)
    radius = psd.d_mean_volume / 2
    cond = Conditions(radius, case.glass.density, case.scene.impact_speed(),
                      case.fidelity.dt_fraction, case.fidelity.shear_modulus, case.glass.poisson)
    c = liggghts.contacts(case.mix, case.glass, case.steel, case.fidelity, psd, profile)
    return case, c, cond


def test_profile_reads_the_build(profile):
    assert re.fullmatch(r"LIGGGHTS-\w+ \d+\.\d+\.\d+", profile.version)
    assert profile.key == "liggghts-" + profile.version.split()[-1]
    cap = profile.capabilities
    assert "sjkr" in cap.cohesion and {"cdt", "epsd2"} <= set(cap.rolling)
    assert cap.mesh_walls


@pytest.mark.parametrize("kind", ["pp", "pw"])
def test_without_cohesion_hertz_delivers_the_input_restitution(profile, b1, kind):
    # LIGGGHTS' hertz damping is built from the e typed in; at a fine timestep it delivers it.
    _, c, cond = b1
    e = measure_restitution(profile, kind, replace(c[kind], cohesion_energy_density=0.0),
                            replace(cond, dt_fraction=0.02))
    assert e == pytest.approx(c[kind].damping_input, abs=0.005)


@pytest.mark.parametrize("kind", ["pp", "pw"])
def test_cohesion_lowers_the_rebound_of_the_raw_input(profile, b1, kind):
    # Why the input is calibrated: SJKR's attraction takes B1's 0.25 to about 0.13.
    _, c, cond = b1
    assert measure_restitution(profile, kind, c[kind], cond) < c[kind].restitution - 0.05


@pytest.mark.parametrize("kind", ["pp", "pw"])
def test_calibrated_input_reproduces_the_restitution(profile, b1, kind):
    case, c, cond = b1
    cal = calibrate(profile, kind, c[kind], cond)
    # Measured afresh at the scene's impact speed with the input the calibration returned.
    e = measure_restitution(profile, kind, replace(c[kind], damping_input=cal["input"]), cond)
    target = case.mix.e_pp if kind == "pp" else case.mix.e_pw
    assert e == pytest.approx(target, abs=0.02)


@pytest.mark.parametrize("speed", [0.2, 1.0])
def test_restitution_holds_across_typical_impact_speeds(profile, b1, speed):
    _, c, cond = b1
    cal = calibrate(profile, "pp", c["pp"], cond)
    # Away from the calibration speed SJKR makes e speed-dependent; a wider band.
    e = measure_restitution(profile, "pp", replace(c["pp"], damping_input=cal["input"]),
                            replace(cond, speed=speed))
    assert 0.0 < e < 0.5


@pytest.mark.parametrize("kind", ["pp", "pw"])
def test_pulloff_force_matches_the_mapping(profile, b1, kind):
    case, c, cond = b1
    expected = ph.pulloff_force(case.mix.gamma, c[kind].r_eff, "study")
    assert c[kind].pulloff_force == pytest.approx(expected)
    t_r = ph.rayleigh_time(cond.radius, cond.density, cond.shear_modulus, cond.poisson)
    force = measure_pulloff(profile, kind, c[kind], cond.radius, cond.density, t_r)
    assert force == pytest.approx(expected, rel=0.05)


def test_engine_errors_quote_the_engine(profile, b1):
    # LIGGGHTS refuses coefficientRestitution <= 0.05; the error must carry its own words.
    _, c, cond = b1
    with pytest.raises(EngineError, match=r"ERROR: 0\.05 < coefficientRestitution <= 1"):
        measure_restitution(profile, "pp", replace(c["pp"], damping_input=0.01), cond)


#: a sphere resting on the plate, kept from turning (``fix nve``), pushed sideways by a
#: constant force once it has settled; prints its sideways velocity
SLIDE = """{%- import "_contact.j2" as contact with context -%}
units           si
atom_style      granular
atom_modify     map array
boundary        f f f
newton          off
communicate     single vel yes
{%- set lo, hi = box.lo|g, box.hi|g %}
region          box block {{ lo }} {{ hi }} {{ lo }} {{ hi }} {{ lo }} {{ hi }} units box
create_box      {{ types|length }} box
{{ contact.materials(c, c) }}
pair_style      gran {{ contact.model(c) }}{{ contact.settings(c) }}
pair_coeff      * *
fix             plate all wall/gran {{ contact.model(c) }} &
                primitive type {{ types.steel }} zplane 0.0{{ contact.settings(c) }}
create_atoms    {{ types.glass }} single 0 0 {{ radius|g }} units box
set             atom 1 diameter {{ (2 * radius)|g }} density {{ density|g }}
neighbor        {{ (radius / 2)|g }} bin
neigh_modify    delay 0
timestep        {{ dt|g }}
fix             gravity all gravity {{ g|g }} vector 0 0 -1
fix             integrate all nve
variable        vx equal vx[1]
thermo_style    custom step v_vx
thermo_modify   format float %.9g
thermo          {{ every }}
run             {{ settle }}
fix             push all addforce {{ push|g }} 0 0
run             {{ steps }}
"""


def _slide_acceleration(profile, contact, radius, density, push, dt, settle, steps, every):
    from dem_orch.engines.base import collision_box
    from dem_orch.engines.deck import Deck, environment
    from dem_orch.execute import run_scratch
    ctx = {"c": contact, "radius": radius, "density": density, "dt": dt, "g": ph.G_EARTH,
           "push": push, "settle": settle, "steps": steps, "every": every,
           "box": collision_box(radius), "types": liggghts.TYPES,
           "tables": liggghts.material_tables(contact, contact)}
    deck = Deck("slide.in", environment("liggghts").from_string(SLIDE).render(ctx))
    rows = liggghts.LiggghtsTemplate.thermo_rows(run_scratch(profile, deck), 2)
    late = [(step * dt, v) for step, v in rows if step >= settle + steps // 2]
    (t0, v0), (t1, v1) = late[0], late[-1]
    return (v1 - v0) / (t1 - t0)


@pytest.mark.parametrize("reduce", [True, False])
def test_a_sliding_grain_feels_friction_from_the_net_normal_force(profile, b1, reduce):
    """Pushed with twice the friction its weight can hold, a grain that cannot turn slides
    at a = F/m − μ·N/m. N is its weight when SJKR's attraction is taken off the force the
    friction cap sees (tangential_reduce on, the decks' setting); without that, N is the
    Hertz force, weight plus the attraction at the resting overlap, several weights here."""
    case, c, cond = b1
    pw = replace(c["pw"], tangential_reduce=reduce)
    m = ph.sphere_mass(cond.radius, cond.density)
    weight = m * ph.G_EARTH
    # The resting overlap: Hertz minus SJKR's k·π(2Rδ − δ²) carries the weight.
    from scipy.optimize import brentq
    r, k, e = pw.r_eff, pw.cohesion_energy_density, pw.e_eff

    def attraction(d):
        return k * math.pi * (2 * r * d - d * d)
    rest = brentq(lambda d: 4 / 3 * e * math.sqrt(r) * d ** 1.5 - attraction(d) - weight,
                  1e-12, 0.1 * r)
    assert attraction(rest) > 2 * weight      # so that the two settings differ
    normal = weight + (0.0 if reduce else attraction(rest))
    push = 2 * pw.mu_s * weight
    t_r = ph.rayleigh_time(cond.radius, cond.density, cond.shear_modulus, cond.poisson)
    dt = 0.05 * t_r
    a = _slide_acceleration(profile, pw, cond.radius, cond.density, push, dt,
                            settle=int(0.02 / dt), steps=int(0.02 / dt),
                            every=max(1, int(0.001 / dt)))
    expected = max(0.0, (push - pw.mu_s * normal) / m)
    assert a == pytest.approx(expected, rel=0.05, abs=0.02 * pw.mu_s * ph.G_EARTH)
