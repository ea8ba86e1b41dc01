"""Every conversion from measured parameters to engine inputs, as small pure functions.

SI units throughout: m, kg, s, Pa, N, J. Subscript "eff" (written * in the docs) is the
pair value of two bodies; a flat wall has infinite radius and mass.
"""

from __future__ import annotations

import math

G_EARTH = 9.81  # m/s², standard gravity


# --- elastic and pair quantities -------------------------------------------------------

def youngs_modulus(shear_modulus: float, poisson: float) -> float:
    """E = 2G(1+ν), Pa. The study reports shear moduli; engines take E."""
    return 2.0 * shear_modulus * (1.0 + poisson)


def effective_modulus(e1: float, nu1: float, e2: float | None = None,
                      nu2: float | None = None) -> float:
    """E* (Pa) of two bodies, 1/E* = (1−ν1²)/E1 + (1−ν2²)/E2; a second body of None is
    the same material as the first."""
    e2 = e1 if e2 is None else e2
    nu2 = nu1 if nu2 is None else nu2
    return 1.0 / ((1 - nu1 ** 2) / e1 + (1 - nu2 ** 2) / e2)


def effective_shear_modulus(e1: float, nu1: float, e2: float | None = None,
                            nu2: float | None = None) -> float:
    """G* (Pa) of Mindlin's tangential stiffness, 1/G* = Σ 2(2−ν)(1+ν)/E."""
    e2 = e1 if e2 is None else e2
    nu2 = nu1 if nu2 is None else nu2
    return 1.0 / (2 * (2 - nu1) * (1 + nu1) / e1 + 2 * (2 - nu2) * (1 + nu2) / e2)


def effective_radius(r1: float, r2: float | None = None) -> float:
    """R* (m), 1/R* = 1/R1 + 1/R2; r2 = None is a flat wall (R* = R1)."""
    return r1 if r2 is None else r1 * r2 / (r1 + r2)


def sphere_mass(radius: float, density: float) -> float:
    """Mass (kg) of a sphere of radius (m) and density (kg/m³)."""
    return density * 4.0 / 3.0 * math.pi * radius ** 3


def effective_mass(m1: float, m2: float | None = None) -> float:
    """m* (kg); m2 = None is an immovable wall (m* = m1)."""
    return m1 if m2 is None else m1 * m2 / (m1 + m2)


# --- time scales and overlaps ----------------------------------------------------------

def rayleigh_time(radius: float, density: float, shear_modulus: float, poisson: float) -> float:
    """Rayleigh-wave time (s) across a sphere: T_R = πR√(ρ/G)/(0.1631ν + 0.8766).
    Use the smallest radius in the packing; it bounds the stable timestep."""
    return math.pi * radius * math.sqrt(density / shear_modulus) / (0.1631 * poisson + 0.8766)


def hertz_max_overlap(m_eff: float, r_eff: float, e_eff: float, speed: float) -> float:
    """Peak overlap (m) of an undamped Hertz impact at normal speed (m/s):
    δ_max = (15 m* v² / (16 E* √R*))^(2/5)."""
    return (15 * m_eff * speed ** 2 / (16 * e_eff * math.sqrt(r_eff))) ** 0.4


def hertz_contact_time(m_eff: float, r_eff: float, e_eff: float, speed: float) -> float:
    """Duration (s) of an undamped Hertz impact: t_H = 2.87 (m*²/(R* E*² v))^(1/5)."""
    return 2.87 * (m_eff ** 2 / (r_eff * e_eff ** 2 * speed)) ** 0.2


def hertz_normal_stiffness(e_eff: float, r_eff: float, overlap: float) -> float:
    """Tangent normal stiffness (N/m) of a Hertz contact, S_n = 2E*√(R*δ)."""
    return 2 * e_eff * math.sqrt(r_eff * overlap)


def tsuji_beta(restitution: float) -> float:
    """Damping ratio β = ln e/√(ln² e + π²) of the Hertz–Mindlin (EDEM) damping form."""
    ln_e = math.log(restitution)
    return ln_e / math.sqrt(ln_e ** 2 + math.pi ** 2)


# --- cohesion --------------------------------------------------------------------------

#: pull-off force per unit (γ·R*) of each cohesion law, in the convention of its surface
#: energy: the study's calibration (Li et al. 2021, Eq. 9), JKR theory as LAMMPS implements
#: it, and DMT.
PULLOFF_FACTOR = {"study": 1.5 * math.pi, "jkr": 3.0 * math.pi, "dmt": 4.0 * math.pi}


def pulloff_force(gamma: float, r_eff: float, law: str = "study") -> float:
    """Pull-off force (N) of a contact with surface energy γ (J/m²) under ``law``."""
    return PULLOFF_FACTOR[law] * gamma * r_eff


