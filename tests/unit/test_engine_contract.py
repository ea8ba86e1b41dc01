"""What every engine template promises every scene: the run code, the stage record, the
resume points and the dump reader rely on it for any engine, so each engine × scene pair is
held to the same deck: markers of every stage in order, one dump of the plan's columns, a
restart series per stage, every wall, the packing and wall files it reads, the numbers a
reader of the run needs, and a resume that runs nothing of the stages before its own. The
engine vocabularies (``templates/<engine>/_lib.j2``) must define every macro a scene's stage
script calls. No engine runs here."""

import math
import re
import sys
from dataclasses import dataclass, replace
from datetime import date
from functools import lru_cache

import jinja2
import jinja2.nodes
import pytest

from dem_orch import packing
from dem_orch.case import Case
from dem_orch.engines import template
from dem_orch.engines.base import (COLLISION_PHASES, RESTART_PREFIX, RUN_END, STAGE_END,
                                   STAGE_START, EngineTemplate, Resume, stage_marker)
from dem_orch.engines.profiles import CAPABILITIES, EngineProfile
from dem_orch.errors import EngineNotFound
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.paths import TEMPLATES
from dem_orch.scenes import available, load_scene
from dem_orch.scenes.base import Wall

# meshio probes every STL as binary first; on ASCII text that overflows harmlessly.
pytestmark = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")

ENGINES = ("lammps", "liggghts")
SCENES = tuple(available())
OTHER = {"lammps": "liggghts", "liggghts": "lammps"}
DAMPING = {"pp": 0.1, "pw": 0.2}


def profile(engine):
    """A build of ``engine`` whose capabilities allow every scene (no executable needed)."""
    if engine == "lammps":
        return EngineProfile("lammps", "/usr/bin/lmp", "29 Sep 2021 - Update 2",
                             date(2021, 9, 29), {}, CAPABILITIES["lammps"][0][1])
    cap = replace(CAPABILITIES["liggghts"][-1][1], cohesion=("sjkr",), rolling=("epsd2",),
                  mesh_walls=True)
    return EngineProfile("liggghts", "/usr/bin/liggghts", "LIGGGHTS-PUBLIC 3.8.0", None, {},
                         cap)


def admitted(scene):
    """The default preset as it applies to the scene: the V-funnel's outlet refuses the
    general ×2 grains (they would arch over it) and has presets of its own."""
    return load_preset("default", scene.name)


def case(engine, scene):
    m = load_materials()
    s = load_scene(scene)
    return Case(mix=load_mix("B1"), scene=s, fidelity=admitted(s),
                profile=profile(engine), glass=m["glass"], steel=m["steel"], psd=load_psd())


def _kinds(scene):
    """The wall shapes of a scene at the default preset (no grains placed)."""
    s = load_scene(scene)
    return {w.shape.kind for w in s.walls(load_psd().scaled(admitted(s).size_scale))}


def _periodic(scene):
    """Whether the scene's box repeats along an axis (a slice of an apparatus)."""
    return bool(getattr(load_scene(scene), "slice_depth", 0))


#: the engine–scene pairs an engine runs, and those it refuses by design: a wall shape it
#: has no vocabulary for, or (LIGGGHTS 3.8.0) mesh walls in a periodic box
PAIRS = [(e, s) for e in ENGINES for s in SCENES if _kinds(s) <= template(e).SHAPES
         and not (e == "liggghts" and _periodic(s))]
REFUSED = [(e, s) for e in ENGINES for s in SCENES if (e, s) not in PAIRS]


#: share of a scene's fill that is placed here: the deck's structure does not depend on how
#: many grains its packing file holds, and the full V-funnel's and U-box's fills (18,000 and
#: 15,000 grains) took 40 s to place
PLACED_SHARE = 0.02


