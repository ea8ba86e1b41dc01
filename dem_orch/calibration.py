"""Restitution → engine damping input, calibrated by two-body collisions on the real engine.

No engine's damping input is the measured restitution: LAMMPS 2021's ``tsuji`` input 0.249
gives 0.39, 2025 has only size- and speed-dependent damping, and JKR adhesion lowers the
rebound further; LIGGGHTS delivers its coefficientRestitution only without cohesion (SJKR
takes B1's 0.249 down to 0.14). So the input is found by a bracketed search on collisions
run at the conditions of the scene (grain size, model modulus, timestep, impact speed), and
cached by those.

Each trial is the mean rebound of collisions started a fraction of a step apart
(``engines.base.COLLISION_PHASES``): with JKR cohesion the neck breaks on a whole timestep,
so one collision's rebound depends on where the step grid falls (LAMMPS 2021, B1 pp at
0.3 T_R: 0.217–0.263 for one input) and jumps between inputs a thousandth apart. One
collision per trial calibrated every LAMMPS 2021 mix's pp restitution to 0.2576–0.2589,
whatever its target (0.246–0.257), because the targets fell inside one jump; the mean over
the phases, the rebound a scene's collisions have on average, moves smoothly with the input.

The verdict. A miss within ``TOLERANCE`` is a calibration; within ``STEP_TOLERANCE`` (what
is left of the jumps in the mean) it is kept with a notice naming the miss; beyond it the
target is out of this contact's reach (the cohesion holds or releases the pair whatever the
damping) and the calibration is an error naming the fix.

The cache. ``$XDG_CACHE_HOME/dem_orch/calibration.json`` maps a key (the hash of the engine
build, the calibration templates, the contact without its damping input and the conditions)
to the result and those inputs. On load an entry is checked against the request (engine
build, kind, conditions, target), its numbers for range and its checksum for edits; an
entry that fails is calibrated again, with a notice. A damaged file is moved aside. Writes
hold a lock on ``calibration.json.lock``, merge with what other processes wrote meanwhile,
and replace the file atomically.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from .engines import template
from .engines.base import COLLISION_PHASES
from .engines.lammps import Contact
from .engines.profiles import EngineProfile
from .errors import EngineError, RunUnstable
from .execute import run_scratch
from .paths import user_cache
from .stability import safer_dt_fraction
from .workspace import notice, write_atomic

#: damping model → (lowest input, highest input, does e rise with the input?)
BRACKETS = {"tsuji": (1e-3, 0.999, True), "viscoelastic": (0.0, 1e10, False),
            # LIGGGHTS refuses coefficientRestitution <= 0.05; 1 is undamped.
            "coefficientRestitution": (0.06, 1.0, True)}
#: where an open-ended model's search starts, and how many tenfold steps it may take: the
#: slump presets' viscoelastic inputs (LAMMPS 2025, ×2.5 grains) calibrate to 1.7–2.0e6
OPEN_START = 1e6
OPEN_STEPS = 10
TOLERANCE = 0.001   # |e_measured − e_target| at which the search stops: the last digit
#: of the measured restitutions (0.249); the nine mixes' targets are 0.001–0.011 apart
#: the largest miss kept (with a notice): twice the largest rise of the phase mean e(input)
#: between inputs 0.0005 apart (0.0021 where one phase's neck breaks a step earlier; LAMMPS
#: 2021, B1 pp, 0.3 T_R), for conditions whose jumps are larger (coarser steps, stronger
#: cohesion). One collision per trial jumped by 0.027 there.
STEP_TOLERANCE = 0.004
#: the search's name in a cache entry's state
SEARCH = "illinois"
#: what LAMMPS stops with when a collision's spheres fly out of its box
LOST_ATOMS = "Lost atoms"
#: an undamped contact (LIGGGHTS' coefficientRestitution 1, the top of its bracket) rebounds
#: at 1 within the integration's error; faster than this, the integration makes energy
#: (LAMMPS 2025's viscoelastic contact at 0.45 T_R past its stable damping: 1.28–3.6)
MAX_REBOUND = 1.05
#: an open-ended search that steps into a damping the integration cannot follow halves the
#: step's logarithm this many times, closing in on the stable side
OPEN_RETREATS = 4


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
    """Mean rebound over approach speed of the head-on collisions of one calibration deck,
    one per sub-step phase (``engines.base.COLLISION_PHASES``); a collision whose bodies
    stick counts 0.

    ``contact`` is the engine's own (``template(profile.engine).contacts``). A deck that
    also prints the final surface gap (m) counts a pair still touching as stuck.
    """
    deck = template(profile.engine).render_collision(kind, contact, **asdict(cond))

    def unstable(what: str) -> RunUnstable:
        return RunUnstable(f"{profile.engine}: the {kind} calibration collision at damping "
                           f"input {contact.damping_input:g} {what}: at dt "
                           f"{cond.dt_fraction:g} T_R the integration cannot follow so strong "
                           "a damping; use --dt-fraction "
                           f"{safer_dt_fraction(cond.dt_fraction):g} or less")
    try:
        text = run_scratch(profile, deck)
    except EngineError as exc:
        if LOST_ATOMS not in str(exc):
            raise
        raise unstable("lost its spheres") from None
    rebounds = []
    for line in text.splitlines():
        if line.startswith("DEMORCH_RESULT"):
            values = [float(v) for v in line.split()[1:]]
            stuck = len(values) > 1 and values[1] <= 0
            rebounds.append(0.0 if stuck else max(0.0, values[0] / cond.speed))
    if len(rebounds) != COLLISION_PHASES:
        raise EngineError(f"{profile.engine}: collision run printed {len(rebounds)} results "
                          f"of {COLLISION_PHASES}")
    e = sum(rebounds) / len(rebounds)
    if e > MAX_REBOUND:
        raise unstable(f"rebounded at {e:.2f} times its approach speed")
    return e


def _cache_path() -> Path:
    return user_cache() / "calibration.json"


def _state(profile: EngineProfile, kind: str, contact: Contact, cond: Conditions) -> dict:
    """What a calibration's result depends on."""
    h = hashlib.sha256()
    for path in template(profile.engine).calibration_templates():
        h.update(path.name.encode())
        h.update(path.read_bytes())
    # The tolerance and the search too: an entry searched to a looser tolerance is not a
    # calibration to this one, and another search stops at another input within it.
    return {"profile": profile.key, "templates": h.hexdigest(), "kind": kind,
            "contact": asdict(replace(contact, damping_input=0.0)), "cond": asdict(cond),
            "tolerance": TOLERANCE, "search": SEARCH}


