"""Numerical stability: cheap checks before the engine starts, checks on the engine's thermo
output while it runs, and on the frames after it. Each failure names the cause and the fix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from . import physics as ph
from .dumps import Frame
from .errors import InputError, RunUnstable

#: Hertz theory is a small-strain law: past ~10 % of the radius the contact circle reaches a
#: third of the radius, neighbouring contacts on one grain interact, and forces are wrong.
MAX_OVERLAP_FRACTION = 0.10
#: A Hertz impact integrated in fewer steps than this overshoots its peak overlap by tens of
#: per cent and gains energy (velocity Verlet on a stiffening spring).
MIN_STEPS_PER_CONTACT = 4
#: the timestep fraction the presets for results use, stable across the matrix of
#: docs/stability.md
SAFE_DT_FRACTION = 0.3
#: Kinetic energy above this multiple of all potential energy the grains could release means
#: the integration creates energy.
ENERGY_MARGIN = 1.0


@dataclass(frozen=True)
class Impact:
    """The hardest collision of a scene: the smallest grains meeting at ``speed`` (m/s)."""

    radius: float
    speed: float


def fastest_impact(drop_height: float, r_min: float) -> Impact:
    """Free fall over ``drop_height`` (m): the speed a grain reaches when the loose fill
    compacts under it."""
    return Impact(r_min, math.sqrt(2 * ph.G_EARTH * drop_height))


def preflight(impact: Impact, density: float, shear_modulus: float, poisson: float,
              dt: float, dt_fraction: float) -> dict:
    """Predicted peak overlap and steps per contact of the hardest impact; raises InputError
    naming the fix when either is out of bounds. Returns the predictions."""
    e = ph.youngs_modulus(shear_modulus, poisson)
    e_eff = ph.effective_modulus(e, poisson)
    r_eff = ph.effective_radius(impact.radius, impact.radius)
    m = ph.sphere_mass(impact.radius, density)
    m_eff = ph.effective_mass(m, m)
    overlap = ph.hertz_max_overlap(m_eff, r_eff, e_eff, impact.speed)
    steps = ph.hertz_contact_time(m_eff, r_eff, e_eff, impact.speed) / dt
    frac = overlap / impact.radius
    if frac > MAX_OVERLAP_FRACTION:
        # δ ∝ E^(-2/5): the modulus that brings the overlap to the limit.
        g_needed = shear_modulus * (frac / MAX_OVERLAP_FRACTION) ** 2.5
        raise InputError(f"model shear modulus {shear_modulus:.3g} Pa is too soft: a "
                         f"{impact.speed:.2f} m/s impact of the smallest grains overlaps "
                         f"{frac:.0%} of R (limit {MAX_OVERLAP_FRACTION:.0%}); use "
                         f"--shear-modulus {_round_up(g_needed):.2g} or more")
    if steps < MIN_STEPS_PER_CONTACT:
        allowed = dt_fraction * steps / MIN_STEPS_PER_CONTACT
        raise InputError(f"dt is {dt_fraction:g} T_R: a {impact.speed:.2f} m/s impact lasts "
                         f"only {steps:.1f} steps (at least {MIN_STEPS_PER_CONTACT}); use "
                         f"--dt-fraction {math.floor(allowed * 100) / 100:g} or less")
    return {"overlap_fraction": frac, "steps_per_contact": steps, "impact_speed": impact.speed}


def _round_up(x: float) -> float:
    mag = 10 ** math.floor(math.log10(x))
    return math.ceil(x / mag) * mag


def potential_energy(z: np.ndarray, radii: np.ndarray, density: float) -> float:
    """Gravitational energy (J) of the grains above the plate (z = 0)."""
    return float(np.sum(ph.sphere_mass(radii, density) * ph.G_EARTH * (z - radii)))


def safer_dt_fraction(dt_fraction: float) -> float:
    """The fraction a refusal at ``dt_fraction`` suggests: half of it, at most the safe one."""
    return min(SAFE_DT_FRACTION, round(dt_fraction / 2, 2))


class EnergyWatch:
    """Checks each thermo row: the grains cannot hold more kinetic energy than the potential
    energy they started with (the cone's lift adds a negligible amount)."""

    def __init__(self, bound: float, dt_fraction: float):
        self.bound = ENERGY_MARGIN * bound
        self.dt_fraction = dt_fraction

    def __call__(self, t: float, ke: float) -> None:
        if not math.isfinite(ke) or ke > self.bound:
            raise RunUnstable(f"kinetic energy {ke:.3g} J at t = {t:.3f} s exceeds all the "
                              f"potential energy the grains hold ({self.bound:.3g} J): the "
                              f"integration is unstable at dt {self.dt_fraction:g} T_R; use "
                              f"--dt-fraction {safer_dt_fraction(self.dt_fraction):g} or less")


def max_overlap_fraction(frame: Frame) -> float:
    """Largest overlap between two grains in a frame, as a fraction of the smaller radius."""
    pos, r = frame.positions, frame["radius"]
    if len(r) < 2:
        return 0.0
    pairs = cKDTree(pos).query_pairs(2 * float(r.max()), output_type="ndarray")
    if not len(pairs):
        return 0.0
    i, j = pairs[:, 0], pairs[:, 1]
    gap = np.linalg.norm(pos[i] - pos[j], axis=1) - r[i] - r[j]
    return float(max(0.0, np.max(-gap / np.minimum(r[i], r[j]))))


def check_overlaps(frames: list[Frame], shear_modulus: float, dt_fraction: float) -> float:
    """The largest overlap over the frames; raises RunUnstable above the limit."""
    worst = max((max_overlap_fraction(f) for f in frames), default=0.0)
    if worst > MAX_OVERLAP_FRACTION:
        # One decimal: just above the limit must not read as the limit itself.
        raise RunUnstable(f"max overlap reached {worst:.1%} of R (limit "
                          f"{MAX_OVERLAP_FRACTION:.0%}) at dt {dt_fraction:g} T_R and G "
                          f"{shear_modulus:.3g} Pa; use --dt-fraction "
                          f"{safer_dt_fraction(dt_fraction):g} or less, or a stiffer "
                          "--shear-modulus")
    return worst
