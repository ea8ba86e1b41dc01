"""The calibration's verdict and its cache: an entry is served only for the request it was
made for and as it was written; a damaged file, an edit or a miss is never served silently.

The search's collisions are replaced by a known rebound law e(input) (monotone, with a
jump where the JKR neck would break on a whole step); what is tested is what the code does
with the rebounds, not the engine (tests/integration/test_lammps_two_body.py runs that)."""

import json
from dataclasses import replace

import pytest

from dem_orch import calibration as cal
from dem_orch.calibration import Conditions
from dem_orch.engines.lammps import Contact
from dem_orch.engines.profiles import CAPABILITIES, EngineProfile
from dem_orch.errors import EngineError, RunUnstable

PROFILE = EngineProfile("lammps", "/usr/bin/lmp", "29 Sep 2021 - Update 2", None, {},
                        CAPABILITIES["lammps"][0][1])
CONTACT = Contact("jkr", 5e7, 0.25, 0.185, "tsuji", 0.0, 4.6e7, 0.93, 0.192, 0.172, 900.0,
                  0.64, 5e7, 0.249)
COND = Conditions(0.004, 2530.0, 0.5, 0.3, 2e7, 0.25)


def smooth(x):
    """e rises linearly with the tsuji input, 0 → 0.05, 1 → 0.95."""
    return 0.05 + 0.9 * x


def jump(at, low, high):
    """e rises slowly and jumps from ``low`` to ``high`` at input ``at``."""
    return lambda x: low - 0.1 * (at - x) if x < at else high + 0.1 * (x - at)


@pytest.fixture
def engine(monkeypatch, tmp_path):
    """The rebound law the search sees (set ``engine.law``) and the number of calls."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(cal, "_NOTED", set())

    class Engine:
        law = staticmethod(smooth)
        calls = 0
    e = Engine()

    def measure(profile, kind, contact, cond):
        e.calls += 1
        return e.law(contact.damping_input)
    monkeypatch.setattr(cal, "measure_restitution", measure)
    return e


def cache_file():
    return cal._cache_path()


def test_a_smooth_law_calibrates_within_tolerance_and_is_cached(engine, capsys):
    r = cal.calibrate(PROFILE, "pp", CONTACT, COND)
    assert r["measured"] == pytest.approx(0.249, abs=cal.TOLERANCE)
    assert r["input"] == pytest.approx((0.249 - 0.05) / 0.9, abs=0.003)
    calls = engine.calls
    again = cal.calibrate(PROFILE, "pp", CONTACT, COND)
    assert again == r and engine.calls == calls          # served, no collision run
    assert capsys.readouterr().err == ""
    (entry,) = json.loads(cache_file().read_text()).values()
    # The entry carries the inputs that made it, and a checksum over all of it.
    assert entry["state"]["cond"] == COND.__dict__ and entry["state"]["kind"] == "pp"
    assert entry["checksum"] == cal._checksum(entry)


@pytest.mark.parametrize("law, damping", [
    # LIGGGHTS SJKR's shape: the pair sticks below 0.29, then e rises steeply
    (lambda x: 1.42 * max(0.0, x - 0.29) + 0.2 * max(0.0, x - 0.29) ** 0.5, "tsuji"),
    # an open-ended damping coefficient (LAMMPS 2025 viscoelastic): e falls over decades
    (lambda x: 1.0 / (1.0 + (x / 1.2e6) ** 2), "viscoelastic"),
])
def test_the_search_takes_a_few_trials_where_bisection_took_a_dozen(engine, law, damping):
    engine.law = law
    r = cal.calibrate(PROFILE, "pp", replace(CONTACT, damping=damping), COND)
    assert r["measured"] == pytest.approx(0.249, abs=cal.TOLERANCE)
    # Bisection from the same brackets took 12 (tsuji) and 22 (viscoelastic) trials.
    assert engine.calls == r["runs"] <= 8


def test_a_miss_within_half_a_step_is_kept_with_a_notice(engine, capsys):
    engine.law = jump(0.3, 0.246, 0.2517)   # best point 0.2517 or 0.246: off by 0.0027–0.003
    r = cal.calibrate(PROFILE, "pp", CONTACT, COND)
    assert cal.TOLERANCE < abs(r["measured"] - 0.249) <= cal.STEP_TOLERANCE
    err = capsys.readouterr().err
    assert "calibrates to" in err and "JKR neck breaks on a whole timestep" in err
    # Once per process: served from the cache again, it is not repeated ...
    cal.calibrate(PROFILE, "pp", CONTACT, COND)
    assert capsys.readouterr().err == ""
    # ... but the next process (a later dem-run) is told again: the miss is never silent.
    cal._NOTED.clear()
    cal.calibrate(PROFILE, "pp", CONTACT, COND)
    assert "calibrates to" in capsys.readouterr().err


def _unstable_above(limit, law):
    """``law`` below the damping input ``limit``; above it the collision blows up, as LAMMPS
    2025's viscoelastic contact does at 0.45 T_R past about 1.3e7 (docs/stability.md)."""
    def measured(x):
        if x > limit:
            raise RunUnstable(f"collision at damping input {x:g} lost its spheres")
        return law(x)
    return measured


