"""Restitution → engine damping input, calibrated by two-body collisions on the real engine.

No engine's damping input is the measured restitution: LAMMPS 2021's ``tsuji`` input 0.249
gives 0.39, 2025 has only size- and speed-dependent damping, and JKR adhesion lowers the
rebound further; LIGGGHTS delivers its coefficientRestitution only without cohesion (SJKR
takes B1's 0.249 down to 0.14). So the input is found by bisection on collisions run at the
conditions of the scene (grain size, model modulus, timestep, impact speed), and cached by
those.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from .engines import template
from .engines.lammps import Contact
from .engines.profiles import EngineProfile
from .errors import EngineError
from .execute import run_scratch

#: damping model → (lowest input, highest input, does e rise with the input?)
BRACKETS = {"tsuji": (1e-3, 0.999, True), "viscoelastic": (0.0, 1e10, False),
            # LIGGGHTS refuses coefficientRestitution <= 0.05; 1 is undamped.
            "coefficientRestitution": (0.06, 1.0, True)}
TOLERANCE = 0.002   # |e_measured − e_target| at which the bisection stops


@dataclass(frozen=True)
class Conditions:
    """Where a collision is run: sphere radius (m), density (kg/m³), relative normal speed
    (m/s), and the run's timestep fraction, model shear modulus (Pa) and Poisson ratio."""

    radius: float
    density: float
    speed: float
    dt_fraction: float
    shear_modulus: float
    poisson: float


def measure_restitution(profile: EngineProfile, kind: str, contact: Contact,
                        cond: Conditions) -> float:
    """Rebound over approach speed of one head-on collision on the engine (0 if stuck).

    ``contact`` is the engine's own (``template(profile.engine).contacts``). A deck that
    also prints the final surface gap (m) counts a pair still touching as stuck.
    """
    deck = template(profile.engine).render_collision(kind, contact, **asdict(cond))
    text = run_scratch(profile, deck)
    for line in text.splitlines():
        if line.startswith("DEMORCH_RESULT"):
            values = [float(v) for v in line.split()[1:]]
            if len(values) > 1 and values[1] <= 0:
                return 0.0
            return max(0.0, values[0] / cond.speed)
    raise EngineError(f"{profile.engine}: collision run printed no result")


def _cache_path() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "dem_orch" / "calibration.json"


def _key(profile: EngineProfile, kind: str, contact: Contact, cond: Conditions) -> str:
    h = hashlib.sha256()
    for path in template(profile.engine).calibration_templates():
        h.update(path.name.encode())
        h.update(path.read_bytes())
    state = {"profile": profile.key, "templates": h.hexdigest(), "kind": kind,
             "contact": asdict(replace(contact, damping_input=0.0)), "cond": asdict(cond)}
    return hashlib.sha256(json.dumps(state, sort_keys=True).encode()).hexdigest()[:20]


def calibrate(profile: EngineProfile, kind: str, contact: Contact, cond: Conditions,
              use_cache: bool = True) -> dict:
    """The damping input that makes ``contact`` rebound at ``contact.restitution``.

    Returns {"input", "measured", "target", "runs"}; raises if the target is out of reach
    of this damping model (e.g. JKR adhesion too strong for the impact speed).
    """
    key = _key(profile, kind, contact, cond)
    cache = _cache_path()
    stored = json.loads(cache.read_text()) if cache.exists() else {}
    if use_cache and key in stored:
        return stored[key]
    target = contact.restitution
    lo, hi, rising = BRACKETS[contact.damping]

    def e_at(x: float) -> float:
        return measure_restitution(profile, kind, replace(contact, damping_input=x), cond)

    runs = 0
    if not rising:
        # Open-ended models: double the bracket until it damps below the target.
        hi_try = 1.0
        while e_at(hi_try) > target and hi_try < hi:
            hi_try *= 4
            runs += 1
        hi = min(hi, hi_try)
    e_lo, e_hi = e_at(lo), e_at(hi)
    runs += 2
    if not (min(e_lo, e_hi) <= target <= max(e_lo, e_hi)):
        raise EngineError(f"{profile.engine}: restitution {target} ({kind}) is out of reach of"
                          f" damping {contact.damping} (inputs {lo}–{hi} give {e_lo:.3f}–"
                          f"{e_hi:.3f}) at {cond.speed} m/s; raise the impact speed or the "
                          "model shear modulus")
    # e(input) is monotone but not continuous with JKR: the neck breaks on a whole step, so
    # the rebound can jump by a few hundredths. Keep the closest point seen.
    best = min(((lo, e_lo), (hi, e_hi)), key=lambda p: abs(p[1] - target))
    while hi - lo > 1e-5 * max(1.0, hi) and abs(best[1] - target) > TOLERANCE:
        x = 0.5 * (lo + hi)
        e = e_at(x)
        runs += 1
        best = min(best, (x, e), key=lambda p: abs(p[1] - target))
        if (e < target) == rising:
            lo = x
        else:
            hi = x
    x, e = best
    result = {"input": x, "measured": e, "target": target, "runs": runs,
              "profile": profile.key, "kind": kind, "conditions": asdict(cond)}
    cache.parent.mkdir(parents=True, exist_ok=True)
    stored = json.loads(cache.read_text()) if cache.exists() else {}
    stored[key] = result
    tmp = cache.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(stored, indent=1, sort_keys=True))
    tmp.replace(cache)
    return result


def measure_pulloff(profile: EngineProfile, kind: str, contact: Contact, radius: float,
                    density: float, rayleigh_time: float, speed: float | None = None) -> float:
    """Largest attractive force (N) while two touching spheres (pp) or a sphere and the
    plate (pw) are pulled apart quasi-statically at ``speed`` (m/s): the pull-off force.

    Where the pull starts and how far and fast it goes is the engine's cohesion law's
    (LAMMPS JKR: 1e-4 m/s through 2δ_c; LIGGGHTS SJKR: ``liggghts.pulloff_plan``); a
    ``speed`` given overrides the plan's.
    """
    dt = 0.05 * rayleigh_time
    tpl = template(profile.engine)
    plan = tpl.pulloff_plan(kind, contact, radius, density, dt)
    deck = tpl.render_pulloff(
        kind, contact, radius, density, speed or plan["speed"], dt=dt,
        overlap=plan["overlap"], travel=plan["travel"])
    text = run_scratch(profile, deck)
    forces = [row[1] for row in tpl.thermo_rows(text, 2)]
    if not forces:
        raise EngineError(f"{profile.engine}: pull-off run printed no forces")
    # Along +z the pulled body feels the attraction as a negative force.
    return max(0.0, -min(forces))