def _key(profile: EngineProfile, kind: str, contact: Contact, cond: Conditions) -> str:
    state = _state(profile, kind, contact, cond)
    return hashlib.sha256(json.dumps(state, sort_keys=True).encode()).hexdigest()[:20]


def _checksum(entry: dict) -> str:
    body = {k: v for k, v in entry.items() if k != "checksum"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value)


def entry_problem(entry, profile: EngineProfile, kind: str, contact: Contact,
                  cond: Conditions) -> str | None:
    """Why a cached entry cannot stand for this calibration (None: it can): another engine
    build, kind, conditions or target than asked for, numbers out of range, or content
    edited since it was written (its checksum). Entries written before checksums were kept
    are checked on everything but the checksum."""
    if not isinstance(entry, dict):
        return "not a JSON object"
    for field_, want in (("profile", profile.key), ("kind", kind),
                         ("conditions", asdict(cond)), ("target", contact.restitution)):
        if entry.get(field_) != want:
            return f"{field_} is {entry.get(field_)!r}, not {want!r}"
    if "state" in entry and entry["state"] != _state(profile, kind, contact, cond):
        return "made from other inputs"
    lo, hi, _ = BRACKETS[contact.damping]
    x, e = entry.get("input"), entry.get("measured")
    if not (_number(x) and lo <= x <= hi):
        return f"damping input {x!r} is outside {lo}–{hi}"
    if not (_number(e) and 0.0 <= e <= 1.0):
        return f"measured restitution {e!r} is outside 0–1"
    if abs(e - contact.restitution) > STEP_TOLERANCE:
        return f"measured {e:.4f} misses the target by more than {STEP_TOLERANCE}"
    if "checksum" in entry and entry["checksum"] != _checksum(entry):
        return "edited since it was written (checksum)"
    return None