@lru_cache(maxsize=None)
def _plan(scene):
    # Plans are engine-neutral (an engine only receives one): each scene's grains are placed
    # once for both engines.
    c = case("lammps", scene)
    with pytest.MonkeyPatch.context() as mp:
        # Wherever a scene (or the scene it builds on, as the J-Ring on the slump) places.
        for module in [m for name, m in sys.modules.items()
                       if name.startswith("dem_orch.scenes.") and hasattr(m, "place")]:
            mp.setattr(module, "place", lambda column, psd, solid, seed, **kw: packing.place(
                column, psd, PLACED_SHARE * solid, seed, **kw))
        return c.scene.plan(c.resolve())


@pytest.fixture(scope="module", autouse=True)
def _meshes_copied(mesh_cache):
    """Every test here renders decks with meshes: the copy of tests/conftest.py for all."""
    return mesh_cache


@dataclass
class Rendered:
    tpl: EngineTemplate
    case: Case
    model: object
    plan: object
    deck: object


_DECKS: dict = {}


@pytest.fixture(params=PAIRS, ids=lambda p: f"{p[0]}-{p[1]}")
def rendered(request, mesh_cache):
    if request.param not in _DECKS:
        engine, scene = request.param
        c = case(engine, scene)
        model, plan = c.resolve(), _plan(scene)
        _DECKS[request.param] = Rendered(c.template, c, model, plan,
                                         c.template.render(plan, model, DAMPING))
    return _DECKS[request.param]


def printed(text):
    """The lines a deck prints, as the engine would with the step numbers filled in."""
    return [re.sub(r"\$\(step\)", "0", m) for m in re.findall(r'^print\s+"([^"]*)"', text, re.M)]


def markers(text):
    return [stage_marker(line) for line in printed(text) if stage_marker(line)]


def fix_ids(text):
    return re.findall(r"^fix\s+(\S+)\s", text, re.M)


def wall_fixed(text, name):
    """Whether the deck creates wall ``name`` (one fix, or one per part: ``name_<k>``)."""
    return any(re.fullmatch(rf"{re.escape(name)}(_\d+)?", f) for f in fix_ids(text))


def last_stage_resume(plan, step=10**6):
    starts = {s.name: 7919 * k for k, s in enumerate(plan.stages)}
    last = plan.stages[-1].name
    return Resume(f"{RESTART_PREFIX}{last}.{step}.restart", last, step, starts)


# --- the template -------------------------------------------------------------------

@pytest.mark.parametrize("engine", ENGINES)
def test_each_engine_has_one_template_instance(engine):
    tpl = template(engine)
    assert isinstance(tpl, EngineTemplate)
    assert tpl.engine == engine and tpl.alternative == OTHER[engine]
    assert tpl is case(engine, SCENES[0]).template
    assert tpl.MOVING_SHAPES <= tpl.SHAPES
    assert tpl.log_name() == tpl.LOG


def test_every_scene_is_covered():
    assert {"slump", "jring"} <= set(available().values())
    assert len(SCENES) >= 4


def test_supports_the_plan(rendered):
    r = rendered
    r.case.scene.check(r.model)
    r.tpl.supports(r.plan, r.case.profile)
    kinds = {w.shape.kind for w in r.plan.walls}
    assert kinds <= r.tpl.SHAPES
    assert {w.shape.kind for w in r.plan.walls if w.motion} <= r.tpl.MOVING_SHAPES


# --- the deck -----------------------------------------------------------------------

def test_every_stage_is_marked_in_order_and_the_run_end_last(rendered):
    text, plan = rendered.deck.text, rendered.plan
    assert markers(text) == [(what, s.name, 0) for s in plan.stages
                             for what in ("start", "end")]
    lines = printed(text)
    assert lines[-1] == f"{RUN_END} 0" and lines.count(f"{RUN_END} 0") == 1
    assert text.index(f"{STAGE_END} {plan.stages[-1].name}") < text.index(RUN_END)


def test_one_dump_of_exactly_the_plan_columns(rendered):
    text, plan, model = rendered.deck.text, rendered.plan, rendered.model
    dumps = re.findall(r"^dump\s+(.*)$", text, re.M)
    assert len(dumps) == 1
    words = dumps[0].split()
    assert words[4] == "frames.dump" and words[5:] == list(plan.dump_columns)
    assert words[3] == str(model.dump_every)
    # Frames from t = 0 on: the dump is set up in the t0 stage.
    assert text.index(f"{STAGE_START} {plan.t0_stage}") < text.index("dump ") < \
        text.index(f"{STAGE_END} {plan.t0_stage}")
    (final,) = re.findall(r"^write_dump\s+(.*)$", text, re.M)
    assert final.split()[:3] == ["all", "custom", "final.dump"]
    assert final.split()[3:3 + len(plan.dump_columns)] == list(plan.dump_columns)