def test_an_open_search_that_steps_past_the_stable_damping_closes_in_below_it(engine):
    # e = 0.249 at 1.2e7: the tenfold step from 1e7 to 1e8 blows up, 1e7·√10 too.
    engine.law = _unstable_above(2e7, lambda x: 1.0 / (1.0 + (x / 6.9e6) ** 2))
    r = cal.calibrate(PROFILE, "pp", replace(CONTACT, damping="viscoelastic"), COND)
    assert r["measured"] == pytest.approx(0.249, abs=cal.TOLERANCE)
    assert 1e7 < r["input"] < 2e7


def _thrown_apart_above(limit, law):
    """``law`` below the damping input ``limit``; above it the explicit step overshoots the
    damping force and throws the pair apart at under 1.05 times its approach speed, which
    reads as a rebound: LAMMPS 2025's B1 pw collision at real sizes, 0.3 T_R, rebounds at
    0.258 at 1e7, 0.0004 at 6e7, 0.33 at 8e7 and 0.76 at 1e8."""
    return lambda x: law(x) if x <= limit else 0.76


def test_a_step_onto_a_rebound_that_rises_with_the_damping_closes_in_below_it(engine):
    # e = 0.249 at 1.05e7; the tenfold step from 1e7 lands on 0.76, above the target, so the
    # pair is never bracketed unless more damping rebounding faster counts as past the limit.
    engine.law = _thrown_apart_above(7e7, lambda x: 1.0 / (1.0 + (x / 6.1e6) ** 2))
    r = cal.calibrate(PROFILE, "pw", replace(CONTACT, damping="viscoelastic",
                                             restitution=0.248), COND)
    assert r["measured"] == pytest.approx(0.248, abs=cal.TOLERANCE)
    assert 1e7 < r["input"] < 1.1e7


def test_a_target_only_past_the_rising_rebound_is_refused_with_a_smaller_timestep(engine):
    engine.law = _thrown_apart_above(1.5e7, lambda x: 1.0 / (1.0 + (x / 3e6) ** 2))
    with pytest.raises(RunUnstable, match="rebounded faster at damping input .* use "
                                          "--dt-fraction"):
        cal.calibrate(PROFILE, "pp", replace(CONTACT, damping="viscoelastic", restitution=0.02),
                      COND)
    assert not cache_file().exists()


def test_a_target_past_the_stable_damping_is_refused_with_a_smaller_timestep(engine):
    engine.law = _unstable_above(1.5e7, lambda x: 1.0 / (1.0 + (x / 3e6) ** 2))
    with pytest.raises(RunUnstable, match="lost its spheres"):
        cal.calibrate(PROFILE, "pp", replace(CONTACT, damping="viscoelastic", restitution=0.02),
                      COND)
    assert not cache_file().exists()