def engine_surface_energy(gamma_study: float, law: str) -> float:
    """Surface energy (J/m²) to give an engine whose cohesion law is ``law`` ("jkr", "dmt").

    The physical quantity is the measured pull-off force: the study turned its tilted-plate
    forces into γ with F = 1.5·π·γ·R*, so the engine must reproduce F, not γ. LAMMPS' JKR
    gives F = 3πγR*, hence γ_engine = γ_study/2; DMT gives 4πγR*, hence 0.375·γ_study.
    """
    return gamma_study * PULLOFF_FACTOR["study"] / PULLOFF_FACTOR[law]


def jkr_pulloff_distance(gamma_engine: float, r_eff: float, e_eff: float) -> float:
    """Separation (m) beyond contact at which a JKR neck breaks:
    δ_c = (3π²/16)^(1/3) (R*γ²/E*²)^(1/3), with γ in LAMMPS' convention."""
    return (3 * math.pi ** 2 / 16) ** (1 / 3) * (r_eff * gamma_engine ** 2 / e_eff ** 2) ** (1 / 3)


def pair_cutoff(d_max: float, gamma_engine: float, e_eff: float) -> float:
    """Range (m, centre to centre) of the largest pair's interaction: touching at d_max, and
    with JKR a neck that holds until the gap reaches the pull-off distance."""
    if gamma_engine <= 0:
        return d_max
    return d_max + jkr_pulloff_distance(gamma_engine, d_max / 4, e_eff)


# --- LIGGGHTS simplified JKR (cohesion sjkr) -------------------------------------------
# SJKR adds an attraction k·A to the Hertz force while the bodies overlap, A the area of the
# circle where the two surfaces cross. It has no neck: the force ends with the overlap.

def sjkr_contact_area(r_eff: float, overlap: float) -> float:
    """Area (m²) SJKR multiplies its energy density by, A = 2πR*δ: the overlap circle to
    first order in δ/R (exactly π(2Rδ − δ²) on a flat wall, π(Rδ − δ²/4) for two equal
    spheres; at the overlaps that set the pull-off force, δ/R ≈ 1e-3, the difference is
    below 0.1 %)."""
    return 2 * math.pi * r_eff * overlap


def sjkr_peak_overlap(k: float, r_eff: float, e_eff: float) -> float:
    """Overlap (m) at which Hertz repulsion minus SJKR attraction is most attractive:
    d/dδ [2πkR*δ − (4/3)E*√R* δ^(3/2)] = 0 gives δ_m = (πk√R*/E*)², k in J/m³."""
    return (math.pi * k * math.sqrt(r_eff) / e_eff) ** 2


def sjkr_pulloff_force(k: float, r_eff: float, e_eff: float) -> float:
    """Pull-off force (N) of a Hertz + SJKR contact: the largest net attraction met while
    it is opened quasi-statically, at δ_m: F = (2/3)πkR*δ_m = (2/3)π³k³R*²/E*²."""
    return 2 * math.pi ** 3 * k ** 3 * r_eff ** 2 / (3 * e_eff ** 2)


def sjkr_cohesion_energy_density(gamma_study: float, r_eff: float, e_eff: float) -> float:
    """LIGGGHTS ``cohesionEnergyDensity`` k (J/m³) from the study's surface energy γ (J/m²).

    Matched quantity: the pull-off force. k is chosen so that the largest net attraction of
    a Hertz + SJKR contact opened slowly (``sjkr_pulloff_force``) equals the study's
    F = 1.5·π·γ·R* (``pulloff_force``, the force its tilted-plate tests measured):
    k = (3F·E*²/(2π³R*²))^(1/3).

    Assumptions: the match holds at one R* and E*, those of the pair passed in: give the
    representative grain (volume-mean diameter of the scaled size distribution; R*_pp = R/2,
    R*_pw = R) and the model modulus. SJKR's pull-off grows as k³R*², the study's as γR*,
    so one k per type pair gives a grain of radius R (R/R_ref) times the study's force
    (0.38× for the smallest, 1.28× for the largest grain of the study's sizes). k grows as
    E*^(2/3): it must follow the fidelity's model modulus. Damping is left out: it is
    proportional to the separation speed, nil in a quasi-static pull-off.
    """
    force = pulloff_force(gamma_study, r_eff, "study")
    return (1.5 * force * e_eff ** 2 / (math.pi ** 3 * r_eff ** 2)) ** (1 / 3)