def test_a_restart_series_per_stage(rendered):
    text, plan, model = rendered.deck.text, rendered.plan, rendered.model
    series = re.findall(rf"^restart\s+(\d+)\s+{RESTART_PREFIX}(\w+)\.\*\.restart$", text, re.M)
    assert series == [(str(model.restart_every), s.name) for s in plan.stages]
    for s in plan.stages:
        at = text.index(f"{RESTART_PREFIX}{s.name}.*.restart")
        assert text.index(f"{STAGE_START} {s.name}") < at < text.index(f"{STAGE_END} {s.name}")
    # Each series stops with its stage: no restart of one stage named after another.
    assert len(re.findall(r"^restart\s+0$", text, re.M)) == len(plan.stages)


def test_every_wall_of_the_plan_and_its_removal(rendered):
    text, plan = rendered.deck.text, rendered.plan
    first = text.index(f"{STAGE_START} {plan.stages[0].name}")
    for w in plan.walls:
        assert wall_fixed(text[:first], w.name), w.name
        unfixes = [m.start() for m in re.finditer(rf"^unfix\s+{re.escape(w.name)}(_\d+)?$",
                                                   text, re.M)]
        if w.removed_after is None:
            assert not unfixes, w.name
            continue
        nxt = plan.stages[plan.index(w.removed_after) + 1].name
        assert unfixes and all(text.index(f"{STAGE_START} {nxt}") < u <
                               text.index(f"{STAGE_END} {nxt}") for u in unfixes), w.name


def test_files_hold_the_packing_and_the_wall_files(rendered):
    deck, plan, tpl = rendered.deck, rendered.plan, rendered.tpl
    data = deck.files["packing.data"]
    assert f"\n{len(plan.packing.radii)} atoms\n" in data
    walls = tpl.wall_files(plan, rendered.model)
    stls = sorted(f for f in deck.files if f.endswith(".stl"))
    if tpl.engine == "liggghts":
        assert set(walls) == {w.name for w in plan.walls}
        assert stls == sorted(f"wall-{w.name}.stl" for w in plan.walls)
        for w in plan.walls:
            assert deck.files[f"wall-{w.name}.stl"] == walls[w.name].read_text()
            assert deck.files[f"wall-{w.name}.stl"].startswith("solid")
    else:
        assert walls == {} and stls == []
    assert set(deck.files) == {"packing.data", *stls}
    # The deck reads every file it comes with.
    for name in deck.files:
        assert re.search(rf"\s{re.escape(name)}(\s|$)", deck.text, re.M), name


def test_meta_holds_what_a_reader_of_the_run_needs(rendered):
    meta, plan, model = rendered.deck.meta, rendered.plan, rendered.model
    assert meta["dt"] == model.dt and meta["rayleigh_time"] == model.rayleigh_time
    assert meta["stage_caps"] == {s.name: model.cap_steps(s.end.cap) for s in plan.stages}
    assert all(meta["stage_caps"][s.name] * model.dt >= s.end.cap for s in plan.stages)
    assert meta["simulated_time_cap"] == pytest.approx(sum(meta["stage_caps"].values())
                                                       * model.dt)
    assert meta["particles_placed"] == len(plan.packing.radii) > 0
    assert math.isfinite(meta["potential_energy"]) and meta["potential_energy"] > 0


@pytest.mark.parametrize("word", ["{{", "}}", "{%", "None", "nan"])
def test_no_template_leftovers(rendered, word):
    assert word not in rendered.deck.text


