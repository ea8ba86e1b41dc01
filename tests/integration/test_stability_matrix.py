"""Stability at the extremes of every parameter, on the real engine at the test scale: each
setting either runs stably (no lost grains, no NaN, kinetic energy below the potential energy
released, overlaps below MAX_OVERLAP_FRACTION of R — all enforced by run_case) or is stopped
with a one-line error naming the cause and the fix."""

import pytest

from dataclasses import replace

from dem_orch import run as run_module
from dem_orch import stability
from dem_orch.errors import DemOrchError, RunUnstable
from dem_orch.run import run_case

pytestmark = pytest.mark.engine

B1 = dict(e_pp=0.249, e_pw=0.248, mu_s_pp=0.192, mu_r_pp=0.086, gamma=0.370)

STILL_MOVING = "raise [rest] max_time"
EITHER = None

# (parameter, fidelity overrides, mix overrides, expected): "stable", a fragment of the error
# message, or EITHER where the builds differ (then: stable, or an error that names a fix).
# The mix's own values are the rows of the other integration tests.
MATRIX = [
    ("dt 1.0 T_R", {"dt_fraction": 1.0}, {}, "use --dt-fraction"),
    ("gamma 0", {}, {"gamma": 0.0}, "stable"),
    # 2021: stable. 2025: the cone drags the heap for the whole lift; still moving at 3 s.
    ("gamma 10x", {}, {"gamma": 10 * B1["gamma"]}, EITHER),
    # 2021: tsuji damping with JKR cannot rebound as low as 0.05 (the least is 0.066):
    # refused by the calibration. 2025: stable.
    ("e 0.05", {}, {"e_pp": 0.05, "e_pw": 0.05}, EITHER),
    # Lively grains, frictionless or free-rolling spheres keep moving on a bare plate.
    # 2021: still moving at the cap. 2025, whose viscoelastic rebound rises as the impacts
    # slow: some grains roll off the plate's edge first (refused, naming the plate).
    ("e 0.95", {}, {"e_pp": 0.95, "e_pw": 0.95}, EITHER),
    ("mu_s 0", {}, {"mu_s_pp": 0.0, "mu_s_pw": 0.0}, STILL_MOVING),
    ("mu_s 1.0", {}, {"mu_s_pp": 1.0, "mu_s_pw": 1.0}, "stable"),
    ("mu_r 0", {}, {"mu_r_pp": 0.0, "mu_r_pw": 0.0}, STILL_MOVING),
    ("mu_r 0.5", {}, {"mu_r_pp": 0.5, "mu_r_pw": 0.5}, "stable"),
    ("G 1e6", {"shear_modulus": 1e6}, {}, "use --shear-modulus"),
]


def _stable(m):
    assert m["max_overlap_fraction"] <= stability.MAX_OVERLAP_FRACTION
    assert m["lost_grains"] <= 0.01 * m["particles"]


@pytest.mark.parametrize("name, fid, mix, expected", MATRIX, ids=[m[0] for m in MATRIX])
def test_extreme_setting_is_stable_or_refused(name, fid, mix, expected, make_case,
                                              lammps_profile, tmp_path):
    case = make_case(lammps_profile, **fid)
    if mix:
        case = replace(case, mix=case.mix.replace(**mix))
    try:
        m = run_case(case, tmp_path, progress=False)
    except DemOrchError as exc:
        print(f"\n{name}: refused: {exc}")
        assert expected != "stable", str(exc)
        assert "\n" not in str(exc)
        assert expected in str(exc) if expected else ("use " in str(exc) or "raise " in str(exc))
        return
    print(f"\n{name}: stable; slump {1e3 * m['slump']:.0f} mm, flow "
          f"{1e3 * m['slump_flow']:.0f} mm, max overlap {m['max_overlap_fraction']:.1%}, "
          f"lost {m['lost_grains']}, engine {m['engine_time']:.1f} s")
    assert expected in ("stable", EITHER), f"expected an error with {expected!r}"
    _stable(m)