def test_a_collision_that_loses_its_spheres_or_gains_energy_names_a_smaller_timestep(
        monkeypatch):
    def lost(profile, deck):
        raise EngineError("lammps failed: ERROR: Lost atoms: original 16 current 0; log: x")
    monkeypatch.setattr(cal, "run_scratch", lost)
    cond = replace(COND, dt_fraction=0.45)
    with pytest.raises(RunUnstable, match=r"lost its spheres: at dt 0\.45 T_R .* use "
                                          r"--dt-fraction 0\.23 or less$"):
        cal.measure_restitution(PROFILE, "pp", CONTACT, cond)
    _printed(monkeypatch, ["DEMORCH_RESULT 0.65 1e-4"] * cal.COLLISION_PHASES)
    with pytest.raises(RunUnstable, match=r"rebounded at 1\.30 times its approach speed"):
        cal.measure_restitution(PROFILE, "pp", CONTACT, cond)
    # An undamped contact rebounds at 1 within the integration's error: a measurement.
    _printed(monkeypatch, ["DEMORCH_RESULT 0.5002 1e-4"] * cal.COLLISION_PHASES)
    assert cal.measure_restitution(PROFILE, "pp", CONTACT, cond) == pytest.approx(1.0004)


def test_a_target_out_of_reach_is_an_error_naming_the_fix_and_is_not_cached(engine):
    engine.law = jump(0.3, 0.158, 0.40)     # cohesion captures or releases the pair
    with pytest.raises(EngineError, match=r"restitution 0\.249 \(pp\) calibrates to 0\.158"
                                          r"\d, off by 0\.09\d: out of reach .* lower the "
                                          r"surface energy gamma or raise the scene's "
                                          r"\[calibration\] impact_speed"):
        cal.calibrate(PROFILE, "pp", CONTACT, COND)
    assert not cache_file().exists()


def test_a_miss_of_one_collision_per_trial_is_now_an_error(engine):
    """One collision per trial calibrated B1 pp on LAMMPS 2021 to 0.2577 for 0.249 (the
    target inside one 0.027 jump of e(input)) and was kept with a notice; the phase mean's
    jumps are a tenth of that, so a miss that large means the contact cannot reach it."""
    engine.law = jump(0.3, 0.2307, 0.2577)
    with pytest.raises(EngineError, match=r"calibrates to 0\.2577, off by 0\.009"):
        cal.calibrate(PROFILE, "pp", CONTACT, COND)


def _cached(engine):
    cal.calibrate(PROFILE, "pp", CONTACT, COND)
    stored = json.loads(cache_file().read_text())
    (key,) = stored
    return stored, key


@pytest.mark.parametrize("edit, words", [
    (lambda e: e.update(input=0.9), "edited since it was written"),
    (lambda e: e.update(measured=float("nan")) or e.update(checksum="x"), "outside 0–1"),
    (lambda e: e.update(input=-3.0), "damping input -3.0 is outside"),
    (lambda e: e.update(target=0.3), "target is 0.3, not 0.249"),
    (lambda e: e["conditions"].update(speed=2.0), "conditions is"),
    (lambda e: e.update(profile="lammps-20250722u4"), "profile is 'lammps-20250722u4'"),
    (lambda e: e["state"].update(templates="0" * 64), "made from other inputs"),
    (lambda e: e.update(measured=0.158), "misses the target by more than"),
])
def test_an_edited_or_foreign_entry_is_calibrated_again(engine, capsys, edit, words):
    stored, key = _cached(engine)
    edit(stored[key])
    cache_file().write_text(json.dumps(stored, allow_nan=True))
    calls = engine.calls
    r = cal.calibrate(PROFILE, "pp", CONTACT, COND)
    assert engine.calls > calls and r["measured"] == pytest.approx(0.249, abs=cal.TOLERANCE)
    err = capsys.readouterr().err
    assert f"entry {key} (pp) not used" in err and words in err, err
    assert cal.entry_problem(json.loads(cache_file().read_text())[key], PROFILE, "pp",
                             CONTACT, COND) is None