def test_resume_from_the_last_stage_runs_nothing_before_it(rendered):
    r = rendered
    point = last_stage_resume(r.plan)
    text = r.tpl.render(r.plan, r.model, DAMPING, point).text
    last = r.plan.stages[-1].name
    assert markers(text) == [("end", last, 0)]
    assert printed(text)[-1] == f"{RUN_END} 0"
    assert re.search(rf"^read_restart\s+{re.escape(point.file)}$", text, re.M)
    assert "read_data" not in text
    standing = {w.name for w in r.plan.walls_at(last)}
    for w in r.plan.walls:
        assert wall_fixed(text, w.name) == (w.name in standing), w.name
    # Walls gone before the last stage are not created, so none is removed again.
    assert not [w.name for w in r.plan.walls
                if re.search(rf"^unfix\s+{re.escape(w.name)}(_\d+)?$", text, re.M)]
    assert re.findall(rf"^restart\s+\d+\s+{RESTART_PREFIX}(\w+)\.", text, re.M) == [last]
    # The stage goes on from the step it started on, not from the restart's.
    assert re.search(rf"\s{point.starts[last]}$", text, re.M)
    for word in ("{{", "}}", "None", "nan"):
        assert word not in text


# --- templates ----------------------------------------------------------------------

def test_deck_templates_are_existing_files(rendered):
    tpl, plan = rendered.tpl, rendered.plan
    paths = tpl.deck_templates(plan.script)
    assert paths and all(p.is_file() for p in paths)
    assert TEMPLATES / "scenes" / f"{plan.script}.in.j2" in paths
    assert TEMPLATES / tpl.engine / "_lib.j2" in paths
    assert not [p for p in paths if p.parent.name == OTHER[tpl.engine]]
    # The two-body decks are the calibration's, not the scene's.
    assert not {p.name for p in paths} & {"collision.in.j2", "pulloff.in.j2"}
    # The run's identity hashes exactly these templates.
    assert {p for p in rendered.case.sources() if p.suffix == ".j2"} == set(paths)


# --- what a template refuses ----------------------------------------------------------

@dataclass(frozen=True)
class Sphere:
    """A wall shape no engine template builds."""

    radius: float

    kind = "sphere"

    @property
    def area(self) -> float:
        return 4 * math.pi * self.radius ** 2

    @property
    def bbox(self):
        r = self.radius
        return (-r, -r, -r), (r, r, r)


def test_every_engine_builds_every_scene_but_liggghts_a_periodic_slice():
    assert {s for _, s in PAIRS} == set(SCENES)
    assert REFUSED == [("liggghts", s) for s in SCENES if _periodic(s)] != []


@pytest.mark.parametrize("engine, scene", REFUSED, ids=[f"{e}-{s}" for e, s in REFUSED])
def test_a_scene_an_engine_cannot_build_is_refused_in_one_line_naming_the_other(engine,
                                                                                scene):
    with pytest.raises(EngineNotFound) as err:
        template(engine).supports(_plan(scene), profile(engine))
    message = str(err.value)
    assert f"--engine {OTHER[engine]}" in message and "\n" not in message


@pytest.mark.parametrize("engine, scene", PAIRS, ids=[f"{e}-{s}" for e, s in PAIRS])
def test_a_wall_shape_outside_the_template_is_refused_naming_the_other_engine(engine, scene):
    tpl = template(engine)
    assert Sphere.kind not in tpl.SHAPES
    plan = _plan(scene)
    odd = replace(plan, walls=plan.walls + (Wall("ball", Sphere(0.01)),))
    with pytest.raises(EngineNotFound) as err:
        tpl.supports(odd, profile(engine))
    message = str(err.value)
    assert "sphere" in message and "ball" in message
    assert f"--engine {OTHER[engine]}" in message and "\n" not in message


# --- the engine vocabularies ----------------------------------------------------------

def _parse(path):
    env = jinja2.Environment()
    return env.parse(path.read_text())


def _lib_calls(tree, alias="lib"):
    return {node.attr for node in tree.find_all(jinja2.nodes.Getattr)
            if isinstance(node.node, jinja2.nodes.Name) and node.node.name == alias}


def _macros(path):
    return {m.name: [a.name for a in m.args] for m in _parse(path).find_all(jinja2.nodes.Macro)}