def hertz_damping_coefficient(restitution: float, e_eff: float, r_eff: float,
                              overlap: float, m_eff: float) -> float:
    """Normal damping coefficient (N·s/m) of the Hertz–Mindlin (EDEM, LIGGGHTS ``hertz``)
    form at an overlap (m): γ_n = 2√(5/6)|β(e)|√(S_n m*), β from the restitution typed in."""
    s_n = hertz_normal_stiffness(e_eff, r_eff, overlap)
    return 2 * math.sqrt(5 / 6) * abs(tsuji_beta(restitution)) * math.sqrt(s_n * m_eff)


def viscoelastic_damping_scale(r_eff: float, m_eff: float, r_ref: float, m_ref: float
                               ) -> float:
    """The factor on a LAMMPS ``damping viscoelastic`` input η₀ (1/(m·s)) that gives a Hertz
    pair of R* = ``r_eff`` (m) and m* = ``m_eff`` (kg) the rebound of the pair of ``r_ref``
    and ``m_ref`` it was calibrated on, at the same impact speed and modulus.

    That model's damping force is η₀·m*·a·v_n, a = √(R*δ) the contact radius. Scaled by the
    Hertz overlap δ* = (m*v²/(E*√R*))^(2/5) and the time δ*/v, the normal equation keeps one
    number, η₀·R*^(1/5)·m*^(3/5)·E*^(−3/5)·v^(1/5), that sets the rebound: a fixed η₀ damps a
    pair of equal spheres as R², so one input calibrated at the mean grain gives the smallest
    grains a rebound near 0.8 and the largest one near 0.1 where the study measured 0.25."""
    return (r_ref / r_eff) ** 0.2 * (m_ref / m_eff) ** 0.6


#: LAMMPS damping models whose rebound at one input changes with the pair's size, and the
#: factor (R*, m*, R*_ref, m*_ref) on the input that keeps a pair at the reference's rebound
SIZE_DEPENDENT_DAMPING = {"viscoelastic": viscoelastic_damping_scale}


# --- wall and rolling inputs -----------------------------------------------------------

def wall_modulus_input(e_eff_target: float, poisson: float, formula: str) -> float:
    """Young's modulus (Pa) to type into a LAMMPS wall fix so that its pair modulus equals
    ``e_eff_target``. Wall fixes take one E and ν and derive the pair modulus themselves:
    ``"2(1-nu^2)"`` is E/(2(1−ν²)) (documented; 2025 builds), ``"2(1-nu)"`` is E/(2(1−ν))
    (2021 builds)."""
    factor = {"2(1-nu^2)": 2 * (1 - poisson ** 2), "2(1-nu)": 2 * (1 - poisson)}[formula]
    return e_eff_target * factor


def mindlin_stiffness_input(g_eff: float) -> float:
    """LAMMPS ``tangential mindlin`` k_t (Pa): the tangential stiffness is k_t·a with
    k_t = 8G*, a the contact radius. Typed explicitly so no engine re-derives G* from ν."""
    return 8.0 * g_eff


def rolling_friction_input(mu_r: float, r_i: float, r_eff: float) -> float:
    """LAMMPS ``rolling sds`` μ_roll for the study's constant torque μ_r·F_n·R_i.

    LAMMPS limits the rolling torque to R*·μ_roll·F_n, so μ_roll = μ_r·R_i/R*: 2μ_r for two
    equal spheres, μ_r against a flat wall (R* = R_i)."""
    return mu_r * r_i / r_eff


def epsd2_rolling_friction_input(mu_r: float, r_i: float, r_eff: float) -> float:
    """LIGGGHTS ``rolling_friction epsd2`` coefficientRollingFriction for the study's
    constant torque μ_r·F_n·R_i.

    epsd2 is an elastic–plastic rolling spring (stiffness k_t·R*², derived by the engine
    from the tangential stiffness, so it needs no input of its own) whose torque is capped
    at μ_roll·|F_n|·R*, R* = R_i on a wall. Once rolling, the torque is the cap: the same cap
    as LAMMPS ``rolling sds``, hence the same mapping μ_roll = μ_r·R_i/R* (2μ_r between equal
    spheres, μ_r on a wall)."""
    return rolling_friction_input(mu_r, r_i, r_eff)


SPHERE_INERTIA = 0.4
"""A solid sphere's moment of inertia over m·R²."""

ROLLING_REFERENCE_OVERLAP = 0.01
"""Overlap, as a fraction of R*, at which the rolling spring's normal stiffness is taken."""


def rolling_stiffness_input(mu_roll: float, e_eff: float, r_eff: float) -> float:
    """LAMMPS ``rolling sds`` k_roll (N/m).

    Ai et al. (2011) give the rolling torque stiffness k_r = 2.25·k_n·μ²·R*²; LAMMPS' torque
    is R*·k_roll·ξ with ξ ≈ R*·θ, so k_roll = 2.25·k_n·μ². k_n is the Hertz stiffness at an
    overlap of ROLLING_REFERENCE_OVERLAP·R*: the spring only needs to reach the torque limit
    within a small rotation, the limit (μ_roll) carries the physics."""
    k_n = hertz_normal_stiffness(e_eff, r_eff, ROLLING_REFERENCE_OVERLAP * r_eff)
    return 2.25 * k_n * mu_roll ** 2


