"""Physics conversions against analytic values."""

import math

import pytest
from scipy.integrate import quad

from dem_orch import physics as ph


def test_youngs_modulus_of_glass():
    # E = 2G(1+ν): 1.97 GPa and ν 0.25 give 4.925 GPa.
    assert ph.youngs_modulus(1.97e9, 0.25) == pytest.approx(4.925e9)


def test_effective_modulus_of_equal_bodies_is_half_plane_strain_modulus():
    e = 2.5e7
    assert ph.effective_modulus(e, 0.25) == pytest.approx(e / (2 * (1 - 0.25 ** 2)))


def test_effective_modulus_against_rigid_wall_tends_to_particle_modulus():
    e = 2.5e7
    assert ph.effective_modulus(e, 0.25, 1e15, 0.3) == pytest.approx(e / (1 - 0.25 ** 2),
                                                                      rel=1e-6)


def test_rayleigh_time_of_real_glass_at_smallest_grain():
    # The reference quotes T_R ≈ 5.8 µs for R = 1.5 mm of the real glass.
    assert ph.rayleigh_time(1.5e-3, 2530, 1.97e9, 0.25) == pytest.approx(5.8e-6, rel=0.01)


def test_rayleigh_time_scales_as_inverse_sqrt_modulus():
    t1 = ph.rayleigh_time(1e-3, 2530, 1e7, 0.25)
    t2 = ph.rayleigh_time(1e-3, 2530, 4e7, 0.25)
    assert t1 / t2 == pytest.approx(2.0)


def test_hertz_max_overlap_balances_kinetic_energy():
    # Work of the Hertz force up to δ_max equals the kinetic energy ½ m* v².
    m, r, e, v = 2.5e-3, 3.9e-3, 1.33e7, 0.5
    d = ph.hertz_max_overlap(m, r, e, v)
    work, _ = quad(lambda x: 4 / 3 * e * math.sqrt(r) * x ** 1.5, 0, d)
    assert work == pytest.approx(0.5 * m * v ** 2, rel=1e-6)


@pytest.mark.parametrize("size_mm, force_n, gamma", [
    (10, 0.00424, 0.369), (9, 0.00400, 0.378), (8, 0.00347, 0.369), (7, 0.00301, 0.365)])
def test_study_convention_reproduces_the_measured_pulloff_forces(size_mm, force_n, gamma):
    # B1 tilted-plate rows of the study (Eq. 9); its numbers follow from R* of a pair of
    # equal grains, R/2. The 10 mm row is 2.5 % off its own γ (rounding of the published
    # angle); the other rows agree within 0.5 %.
    radius = size_mm / 2 * 1e-3
    r_eff = ph.effective_radius(radius, radius)
    assert ph.pulloff_force(gamma, r_eff, "study") == pytest.approx(force_n, rel=0.03)


def test_engine_surface_energy_reproduces_the_study_pulloff_force():
    r_eff = ph.effective_radius(5e-3, 5e-3)
    for law in ("jkr", "dmt"):
        g = ph.engine_surface_energy(0.369, law)
        assert ph.pulloff_force(g, r_eff, law) == pytest.approx(
            ph.pulloff_force(0.369, r_eff, "study"))
    assert ph.engine_surface_energy(0.37, "jkr") == pytest.approx(0.185)
    assert ph.engine_surface_energy(0.37, "dmt") == pytest.approx(0.13875)


@pytest.mark.parametrize("formula, derive", [
    ("2(1-nu^2)", lambda e, nu: e / (2 * (1 - nu ** 2))),
    ("2(1-nu)", lambda e, nu: e / (2 * (1 - nu))),
])
def test_wall_modulus_input_inverts_the_engine_formula(formula, derive):
    target = 2.67e7
    assert derive(ph.wall_modulus_input(target, 0.25, formula), 0.25) == pytest.approx(target)


def test_rolling_friction_input_matches_the_study_torque():
    # LAMMPS' torque limit is R*·μ_roll·F_n; the study's is μ_r·F_n·R_i.
    r = 4e-3
    for r_eff in (ph.effective_radius(r, r), ph.effective_radius(r)):
        mu = ph.rolling_friction_input(0.086, r, r_eff)
        assert r_eff * mu == pytest.approx(0.086 * r)


def test_tsuji_beta_limits():
    assert ph.tsuji_beta(0.999999) == pytest.approx(0.0, abs=1e-5)
    assert ph.tsuji_beta(0.25) == pytest.approx(-0.4037, abs=1e-4)


def test_tangential_damping_ratio_from_mindlin_and_hertz_stiffness():
    e = ph.youngs_modulus(1e7, 0.25)
    e_eff, g_eff = ph.effective_modulus(e, 0.25), ph.effective_shear_modulus(e, 0.25)
    # √(S_t/S_n) = √(8G*/(2E*)) = √(2(1−ν)/(2−ν)) for like bodies.
    assert ph.tangential_damping_ratio(e_eff, g_eff) == pytest.approx(math.sqrt(1.5 / 1.75))