SCRIPTS = sorted((TEMPLATES / "scenes").glob("*.in.j2"))


def test_scene_scripts_speak_only_the_engine_vocabulary():
    called = set()
    for script in SCRIPTS:
        tree = _parse(script)
        imports = [(n.template.value, n.target) for n in tree.find_all(jinja2.nodes.Import)]
        assert all(name == "_lib.j2" for name, _ in imports), script.name
        called |= _lib_calls(tree)
        # No engine command of its own: every line outside a tag is blank.
        body = re.sub(r"\{#.*?#\}|\{%.*?%\}|\{\{.*?\}\}", "", script.read_text(), flags=re.S)
        assert not body.strip(), script.name
    assert {"begin", "stage", "strike_off", "finish"} <= called


@pytest.mark.parametrize("engine", ENGINES)
def test_every_vocabulary_defines_what_the_scene_scripts_call(engine):
    macros = _macros(TEMPLATES / engine / "_lib.j2")
    for script in SCRIPTS:
        missing = _lib_calls(_parse(script)) - set(macros)
        assert not missing, f"{engine}/_lib.j2 lacks {sorted(missing)} ({script.name})"


def test_the_vocabularies_agree_on_every_macro_a_script_may_call():
    libs = {e: _macros(TEMPLATES / e / "_lib.j2") for e in ENGINES}
    called = set().union(*(_lib_calls(_parse(s)) for s in SCRIPTS))
    for name in called:
        assert len({tuple(libs[e][name]) for e in ENGINES}) == 1, name
    # What a script may call: every macro not marked private by a leading underscore that
    # both engines define.
    public = {e: {n for n in libs[e] if not n.startswith("_")} for e in ENGINES}
    assert called <= public["lammps"] & public["liggghts"]


# --- calibration decks --------------------------------------------------------------------

def _atoms(text):
    """(x, z) of every ``create_atoms … single x y z`` in a deck, in creation order."""
    return [(float(x), float(z)) for x, z in
            re.findall(r"^create_atoms\s+\d+ single (\S+) \S+ (\S+)", text, re.M)]


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("kind", ["pp", "pw"])
def test_a_collision_deck_runs_one_collision_per_sub_step_phase(engine, kind):
    """The rebound of a JKR collision depends on where the step grid falls, so a calibration
    trial is the mean over collisions started 1/COLLISION_PHASES of a step apart: their gaps
    span one step of approach (speed·dt) evenly, and neighbouring collisions stay out of
    each other's reach (neighbour skin R/2)."""
    c = case(engine, "slump")
    model = c.resolve()
    r, speed = model.psd.d_mean_volume / 2, 0.5
    tpl = template(engine)
    contact = tpl.contacts(model, DAMPING)[kind]
    deck = tpl.render_collision(kind, contact, r, c.glass.density, speed,
                                c.fidelity.dt_fraction, c.fidelity.shear_modulus,
                                c.glass.poisson)
    atoms = _atoms(deck.text)
    per = 2 if kind == "pp" else 1
    assert len(atoms) == per * COLLISION_PHASES
    assert len(re.findall(r"^print\s+\"DEMORCH_RESULT", deck.text, re.M)) == COLLISION_PHASES
    xs = sorted({x for x, _ in atoms})
    assert len(xs) == COLLISION_PHASES
    assert min(b - a for a, b in zip(xs, xs[1:])) > 2 * r + r / 2
    if kind == "pp":
        gaps = [hi - lo - 2 * r for (_, lo), (_, hi) in zip(atoms[::2], atoms[1::2])]
    else:
        gaps = [z - r for _, z in atoms]
    step = speed * deck.meta["dt"]
    assert gaps[0] > 0
    assert [b - a for a, b in zip(gaps, gaps[1:])] == pytest.approx(
        [step / COLLISION_PHASES] * (COLLISION_PHASES - 1), rel=1e-3)
    box = re.search(r"^region\s+box block (.*) units box", deck.text, re.M).group(1).split()
    lo_x, hi_x = float(box[0]), float(box[1])
    assert lo_x < xs[0] - r and xs[-1] + r < hi_x