def rolling_damping_input(k_roll: float, m_eff: float, restitution: float) -> float:
    """LAMMPS ``rolling sds`` γ_roll (N·s/m): the rolling spring damped at the same ratio
    |β| as the normal contact of restitution e, γ = 2|β|√(m* k_roll)."""
    return 2 * abs(tsuji_beta(restitution)) * math.sqrt(m_eff * k_roll)


# --- mirror planes ----------------------------------------------------------------------
#
# A sector of an axisymmetric heap stands for the whole when each grain near a cut plane meets
# what it would meet in the whole: its own mirror image. The image sits across the plane at
# twice the grain's distance, moves as its reflection and spins as the reflection of a
# pseudovector. So the pair's overlap is twice the grain's overlap δ with the plane, R* = R/2,
# m* = m/2; its normal relative speed is twice the grain's, its sliding speed is zero (the
# image's surface moves as the grain's at the contact point), its relative rolling speed is
# the grain's own R·ω × n, and it has no relative twist. A wall fix sees R* = R, m* = m and
# the grain's δ, so it reproduces that pair with the inputs below.

def mirror_modulus(e_eff_pair: float) -> float:
    """E* (Pa) of the plane contact: Hertz's (4/3)E*√R* δ^(3/2) of the grain–image pair at
    overlap 2δ and R* = R/2 is (4/3)(2E*)√R δ^(3/2)."""
    return 2.0 * e_eff_pair


def mirror_surface_energy(gamma_pair: float) -> float:
    """Surface energy (J/m²) of the plane contact: the pair's pull-off force is ∝ γ·R/2, the
    plane's ∝ γ·R. Under JKR the contact radius and the overlap then follow too (a³ ∝ R*/E*,
    δ = a²/R* − √(c·γ·a/E*) halve with the grain's δ)."""
    return 0.5 * gamma_pair


def mirror_rolling_inputs(mu_roll_pair: float, k_roll_pair: float,
                          gamma_roll_pair: float) -> tuple[float, float, float]:
    """(μ_roll, k_roll N/m, γ_roll N·s/m) of the plane contact. LAMMPS' rolling torque, its
    spring, its dashpot and its cap μ_roll·F_n, is R* times a force on the rolling
    displacement, which is the same for the pair and the plane (R·ω × n); R* = R/2 for the
    pair and R for the plane, so every input halves."""
    return 0.5 * mu_roll_pair, 0.5 * k_roll_pair, 0.5 * gamma_roll_pair


def mirror_sjkr_energy_density(k_pair: float) -> float:
    """LIGGGHTS SJKR energy density k (J/m³) of the plane contact: SJKR attracts with k times
    2πR*δ, and the pair's R*·δ (R/2 at overlap 2δ) is the plane's (R at δ): the pair's k."""
    return k_pair


def mirror_epsd2_rolling_input(mu_roll_pair: float) -> float:
    """LIGGGHTS ``epsd2`` coefficientRollingFriction of the plane contact: its torque cap
    μ_roll·|F_n|·R* is the pair's at R* = R/2 and the plane's at R* = R, so it halves. The
    spring, k_t·R*², the engine derives from the tangential stiffness: on a rigid plane it
    is four times the pair's (twice the pair's k_t times R², against the pair's k_t·R²/4
    turned twice as far by the image's opposite spin), the stiffness a grain meets on the
    steel; the torque reaches the same cap in a quarter of the rotation."""
    return 0.5 * mu_roll_pair


def timestep(fraction: float, r_min: float, density: float, shear_modulus: float,
             poisson: float) -> float:
    """Timestep (s) as a fraction of the Rayleigh time of the smallest sphere."""
    return fraction * rayleigh_time(r_min, density, shear_modulus, poisson)


def tangential_damping_ratio(e_eff: float, g_eff: float) -> float:
    """η_t/η_n of the Hertz–Mindlin damping form: both use the same β with their own
    stiffness, so η_t/η_n = √(S_t/S_n) = √(8G*/(2E*)). LAMMPS takes it as x_γ,t."""
    return math.sqrt(4.0 * g_eff / e_eff)


def neighbor_skin(d_min: float) -> float:
    """Neighbour-list skin (m): half the smallest diameter. Grains move far less than that
    between rebuilds at a stable timestep, and a larger skin only adds pairs to check."""
    return 0.5 * d_min
