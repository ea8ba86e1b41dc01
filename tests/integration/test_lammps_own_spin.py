"""The own-spin rolling law on every LAMMPS build found: a grain pressed on a held one and
spun about the line of centres is stopped by the study's torque μ_r·F_n·R_i at the rate it
predicts, and never turned back; the relative law, whose spring sees no relative rolling
there, lets it spin on. A build without the PYTHON package refuses the law in one line."""

import math

import pytest

from dem_orch import physics as ph
from dem_orch.engines import lammps
from dem_orch.engines.base import collision_box
from dem_orch.engines.deck import Deck, environment
from dem_orch.errors import EngineNotFound
from dem_orch.execute import run_scratch

pytestmark = pytest.mark.engine

#: grain 1 held (fix freeze), grain 2 on it along z pressed by a constant force; once the
#: contact has settled grain 2 is spun about z and its spin printed
SPIN = """{%- import "_contact.j2" as contact -%}
{%- import "_lib.j2" as lib -%}
units           si
atom_style      sphere
atom_modify     map array
boundary        f f f
newton          off
comm_modify     vel yes
{%- set lo, hi = box.lo|g, box.hi|g %}
region          box block {{ lo }} {{ hi }} {{ lo }} {{ hi }} {{ lo }} {{ hi }} units box
create_box      1 box
create_atoms    1 single 0 0 0 units box
create_atoms    1 single 0 0 {{ (2 * radius)|g }} units box
set             type 1 diameter {{ (2 * radius)|g }} density {{ density|g }}
pair_style      granular
pair_coeff      * * {{ contact.model(c) }}
neighbor        {{ (radius / 2)|g }} bin
neigh_modify    delay 0
timestep        {{ dt|g }}
fix             integrate all nve/sphere
group           held id 1
fix             hold held freeze
group           top id 2
fix             press top addforce 0 0 {{ (-press)|g }}
{%- if own_spin %}{{ lib.own_spin_rolling(own_spin) }}{% endif %}
compute         w top property/atom omegaz
compute         wz top reduce sum c_w
variable        gap equal z[2]-z[1]
thermo_style    custom step c_wz v_gap
thermo_modify   format float %.12g
thermo          {{ every }}
run             {{ settle }}
set             atom 2 omega 0 0 {{ spin|g }}
run             {{ steps }}
"""


def _spin_down(profile, case, own: bool):
    """(time s, spin rad/s, centre distance m) rows after the spin is set, the grain's mass
    and radius, and the pressing force (N)."""
    model = case.resolve()
    c = case.template.contacts(model)["pp"]
    radius = model.psd.d_mean_volume / 2
    density = case.glass.density
    mass = ph.sphere_mass(radius, density)
    press = 10 * mass * ph.G_EARTH          # a grain under about ten grains of a heap
    dt = model.dt
    own_spin = {"mu_r": case.mix.mu_r_pp, "inertia": ph.SPHERE_INERTIA} if own else None
    ctx = {"c": c, "radius": radius, "density": density, "dt": dt, "press": press,
           "own_spin": own_spin, "spin": 50.0, "settle": math.ceil(0.02 / dt),
           "steps": math.ceil(0.02 / dt), "every": 10, "box": collision_box(radius)}
    deck = Deck("spin.in", environment("lammps").from_string(SPIN).render(ctx))
    rows = lammps.LammpsTemplate.thermo_rows(run_scratch(profile, deck), 3)
    start = ctx["settle"]
    return ([((s - start) * dt, w, gap) for s, w, gap in rows if s > start], mass, radius,
            press)


def test_own_spin_stops_a_grain_spun_about_the_contact_normal(lammps_profile, make_case):
    case = make_case(lammps_profile, preset="default")
    if "python/invoke" not in lammps_profile.styles.get("fix", ()):
        with pytest.raises(EngineNotFound, match="PYTHON package"):
            lammps.LammpsTemplate().supports_rolling("own-spin", lammps_profile)
        return
    rows, mass, radius, press = _spin_down(lammps_profile, case, own=True)
    # The torque μ_r·F_n·|r|/2 on I = 0.4·m·R² decelerates the spin at a constant rate.
    gap = rows[0][2]
    rate = case.mix.mu_r_pp * press * gap / 2 / (ph.SPHERE_INERTIA * mass * radius ** 2)
    w0 = rows[0][1]
    mid = [(t, w) for t, w, _ in rows if 0.2 * w0 < w < 0.8 * w0]
    assert len(mid) > 10
    (t0, w_a), (t1, w_b) = mid[0], mid[-1]
    assert (w_a - w_b) / (t1 - t0) == pytest.approx(rate, rel=0.03)
    # Stopped, and not turned back: the cap I·|ω|/dt ends the spin within a step.
    assert w0 / rate < rows[-1][0]
    assert all(w > -1e-6 * w0 for _, w, _ in rows)
    assert abs(rows[-1][1]) < 1e-6 * w0


def test_the_relative_law_leaves_that_spin_alone(lammps_profile, make_case):
    case = make_case(lammps_profile, preset="default")
    rows, *_ = _spin_down(lammps_profile, case, own=False)
    w0 = rows[0][1]
    assert w0 == pytest.approx(50.0, rel=1e-3)
    assert rows[-1][1] == pytest.approx(w0, rel=1e-3)


def test_own_spin_is_refused_in_one_line_where_the_embedded_python_lacks_numpy(
        lammps_profile, tmp_path, monkeypatch):
    """The embedded interpreter takes its packages from the environment the engine runs in:
    a numpy on PYTHONPATH that cannot be imported stands for an active environment of
    another Python version, whose numpy that interpreter cannot load."""
    if "python/invoke" not in lammps_profile.styles.get("fix", ()):
        pytest.skip("this build has no PYTHON package; its refusal is tested above")
    template = lammps.LammpsTemplate()
    template.supports_rolling("own-spin", lammps_profile)
    broken = tmp_path / "numpy"
    broken.mkdir()
    (broken / "__init__.py").write_text('raise ImportError("a numpy built for another Python")')
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    with pytest.raises(EngineNotFound) as err:
        template.supports_rolling("own-spin", lammps_profile)
    message = str(err.value)
    assert "\n" not in message
    assert "cannot import numpy (ImportError: a numpy built for another Python)" in message
    assert "--rolling relative" in message
    template.supports_rolling("relative", lammps_profile)
