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


def _viscoelastic_rebound(eta0, r_eff, m_eff, e_eff, speed):
    """The rebound (over the approach speed) of a Hertz pair under LAMMPS' viscoelastic
    damping, m*·δ'' = −(4/3)E*·√R*·δ^(3/2) − η₀·m*·√(R*δ)·δ', integrated until it parts."""
    from scipy.integrate import solve_ivp

    def rhs(_, y):
        d, v = max(y[0], 0.0), y[1]
        return [v, -(4 / 3) * e_eff * math.sqrt(r_eff) * d ** 1.5 / m_eff
                - eta0 * math.sqrt(r_eff * d) * v]

    def parted(_, y):
        return y[0]
    parted.terminal, parted.direction = True, -1
    t_h = ph.hertz_contact_time(m_eff, r_eff, e_eff, speed)
    sol = solve_ivp(rhs, (0, 10 * t_h), [1e-12 * r_eff, speed], events=parted,
                    rtol=1e-10, atol=1e-14 * r_eff)
    return -sol.y_events[0][0][1] / speed


def test_viscoelastic_scale_gives_every_grain_pair_the_reference_rebound():
    """The reference pair (7.8 mm glass spheres at 0.5 m/s) rebounds at about the study's
    0.25; the 3 and 10 mm pairs at the same input rebound far from it, at the scaled input
    as the reference does, whatever the speed."""
    e_eff = ph.effective_modulus(ph.youngs_modulus(1e7, 0.25), 0.25)

    def pair(r):
        m = ph.sphere_mass(r, 2530.0)
        return ph.effective_radius(r, r), ph.effective_mass(m, m)
    r0, m0 = pair(7.8e-3)
    eta0 = 3.0e6
    for speed in (0.25, 0.5, 1.0):
        ref = _viscoelastic_rebound(eta0, r0, m0, e_eff, speed)
        assert 0.15 < ref < 0.4
        for r in (3e-3, 10e-3):
            r_eff, m_eff = pair(r)
            raw = _viscoelastic_rebound(eta0, r_eff, m_eff, e_eff, speed)
            scaled = _viscoelastic_rebound(
                eta0 * ph.viscoelastic_damping_scale(r_eff, m_eff, r0, m0), r_eff, m_eff,
                e_eff, speed)
            assert abs(raw - ref) > 0.1
            assert scaled == pytest.approx(ref, abs=1e-4)


def test_viscoelastic_scale_of_equal_spheres_goes_as_the_inverse_square_of_the_radius():
    m = ph.sphere_mass(1.0, 2530.0)
    assert ph.viscoelastic_damping_scale(0.5 * 0.5, m * 0.125 / 2, 0.5, m / 2) == \
        pytest.approx(4.0)
    assert ph.viscoelastic_damping_scale(0.5, m / 2, 0.5, m / 2) == 1.0
