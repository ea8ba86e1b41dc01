"""Stability checks with known answers."""

import numpy as np
import pytest

from dem_orch import physics as ph
from dem_orch import run as run_module
from dem_orch import stability as st
from dem_orch.dumps import Frame
from dem_orch.errors import InputError, RunUnstable

RHO, NU, R = 2530.0, 0.25, 3e-3


def _preflight(g, fraction, drop=0.17):
    dt = ph.timestep(fraction, R, RHO, g, NU)
    return st.preflight(st.fastest_impact(drop, R), RHO, g, NU, dt, fraction)


def test_free_fall_speed():
    assert st.fastest_impact(0.2, R).speed == pytest.approx((2 * 9.81 * 0.2) ** 0.5, rel=1e-3)


def test_default_fidelity_passes_with_its_predictions():
    p = _preflight(1e7, 0.3)
    assert p["overlap_fraction"] < st.MAX_OVERLAP_FRACTION
    assert p["steps_per_contact"] > st.MIN_STEPS_PER_CONTACT


def test_soft_particles_are_refused_with_the_modulus_that_would_do():
    with pytest.raises(InputError, match=r"overlaps 20% of R .* use --shear-modulus 6e\+06"):
        _preflight(1e6, 0.3)
    # δ ∝ G^(-2/5): the suggested modulus indeed brings the overlap under the limit.
    assert _preflight(6e6, 0.3)["overlap_fraction"] <= st.MAX_OVERLAP_FRACTION


def test_a_timestep_near_the_rayleigh_time_is_refused():
    with pytest.raises(InputError, match=r"dt is 1 T_R: .* use --dt-fraction 0\.58 or less"):
        _preflight(1e7, 1.0)
    assert _preflight(1e7, 0.58)["steps_per_contact"] >= st.MIN_STEPS_PER_CONTACT


def _frame(pos, r):
    pos = np.asarray(pos, float)
    return Frame(0, np.zeros((3, 2)), {"x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2],
                                       "radius": np.asarray(r, float), "vz": np.zeros(len(r))})


def test_overlap_fraction_of_two_spheres_is_relative_to_the_smaller():
    # 4 mm and 2 mm spheres with centres 5.9 mm apart: overlap 0.1 mm = 5 % of 2 mm.
    f = _frame([[0, 0, 0], [5.9e-3, 0, 0], [0.1, 0.1, 0]], [4e-3, 2e-3, 2e-3])
    assert st.max_overlap_fraction(f) == pytest.approx(0.05)
    with pytest.raises(RunUnstable, match="max overlap reached 20.0% of R.*--dt-fraction 0.3 or"):
        st.check_overlaps([_frame([[0, 0, 0], [5.6e-3, 0, 0]], [4e-3, 2e-3])], 1e7, 0.9)
    # 10.4 % of the 2 mm sphere's radius, just above the 10 % limit, reads as such.
    with pytest.raises(RunUnstable, match=r"reached 10\.4% of R \(limit 10%\)"):
        st.check_overlaps([_frame([[0, 0, 0], [5.792e-3, 0, 0]], [4e-3, 2e-3])], 1e7, 0.3)
    # Already at the safe fraction: the advice is a smaller one, not the same.
    with pytest.raises(RunUnstable, match="at dt 0.3 T_R .*use --dt-fraction 0.15 or less"):
        st.check_overlaps([_frame([[0, 0, 0], [5.6e-3, 0, 0]], [4e-3, 2e-3])], 1e7, 0.3)


def test_energy_watch():
    z, r = np.array([0.1, 0.2]), np.array([5e-3, 5e-3])
    bound = st.potential_energy(z, r, RHO)
    assert bound == pytest.approx(ph.sphere_mass(5e-3, RHO) * 9.81 * (0.095 + 0.195), rel=1e-3)
    watch = st.EnergyWatch(bound, 0.9)
    watch(0.1, 0.5 * bound)
    with pytest.raises(RunUnstable, match="use --dt-fraction 0.3 or less"):
        watch(0.2, 2 * bound)
    with pytest.raises(RunUnstable):
        watch(0.3, float("nan"))


# --- lost grains: off the plate's edge, or a run blowing up ------------------------------

def _frames(paths):
    """Frames of grains along ``paths`` (one list of (x, y) a frame, m); a grain missing
    from a frame has left the box."""
    out = []
    for k, xy in enumerate(paths):
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        n = len(xy)
        out.append(Frame(100 * k, np.zeros((3, 2)), {
            "x": xy[:, 0], "y": xy[:, 1], "z": np.full(n, 0.003),
            "radius": np.full(n, 0.003), "vz": np.zeros(n)}))
    return out