def test_an_entry_written_before_checksums_is_served_when_it_matches(engine, capsys):
    stored, key = _cached(engine)
    legacy = {k: v for k, v in stored[key].items() if k not in ("checksum", "state")}
    cache_file().write_text(json.dumps({key: legacy}))
    calls = engine.calls
    assert cal.calibrate(PROFILE, "pp", CONTACT, COND)["input"] == legacy["input"]
    assert engine.calls == calls and capsys.readouterr().err == ""


@pytest.mark.parametrize("data", [b"{not json", b"[1, 2]", b"\xff\xfe{}", b""])
def test_a_damaged_cache_file_is_kept_aside_and_calibrated_again(engine, capsys, data):
    cache_file().parent.mkdir(parents=True, exist_ok=True)
    cache_file().write_bytes(data)
    r = cal.calibrate(PROFILE, "pp", CONTACT, COND)
    assert r["measured"] == pytest.approx(0.249, abs=cal.TOLERANCE)
    assert "is damaged" in capsys.readouterr().err
    aside = cache_file().with_name("calibration.json.damaged")
    assert aside.read_bytes() == data
    assert list(json.loads(cache_file().read_text())) == [cal._key(PROFILE, "pp", CONTACT,
                                                                   COND)]


def _calibrate_target(target):
    cal.calibrate(PROFILE, "pp", replace(CONTACT, restitution=target), COND)


def test_writers_at_once_lose_no_entry(engine):
    # Processes forked with the same rebound law calibrate six targets at the same time;
    # each merges its entry into the file under the lock, so all six are there.
    import multiprocessing
    targets = [0.20, 0.22, 0.24, 0.26, 0.28, 0.30]
    with multiprocessing.get_context("fork").Pool(6) as pool:
        pool.map(_calibrate_target, targets)
    stored = json.loads(cache_file().read_text())
    assert sorted(e["target"] for e in stored.values()) == targets
    assert not list(cache_file().parent.glob(".*.tmp"))


# --- one trial: the mean over the sub-step phases --------------------------------------------

def _printed(monkeypatch, lines):
    monkeypatch.setattr(cal, "run_scratch", lambda profile, deck: "\n".join(
        ["LAMMPS (29 Sep 2021 - Update 2)", *lines, "Total wall time: 0:00:00"]))


def test_a_trial_is_the_mean_rebound_over_its_phases_with_a_stuck_pair_as_zero(monkeypatch):
    """Half the phases rebound at 0.30 m/s, a quarter at 0.20, a quarter stick (final gap
    ≤ 0): at 0.5 m/s the mean restitution is (0.5·0.6 + 0.25·0.4 + 0.25·0) = 0.4."""
    k = cal.COLLISION_PHASES
    lines = (["DEMORCH_RESULT 0.30 1e-4"] * (k // 2) + ["DEMORCH_RESULT 0.20 1e-4"] * (k // 4)
             + ["DEMORCH_RESULT 0.25 -1e-6"] * (k // 4))
    _printed(monkeypatch, lines)
    assert cal.measure_restitution(PROFILE, "pp", CONTACT, COND) == pytest.approx(0.4)


def test_a_trial_missing_a_phase_is_an_engine_error(monkeypatch):
    _printed(monkeypatch, ["DEMORCH_RESULT 0.30"] * (cal.COLLISION_PHASES - 1))
    with pytest.raises(EngineError, match=f"printed {cal.COLLISION_PHASES - 1} results of"):
        cal.measure_restitution(PROFILE, "pp", CONTACT, COND)
