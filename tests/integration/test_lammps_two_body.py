"""Two-body tests on every LAMMPS build found: the calibrated damping reproduces the mix's
restitution, and the cohesion law reproduces the study's pull-off force."""

from dataclasses import replace

import pytest

from dem_orch import physics as ph
from dem_orch.calibration import TOLERANCE, Conditions, measure_pulloff, measure_restitution
from dem_orch.engines import lammps, profiles
from dem_orch.run import calibrate_case, calibration_conditions

pytestmark = pytest.mark.engine


@pytest.mark.parametrize("mix", ["B1", "C3"])
def test_calibrated_damping_reproduces_the_restitution(lammps_profile, make_case, mix):
    case = make_case(lammps_profile, mix=mix, preset="default")
    cal = calibrate_case(case)
    psd = case.psd.scaled(case.fidelity.size_scale)
    cond = Conditions(psd.d_mean_volume / 2, case.glass.density, case.scene.impact_speed(),
                      case.fidelity.dt_fraction, case.fidelity.shear_modulus, case.glass.poisson)
    c = lammps.contacts(case.mix, case.glass, case.steel, case.fidelity, psd, lammps_profile,
                        {k: v["input"] for k, v in cal.items()})
    for kind, e_mix in (("pp", case.mix.e_pp), ("pw", case.mix.e_pw)):
        # Measured afresh (not the cached value) at the scene's impact speed.
        e = measure_restitution(lammps_profile, kind, c[kind], cond)
        assert e == pytest.approx(e_mix, abs=TOLERANCE), kind


def test_the_calibration_follows_each_mix_target(first_lammps, make_case):
    """C1's and A3's particle–particle targets are 0.246 and 0.257, the ends of the nine
    mixes' range. With one collision per trial both calibrated to 0.258 on LAMMPS 2021 (the
    targets fell inside one jump of e(input)); the mean over the step's phases reaches each."""
    got = {}
    for mix in ("C1", "A3"):
        case = make_case(first_lammps, mix=mix, preset="default")
        got[mix] = calibrate_case(case)["pp"]
        assert got[mix]["measured"] == pytest.approx(case.mix.e_pp, abs=TOLERANCE), mix
    assert got["A3"]["measured"] - got["C1"]["measured"] > 0.011 - 2 * TOLERANCE


@pytest.mark.parametrize("speed", [0.2, 1.0])
def test_restitution_holds_across_typical_impact_speeds(lammps_profile, make_case, speed):
    case = make_case(lammps_profile, preset="default")
    cal = calibrate_case(case)
    psd = case.psd.scaled(case.fidelity.size_scale)
    cond = Conditions(psd.d_mean_volume / 2, case.glass.density, speed,
                      case.fidelity.dt_fraction, case.fidelity.shear_modulus, case.glass.poisson)
    c = lammps.contacts(case.mix, case.glass, case.steel, case.fidelity, psd, lammps_profile,
                        {k: v["input"] for k, v in cal.items()})
    # Away from the calibration speed JKR adhesion makes e speed-dependent; a wider band.
    e = measure_restitution(lammps_profile, "pp", c["pp"], cond)
    assert 0.0 < e < 0.5


@pytest.mark.parametrize("kind", ["pp", "pw"])
def test_pulloff_force_matches_the_study_convention(lammps_profile, make_case, kind):
    case = make_case(lammps_profile, preset="default")
    psd = case.psd.scaled(case.fidelity.size_scale)
    radius = psd.d_mean_volume / 2
    c = lammps.contacts(case.mix, case.glass, case.steel, case.fidelity, psd, lammps_profile)
    r_eff = ph.effective_radius(radius, radius if kind == "pp" else None)
    expected = ph.pulloff_force(case.mix.gamma, r_eff, "study")
    t_r = ph.rayleigh_time(radius, case.glass.density, case.fidelity.shear_modulus,
                           case.glass.poisson)
    force = measure_pulloff(lammps_profile, kind, c[kind], radius, case.glass.density, t_r)
    assert force == pytest.approx(expected, rel=0.05)


def test_the_one_rank_environment_leaves_the_collision_unchanged(first_lammps, make_case,
                                                                 monkeypatch):
    """Open MPI's singleton settings (``profiles.SINGLETON_ENV``) only skip the start-up of
    transports a one-rank run never uses: the rebound is the same to the last digit with
    them and with the engine's defaults."""
    case = make_case(first_lammps, preset="default")
    model = case.resolve()
    cond = calibration_conditions(case, model)
    c = case.template.contacts(model)["pp"]
    c = replace(c, damping_input=0.15) if c.damping == "tsuji" else c
    with_settings = measure_restitution(first_lammps, "pp", c, cond)
    monkeypatch.setattr(profiles, "SINGLETON_ENV", {})
    assert measure_restitution(first_lammps, "pp", c, cond) == with_settings


#: how far the smallest or largest grain's rebound may fall from the measured one at the
#: deck's own inputs: JKR's adhesion takes more of a small grain's rebound under any damping
#: (on LAMMPS 2021, whose Tsuji damping does not depend on size, B1's 6 mm grain pair at
#: `default` rebounds at 0.226 against 0.249)
CLASS_REBOUND = 0.04


@pytest.mark.parametrize("kind", ["pp", "pw"])
def test_the_smallest_and_largest_grains_rebound_as_measured(lammps_profile, make_case,
                                                             kind):
    """The deck's contacts of the smallest and the largest size class (each class with
    itself, and on the steel) at the calibration's speed. Without a damping input per class
    LAMMPS 2025's viscoelastic damping rebounds the 6 mm pair at 0.82 and the 20 mm one at
    0.08 (B1, `default`)."""
    case = make_case(lammps_profile, preset="default")
    model = case.resolve()
    cond = calibration_conditions(case, model)
    pair = case.template.contacts(model, {k: v["input"] for k, v in
                                          calibrate_case(case, model).items()})
    psd = model.psd
    radii = [psd.d_min / 2, psd.d_max / 2]
    classes = lammps.class_contacts(pair, radii, model)
    target = case.mix.e_pp if kind == "pp" else case.mix.e_pw
    for k, r in enumerate(radii):
        if classes is None:
            c = pair[kind]
        else:
            c = classes.pp[k][k] if kind == "pp" else classes.pw[k]
        e = measure_restitution(lammps_profile, kind, c, replace(cond, radius=r))
        assert e == pytest.approx(target, abs=CLASS_REBOUND), (kind, r)