def _plan(size=0.5, limit=0.01):
    from types import SimpleNamespace
    from dem_orch.shapes import Plate
    return SimpleNamespace(lost_limit=limit, walls=(SimpleNamespace(shape=Plate(size)),))


def _still(n):
    return [(0.1 * k / n, 0.0) for k in range(n)]


def test_grains_rolling_off_the_plate_edge_are_named_as_such(tmp_path):
    # 50 grains at rest; two roll out along x past the 0.25 m edge and are gone.
    rows = [_still(50) + [(0.20, 0.0), (0.0, -0.21)],
            _still(50) + [(0.26, 0.0), (0.0, -0.255)],
            _still(50)]
    frames = _frames(rows)
    assert run_module.off_the_plate(frames, 0.5) == 2
    with pytest.raises(RunUnstable) as info:
        run_module._check_stable(frames, _plan(), tmp_path / "log")
    assert "rolled off the 0.5 m plate's edge" in str(info.value)
    assert "raise plate_size" in str(info.value) and "\n" not in str(info.value)


def test_grains_lost_from_the_middle_of_the_plate_are_an_unstable_run(tmp_path):
    # One grain beyond the edge, two lost: not all of the loss is the edge's.
    rows = [_still(50) + [(0.26, 0.0), (0.0, 0.0)], _still(49)]
    frames = _frames(rows)
    with pytest.raises(RunUnstable) as info:
        run_module._check_stable(frames, _plan(), tmp_path / "log")
    assert "lower --dt-fraction" in str(info.value)


def test_a_loss_within_the_limit_passes(tmp_path):
    rows = [_still(200) + [(0.26, 0.0)], _still(200)]
    run_module._check_stable(_frames(rows), _plan(), tmp_path / "log")


def _staged(*stages):
    """Engine output: each (name, atom counts) between its stage markers, one thermo row
    (step, time, atoms, kinetic energy, rms speed) a count."""
    lines, step = [], 0
    for name, counts in stages:
        lines.append(f"DEMORCH_STAGE_START {name} {step}")
        for n in counts:
            lines.append(f"{step:10d}   {step * 1e-4:.6g}   {n}   0.01   0.1")
            step += 100
        lines.append(f"DEMORCH_STAGE_END {name} {step}")
    return "\n".join(lines)


def _staged_plan(rules, limit=0.01):
    """A plan of stages (name, end rule), its last stage the t = 0 one the frames start at."""
    from types import SimpleNamespace
    names = [n for n, _ in rules]
    return SimpleNamespace(lost_limit=limit, t0_stage=names[-1], index=names.index,
                           stages=tuple(SimpleNamespace(name=n, end=SimpleNamespace(rule=r))
                                        for n, r in rules))


def _lammps_case():
    from types import SimpleNamespace
    from dem_orch.engines import lammps
    return SimpleNamespace(template=lammps.TEMPLATE)


SLUMP_RULES = (("fill", "rest"), ("strike", "time"), ("lift", "rest"))


def test_a_fill_blown_apart_before_the_frames_begin_is_an_unstable_run(tmp_path):
    # LAMMPS 2025 at 1.0 T_R with the pre-flight check off: 421 of 422 grains gone in the
    # fill's first 0.1 s; the frames, from the lift on, hold the one left.
    text = _staged(("fill", [422, 422, 1, 1]), ("strike", [1, 1]), ("lift", [1, 1]))
    with pytest.raises(RunUnstable) as info:
        run_module._check_kept(_lammps_case(), _staged_plan(SLUMP_RULES), text, tmp_path)
    assert "421 of 422 grains left the domain during the fill stage" in str(info.value)
    assert "lower --dt-fraction" in str(info.value)


def test_a_strike_off_and_a_drained_stage_delete_grains_by_design(tmp_path):
    # The strike-off deletes at its stage's start, before the stage's first row; a drained
    # stage deletes the grains below its sink as it runs.
    text = _staged(("fill", [422, 422]), ("strike", [380, 380]), ("discharge", [380, 200, 3]))
    rules = (("fill", "rest"), ("strike", "time"), ("discharge", "drained"))
    run_module._check_kept(_lammps_case(), _staged_plan(rules), text, tmp_path)
    # One grain in 422 lost in the fill is within the 1 % limit; five are not.
    run_module._check_kept(_lammps_case(), _staged_plan(SLUMP_RULES),
                           _staged(("fill", [422, 421]), ("strike", [380])), tmp_path)
    with pytest.raises(RunUnstable):
        run_module._check_kept(_lammps_case(), _staged_plan(SLUMP_RULES),
                               _staged(("fill", [422, 417]), ("strike", [380])), tmp_path)