def test_in_run_checks_catch_what_the_preflight_would_have_refused(
        make_case, lammps_profile, tmp_path, monkeypatch):
    # With the pre-flight check switched off, dt = 1.0 T_R reaches the engine. On LAMMPS 2021
    # (tsuji damping) it blows up and the energy watch must stop it. On 2025 (viscoelastic
    # damping) it stayed bounded with one damping input; with the smallest grains' input
    # 6.8 times it, the fill flies apart (421 of 422 grains gone in its first 0.1 s), which
    # the frames, starting at the lift, do not see: the thermo rows' count must. A result
    # that stays bounded must still pass every stability criterion. Either way no unstable
    # run yields metrics.
    monkeypatch.setattr(stability, "MIN_STEPS_PER_CONTACT", 0)
    # The damping is calibrated where a contact is resolved (0.3 T_R): at 1.0 T_R the
    # calibration's own collisions refuse first (LAMMPS 2021: no input rebounds below 0.6;
    # 2025: the pairs fly apart), and the in-run checks are what this test is about.
    calibrate = run_module.calibrate_case
    monkeypatch.setattr(run_module, "calibrate_case", lambda case, model=None: calibrate(
        replace(case, fidelity=case.fidelity.replace(dt_fraction=0.3))))
    case = make_case(lammps_profile, dt_fraction=1.0)
    try:
        m = run_case(case, tmp_path, progress=False)
    except RunUnstable as exc:
        print(f"\ndt 1.0 T_R without pre-flight: {exc}")
        assert "--dt-fraction" in str(exc) and "\n" not in str(exc)
        (directory,) = tmp_path.iterdir()
        assert not (directory / "metrics.json").exists()
        return
    print(f"\ndt 1.0 T_R without pre-flight ran: slump {1e3 * m['slump']:.0f} mm, flow "
          f"{1e3 * m['slump_flow']:.0f} mm, max overlap {m['max_overlap_fraction']:.1%}")
    assert lammps_profile.capabilities.damping != "tsuji", "tsuji at dt = T_R was not caught"
    _stable(m)


#: The other scenes at the extremes their own hazards sharpen (the gate's removal or lift is
#: an impulse, grains leave the V-funnel's outlet fast, the U-box's column is tall): the
#: pre-flight refusals, and a run without cohesion, whose grains move fastest. On the first
#: build found, at the small scenes. The V-funnel, the cheapest, also runs the two costliest
#: settings, the smallest timestep and the stiffest modulus (9× and 10× the steps of the
#: test preset): they set how finely a contact is resolved in time (dt follows T_R ∝ G^-½)
#: and how many steps the stages and their intervals span, which every scene renders alike,
#: and the V-funnel's gate and free fall are the sharpest impulses of the four scenes.
OTHER_SCENES = [
    (scene, name, fid, mix, expected)
    for scene in ("vfunnel_small", "ubox_small")
    for name, fid, mix, expected in (
        ("dt 1.0 T_R", {"dt_fraction": 1.0}, {}, "use --dt-fraction"),
        ("G 1e6", {"shear_modulus": 1e6}, {}, "use --shear-modulus"),
        ("gamma 0", {}, {"gamma": 0.0}, "stable"))
] + [("vfunnel_small", "dt 0.05 T_R", {"dt_fraction": 0.05}, {}, "stable"),
      ("vfunnel_small", "G 1e9", {"shear_modulus": 1e9}, {}, "stable")]


@pytest.mark.parametrize("scene, name, fid, mix, expected", OTHER_SCENES,
                         ids=[f"{s} {n}" for s, n, *_ in OTHER_SCENES])
def test_other_scenes_at_the_extremes(scene, name, fid, mix, expected, make_case, tmp_path,
                                      first_lammps):
    case = make_case(first_lammps, scene=scene, **fid)
    if mix:
        case = replace(case, mix=case.mix.replace(**mix))
    try:
        m = run_case(case, tmp_path, progress=False)
    except DemOrchError as exc:
        assert expected != "stable", str(exc)
        assert expected in str(exc) and "\n" not in str(exc)
        assert not list(tmp_path.glob("*/log.lammps")), "refused after the engine started"
        return
    assert expected == "stable", f"expected an error with {expected!r}"
    print(f"\n{scene} {name}: stable, max overlap {m['max_overlap_fraction']:.1%}, engine "
          f"{m['engine_time']:.1f} s")
    assert m["max_overlap_fraction"] <= stability.MAX_OVERLAP_FRACTION
    # The V-funnel deletes the grains that have left its outlet: none may be lost elsewhere.
    if scene.startswith("vfunnel"):
        assert m["discharged_final"] > 0.99
    else:
        assert m["lost_grains"] == 0