def _load(cache: Path) -> dict:
    """The cache's entries; a damaged file is moved aside (``.damaged``) and counts as
    empty."""
    try:
        stored = json.loads(cache.read_text(encoding="utf-8"))
        if isinstance(stored, dict):
            return stored
        problem = "not a JSON object"
    except FileNotFoundError:
        return {}
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        problem = str(exc)
    aside = cache.with_name(cache.name + ".damaged")
    try:
        cache.replace(aside)
    except OSError:
        aside = cache
    notice(f"calibration cache {cache} is damaged ({problem}); kept as {aside}; calibrating "
           "again")
    return {}


def _store(cache: Path, key: str, entry: dict) -> None:
    """Add ``entry`` under ``key``: under the cache's lock, merged with the file as it is
    now, replaced atomically."""
    cache.parent.mkdir(parents=True, exist_ok=True)
    with open(cache.with_name(cache.name + ".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        stored = _load(cache)
        stored[key] = entry | {"checksum": _checksum(entry)}
        write_atomic(cache, json.dumps(stored, indent=1, sort_keys=True))


#: calibrations whose miss this process has already told of
_NOTED: set[str] = set()


def _verdict(profile: EngineProfile, kind: str, contact: Contact, cond: Conditions,
             entry: dict) -> None:
    """A notice for a miss the JKR step explains; an error for one nothing but the contact's
    own reach explains."""
    miss = abs(entry["measured"] - entry["target"])
    where = (f"{profile.engine}: restitution {entry['target']} ({kind}) calibrates to "
             f"{entry['measured']:.4f}")
    if miss > STEP_TOLERANCE:
        raise EngineError(f"{where}, off by {miss:.3f}: out of reach of damping "
                          f"{contact.damping} at {cond.speed:g} m/s (the cohesion holds or "
                          f"releases the pair whatever the damping); lower the surface "
                          f"energy gamma or raise the scene's [calibration] impact_speed")
    if miss > TOLERANCE and _key(profile, kind, contact, cond) not in _NOTED:
        _NOTED.add(_key(profile, kind, contact, cond))
        notice(f"{where}, off by {miss:.4f} (> {TOLERANCE}): the JKR neck breaks on a whole "
               f"timestep, so the rebound jumps past the target; a smaller dt_fraction "
               f"narrows the jump")


def _past_stable(profile: EngineProfile, kind: str, cond: Conditions, x: float, step: float,
                 e_at) -> RunUnstable | None:
    """Whether an open-ended damping's step up from ``x`` to ``x·step`` went past what the
    integration follows: an error naming it if more damping rebounded faster (by more than
    the phase mean's jumps), None if not. Past its limit an explicit step overshoots the
    damping force, and the pair is thrown apart; below 1.05 times its approach speed that
    looks like a rebound (LAMMPS 2025, B1 pw at real sizes, 0.3 T_R: 0.258 at 1e7, 0.0004
    at 6e7, 0.33 at 8e7, 0.76 at 1e8), and a tenfold step from 1e7 lands past the target
    (1.05e7) on a rebound above it."""
    e_here, e_next = e_at(x), e_at(x * step)
    if step <= 1 or e_next <= e_here + STEP_TOLERANCE:
        return None
    return RunUnstable(f"{profile.engine}: the {kind} calibration collision rebounded faster at "
                       f"damping input {x * step:g} ({e_next:.3f}) than at {x:g} "
                       f"({e_here:.3f}): at dt {cond.dt_fraction:g} T_R the integration "
                       "cannot follow so strong a damping; use --dt-fraction "
                       f"{safer_dt_fraction(cond.dt_fraction):g} or less")


def calibrate(profile: EngineProfile, kind: str, contact: Contact, cond: Conditions,
              use_cache: bool = True) -> dict:
    """The damping input that makes ``contact`` rebound at ``contact.restitution``.

    Returns {"input", "measured", "target", "runs"}; raises if the target is out of reach
    of this damping model (e.g. JKR adhesion too strong for the impact speed).
    """
    key = _key(profile, kind, contact, cond)
    cache = _cache_path()
    if use_cache:
        stored = _load(cache)
        if key in stored:
            problem = entry_problem(stored[key], profile, kind, contact, cond)
            if problem is None:
                _verdict(profile, kind, contact, cond, stored[key])
                return {k: v for k, v in stored[key].items() if k not in ("checksum",
                                                                          "state")}
            notice(f"calibration cache {cache}: entry {key} ({kind}) not used: {problem}; "
                   "calibrating again")
    target = contact.restitution
    lo, hi, rising = BRACKETS[contact.damping]

    seen: dict[float, float] = {}

    def e_at(x: float) -> float:
        if x not in seen:
            seen[x] = measure_restitution(profile, kind, replace(contact, damping_input=x),
                                          cond)
        return seen[x]

    if not rising:
        # Open-ended models: step tenfold from OPEN_START, up while the rebound is above the
        # target, down while below, until two neighbouring steps bracket it.
        x = OPEN_START
        step = 10.0 if e_at(x) > target else 0.1
        retreats = 0
        for _ in range(OPEN_STEPS + OPEN_RETREATS):
            if not lo < x * step < hi:
                break
            try:
                past = _past_stable(profile, kind, cond, x, step, e_at)
            except RunUnstable as exc:
                past = exc
            if past:
                # Too strong a damping for the timestep: the target may still lie between
                # x and the unstable input. Shorter steps; refused when they run out.
                retreats += 1
                if retreats > OPEN_RETREATS:
                    raise past
                step = math.sqrt(step)
                continue
            crossed = (e_at(x * step) > target) != (e_at(x) > target)
            if crossed:
                break
            x *= step
        lo, hi = max(lo, min(x, x * step)), min(hi, max(x, x * step))
    e_lo, e_hi = e_at(lo), e_at(hi)
    if not (min(e_lo, e_hi) <= target <= max(e_lo, e_hi)):
        raise EngineError(f"{profile.engine}: restitution {target} ({kind}) is out of reach of"
                          f" damping {contact.damping} (inputs {lo}–{hi} give {e_lo:.3f}–"
                          f"{e_hi:.3f}) at {cond.speed} m/s; raise the impact speed or the "
                          "model shear modulus, or lower dt_fraction (a contact resolved in "
                          "too few steps rebounds too high)")
    # Regula falsi with the Illinois rule (an end kept twice has its miss halved): the phase
    # mean moves smoothly with the input, so the tolerance takes 4–6 trials where bisection
    # took 9–23. e(input) still steps where a phase's neck breaks a step earlier, so the
    # bracket is kept and the closest point seen is the result.
    best = min(((lo, e_lo), (hi, e_hi)), key=lambda p: abs(p[1] - target))
    f_lo, f_hi, kept = e_lo - target, e_hi - target, 0
    # An open-ended coefficient's bracket spans a decade: interpolate in its logarithm.
    to, back = (math.log, math.exp) if not rising and lo > 0 else (float, float)
    while hi - lo > 1e-5 * max(1.0, hi) and abs(best[1] - target) > TOLERANCE:
        x = back((to(lo) * f_hi - to(hi) * f_lo) / (f_hi - f_lo))
        if not lo < x < hi:
            x = back(0.5 * (to(lo) + to(hi)))
        e = e_at(x)
        best = min(best, (x, e), key=lambda p: abs(p[1] - target))
        if (e - target < 0) == (f_lo < 0):
            lo, f_lo = x, e - target
            f_hi, kept = (f_hi / 2 if kept == 1 else f_hi), 1
        else:
            hi, f_hi = x, e - target
            f_lo, kept = (f_lo / 2 if kept == -1 else f_lo), -1
    x, e = best
    result = {"input": x, "measured": e, "target": target, "runs": len(seen),
              "profile": profile.key, "kind": kind, "conditions": asdict(cond)}
    # An error leaves nothing in the cache: the next call tries again (after the fix).
    _verdict(profile, kind, contact, cond, result)
    _store(cache, key, result | {"state": _state(profile, kind, contact, cond)})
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
