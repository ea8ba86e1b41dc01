"""``dem-run``: commands only — parse, call, print."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from .errors import DemOrchError


def _fail(exc: DemOrchError) -> None:
    click.echo(f"dem-run: error: {exc}", err=True)
    sys.exit(exc.exit_code)


class Command(click.Group):
    """Turns every DemOrchError into one line on stderr and its exit code."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except DemOrchError as exc:
            _fail(exc)
        except KeyboardInterrupt:
            click.echo("dem-run: interrupted; finished runs are kept", err=True)
            sys.exit(130)


@click.group(cls=Command)
@click.version_option(package_name="dem_orch")
def cli() -> None:
    """DEM simulations of fresh-concrete flow tests (LAMMPS, LIGGGHTS)."""


def main(args=None) -> None:
    """Entry point: click's usage errors, too, become one line and exit code 2."""
    try:
        cli.main(args=args, prog_name="dem-run", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("dem-run: interrupted; finished runs are kept", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        hint = f"; see `{exc.ctx.command_path} --help`" if getattr(exc, "ctx", None) else ""
        click.echo(f"dem-run: error: {exc.format_message().rstrip('.')}{hint}", err=True)
        sys.exit(exc.exit_code)


def _scene_name(scene: str) -> str:
    """The name a scene argument (a name or a .toml path) gives its scene."""
    return Path(scene).stem if scene.endswith(".toml") else scene


def _fidelity(preset: str, overrides: dict, scene: str | None = None):
    from .fidelity import load_preset
    fid = load_preset(preset, _scene_name(scene) if scene else None)
    # An override equal to the preset's value is no override: the same run, the same name.
    changes = {k: v for k, v in overrides.items() if v is not None and v != getattr(fid, k)}
    if not changes:
        return fid
    # The sector is named: a quarter and a whole of the same preset are different models.
    tag = f"sector{changes['sector']:g}" if "sector" in changes else ""
    return fid.replace(name=f"{fid.name}+{tag}", **changes)


def _setting_value(raw: str):
    """A ``--set`` value typed as TOML types it (a number, true/false, a quoted string), a
    bare word as text: the parameter's own check then refuses a value of the wrong type, as
    it does in a scene file."""
    import tomllib
    text = raw.strip()
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _settings(pairs: tuple[str, ...]) -> dict[str, dict]:
    """``--set mix.e_pp=0.3 --set scene.standard=en`` → {"mix": {...}, "scene": {...}}."""
    from .errors import InputError
    out: dict[str, dict] = {"mix": {}, "scene": {}}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        group, dot, name = key.strip().partition(".")
        if not sep or not dot or group not in out or not name or not raw.strip():
            raise InputError(f"--set {pair!r}: expected mix.<parameter>=<value> or "
                             "scene.<parameter>=<value>, e.g. --set mix.e_pp=0.3")
        name = name.strip()
        if name in ("name", "path"):
            raise InputError(f"--set {pair!r}: {group}.{name} is not a parameter; choose the "
                             f"{group} by {'--mix' if group == 'mix' else '--scene'}")
        out[group][name] = _setting_value(raw)
    return out


def _whole_numbers(cls) -> set[str]:
    """The integer parameters of a scene class and of the scenes it is built on."""
    import dataclasses
    import typing
    hints = typing.get_type_hints(cls)
    out = set()
    for f in dataclasses.fields(cls):
        kind = hints[f.name]
        if kind is int:
            out.add(f.name)
        elif dataclasses.is_dataclass(kind):
            out |= _whole_numbers(kind)
    return out


def _as_floats(overrides: dict, whole: set[str] = frozenset()) -> dict:
    """An integer given to a real-valued parameter is that real number (1 and 1.0 are one
    state, one run directory); integer parameters keep theirs."""
    return {k: float(v) if type(v) is int and k not in whole else v
            for k, v in overrides.items()}


def _scene(scene: str, overrides: dict):
    from .scenes import KINDS, load_scene, scene_data
    path = Path(scene)
    if path.suffix == ".toml" and not path.is_file():
        from .errors import InputError
        raise InputError(f"scene file {scene} not found")
    name, file = (path.stem, path) if path.suffix == ".toml" else (scene, None)
    if overrides:
        kind, _, _ = scene_data(name, file)
        overrides = _as_floats(overrides, _whole_numbers(KINDS[kind]))
    return load_scene(name, file, **overrides)


def _mix(mix: str, mix_file, overrides: dict):
    from .errors import InputError
    from .mixes import load_mix
    chosen = load_mix(mix, mix_file)
    unknown = set(overrides) - set(chosen.as_dict()) | ({"name"} & set(overrides))
    if unknown:
        known = [k for k in chosen.as_dict() if k != "name"]
        raise InputError(f"--set mix.{min(unknown)}: unknown mix parameter; "
                         f"parameters: {', '.join(known)}")
    return chosen.replace(**_as_floats(overrides)) if overrides else chosen


def _fill_mix(name, mix_file):
    """The mix of ``--fill-from`` as measured, or None."""
    from .mixes import load_mix
    return None if name is None else load_mix(name, mix_file)


def _model(path, rolling="relative"):
    """The fitted model of a ``--model`` file, or None. Its factors hold only for the rolling
    law they were fitted with (files without one were fitted with the default)."""
    from .errors import InputError
    from .fit import Model
    if path is None:
        return None
    model = Model.load(path)
    fitted = model.fitted_on.get("rolling", "relative")
    if fitted != rolling:
        raise InputError(f"model file {path} was fitted with --rolling {fitted}; run with "
                         f"--rolling {fitted}, or fit again with --rolling {rolling}")
    return model


def _case(mix: str, scene: str, preset: str, engine: str, engine_path, seed: int, overrides,
          mix_file=None, settings=(), model=None):
    from .case import Case
    from .engines import detect
    from .mixes import load_materials, load_psd
    if seed < 0:
        raise click.BadParameter("must be >= 0", param_hint="--seed")
    changes = _settings(settings)
    materials = load_materials()
    chosen = _mix(mix, mix_file, changes["mix"])
    return Case(mix=model.apply(chosen) if model else chosen,
                scene=_scene(scene, changes["scene"]),
                fidelity=_fidelity(preset, overrides, scene),
                profile=detect(engine, engine_path),
                glass=materials["glass"], steel=materials["steel"], psd=load_psd(), seed=seed)


_fidelity_options = [
    click.option("--fidelity", "preset", default="default", show_default=True,
                 help="fidelity preset (see `dem-run list`)"),
    click.option("--size-scale", type=float, help="override: diameter factor"),
    click.option("--shear-modulus", type=float, help="override: model shear modulus, Pa"),
    click.option("--dt-fraction", type=float, help="override: timestep / Rayleigh time"),
    click.option("--dump-interval", type=float, help="override: seconds between frames"),
    click.option("--sector", type=click.Choice(["360", "180", "90"]), default=None,
                 help="override: degrees of an axisymmetric scene modelled, the rest mirrored"),
    click.option("--engine", default="lammps", show_default=True, help="engine name"),
    click.option("--engine-path", default=None, help="engine executable (default: found on PATH)"),
    click.option("--mix-file", type=click.Path(path_type=Path), default=None,
                 help="mixes CSV in the format of cases/mixes.csv (default: that file)"),
    click.option("--set", "settings", multiple=True, metavar="GROUP.KEY=VALUE",
                 help="override one mix or scene parameter, e.g. mix.mu_s_pp=0.6 or "
                      "scene.lift_speed=0.1; repeatable"),
]


_fill_option = click.option(
    "--fill-from", "fill_from", metavar="MIX", default=None,
    help="start from the settled, struck-off fill of this mix's run (same scene, fidelity, "
         "seed and engine; run first if missing) and re-settle it with the case's own "
         "contacts: one fill serves many mixes; default: each mix fills with its own")


_rolling_option = click.option(
    "--rolling", type=click.Choice(["relative", "own-spin"]), default="relative",
    show_default=True,
    help="grain–grain rolling law: relative (the engine's rolling spring against the two "
         "grains' relative spin) or own-spin (the study's torque μ_r·F_n·R_i against each "
         "grain's own spin, as EDEM computes it; LAMMPS with its PYTHON package)")


_model_option = click.option(
    "--model", "model_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
    help="fitted model factors (a file dem-run fit wrote) applied to the mix; default: the "
         "measured parameters as they are")


def fidelity_options(f):
    for opt in reversed(_fidelity_options):
        f = opt(f)
    return f


def scene_option(default: str | None):
    return click.option("--scene", default=default, required=default is None,
                        show_default=default is not None,
                        help="scene name in cases/scenes (see `dem-run list`), or a path to "
                             "a scene .toml")


def run_options(f):
    for opt in reversed([
            click.option("--mix", required=True, help="mix name, e.g. B1"),
            *_fidelity_options,
            click.option("--out", type=click.Path(file_okay=False, path_type=Path),
                         default=Path("runs"), show_default=True,
                         help="root of the run directories"),
            click.option("--seed", type=int, default=1, show_default=True,
                         help="packing seed"),
            click.option("--np", "processes", type=click.IntRange(min=1), default=1,
                         show_default=True, help="MPI ranks of the engine, for one large case"),
            click.option("--force", is_flag=True,
                         help="run again even if a finished run exists"),
            click.option("--vtk", is_flag=True,
                         help="also write a VTK series of the frames and walls to "
                              "<run>/vtk/series.pvd"),
            _fill_option, _model_option, _rolling_option]):
        f = opt(f)
    return f


def _run(scene, mix, preset, size_scale, shear_modulus, dt_fraction, dump_interval, sector,
         engine, engine_path, mix_file, settings, out, seed, processes, force, vtk, fill_from,
         model_path, rolling) -> None:
    """One case of any scene, run or reused, and its table."""
    from dataclasses import replace

    from .report import summary_table
    from .run import run_case
    fill = _fill_mix(fill_from, mix_file)
    case = _case(mix, scene, preset, engine, engine_path, seed,
                 {"size_scale": size_scale, "shear_modulus": shear_modulus,
                  "dt_fraction": dt_fraction, "dump_interval": dump_interval,
                  "sector": None if sector is None else float(sector)},
                 mix_file, settings, _model(model_path, rolling))
    case = replace(case, processes=processes, fill_mix=fill, rolling=rolling)
    metrics = run_case(case, out, force=force, vtk=vtk)
    click.echo(summary_table(metrics, case.scene))


@cli.command(name="run")
@scene_option(None)
@run_options
def run_(scene, **options):
    """Run any scene for one mix and print its results."""
    _run(scene, **options)


@cli.command()
@scene_option("slump")
@run_options
def slump(scene, **options):
    """Run the slump test for one mix and print slump, slump flow and t500."""
    _run(scene, **options)


@cli.command()
@scene_option("jring")
@run_options
def jring(scene, **options):
    """Run the J-Ring test for one mix (and its paired slump run) and print the J-Ring slump
    flow, t500, blocking step and passing ability."""
    _run(scene, **options)


@cli.command()
@scene_option("vfunnel")
@run_options
def vfunnel(scene, **options):
    """Run the V-funnel test for one mix and print the outflow time T_V (three ways), the
    steady mass flow rate and any blockage. The full funnel has presets of its own (its
    outlet refuses the slump's coarse grains; see `dem-run list`)."""
    _run(scene, **options)


@cli.command()
@scene_option("ubox")
@run_options
def ubox(scene, **options):
    """Run the U-box test for one mix and print the filling height Bh, the levels H1 and H2
    and H1 − H2, and any blockage. The full U-box has presets of its own (its bars refuse
    the slump's coarse grains; see `dem-run list`)."""
    _run(scene, **options)


@cli.command()
@click.option("--mix", required=True, help="mix name, e.g. B1")
@fidelity_options
@scene_option("slump")
@click.option("--seed", type=int, default=1, hidden=True)
def calibrate(mix, preset, size_scale, shear_modulus, dt_fraction, dump_interval, sector,
              engine, engine_path, scene, mix_file, settings, seed):
    """Calibrate restitution → damping input by two-body runs and print the result."""
    from .engines.base import COLLISION_PHASES
    from .run import calibrate_case
    case = _case(mix, scene, preset, engine, engine_path, seed,
                 {"size_scale": size_scale, "shear_modulus": shear_modulus,
                  "dt_fraction": dt_fraction, "dump_interval": dump_interval,
                  "sector": None if sector is None else float(sector)},
                 mix_file, settings)
    result = calibrate_case(case)
    click.echo(f"{case.profile.describe()}, mix {mix}, fidelity {case.fidelity.name}")
    for kind, r in result.items():
        click.echo(f"  {kind}: target e {r['target']:.3f}  {case.profile.capabilities.damping}"
                   f" input {r['input']:.5f}  measured e {r['measured']:.4f}  "
                   f"({r['runs']} trials of {COLLISION_PHASES} collisions)")


#: wall element sizes (m) the trade-off tries on engines with mesh walls: twice as fine and
#: twice as coarse as the presets' 0.02 m
MESH_LADDER = (0.01, 0.04)


def _mix_names(spec: str, mix_file) -> list[str]:
    from .errors import InputError
    from .mixes import load_mixes
    known = list(load_mixes(mix_file))
    if spec == "all":
        return known
    names = [m.strip() for m in spec.split(",") if m.strip()]
    unknown = [m for m in names if m not in known]
    if unknown or not names:
        raise InputError(f"--mixes: unknown mix {unknown[0] if unknown else spec!r}; known "
                         f"mixes: {', '.join(known)} (or all)")
    return names


def _floats(ctx, param, value):
    """A comma-separated list of positive numbers (empty: none) for a ladder option."""
    import math

    from .errors import InputError
    if value is None:
        return None
    try:
        values = tuple(float(v) for v in value.split(",") if v.strip())
    except ValueError:
        values = ()
        ok = False
    else:
        ok = all(0 < v < math.inf for v in values)
    if not ok:
        raise InputError(f"--{param.name.replace('_', '-')} {value!r}: expected "
                         "comma-separated positive numbers, e.g. 1.3,1.15 (or '' for none)")
    return values


def _keep(ctx, param, value):
    """Keeps an option for ``_run_all`` in the context, out of the commands' signatures."""
    ctx.meta[f"dem_orch.{param.name}"] = value
    return value


_executor_options = [
    click.option("--executor", type=click.Choice(["local", "dask"]), default=None,
                 expose_value=False, callback=_keep,
                 help="where the cases run: local (a process pool on this machine) or dask "
                      "(a Dask cluster) [default: $DEM_ORCH_EXECUTOR, else local]"),
    click.option("--scheduler", metavar="ADDRESS", default=None, expose_value=False,
                 callback=_keep,
                 help="running Dask scheduler to send the cases to, e.g. tcp://host:8786 "
                      "(default with --executor dask: a LocalCluster of --jobs workers)"),
]

_engine_options = [
    click.option("--engine", default="lammps", show_default=True, help="engine name"),
    click.option("--engine-path", default=None, help="engine executable"),
]

#: where a batch's cases run and their results go
_pool_options = [
    click.option("--jobs", type=click.IntRange(min=1), default=None,
                 help="cases run at once (default: the number of cores; with --scheduler "
                      "the cluster's workers decide)"),
    click.option("--out", type=click.Path(file_okay=False, path_type=Path),
                 default=Path("runs"), show_default=True, help="root of the run directories"),
    *_executor_options,
]

_batch_options = [
    click.option("--mixes", "mix_spec", default="all", show_default=True,
                 help="comma-separated mix names, or all"),
    click.option("--preset", "preset", default="ci", show_default=True,
                 help="fidelity preset"),
    click.option("--scene", default="slump", show_default=True,
                 help="scene name or .toml; several comma-separated, e.g. slump,jring"),
    *_engine_options,
    click.option("--mix-file", type=click.Path(path_type=Path), default=None,
                 help="mixes CSV (default: cases/mixes.csv)"),
    _fill_option,
    *_pool_options,
]


def options(opts):
    """A decorator applying click options ``opts`` in their listed (help) order."""
    def apply(f):
        for opt in reversed(opts):
            f = opt(f)
        return f
    return apply


batch_options = options(_batch_options)


def _batch_cases(mix_spec, preset, scene, engine, engine_path, mix_file, seeds=(1,),
                 model=None, fill_from=None, rolling="relative"):
    """One case per scene, mix and seed; the engine is detected and each scene loaded once.
    ``scene`` may name several scenes, comma-separated; ``model`` (fitted factors) is applied
    to every mix."""
    from dataclasses import replace

    from .mixes import load_mix
    names = _mix_names(mix_spec, mix_file)
    fill = _fill_mix(fill_from, mix_file)
    cases = []
    for scene_name in [n.strip() for n in scene.split(",") if n.strip()]:
        first = _case(names[0], scene_name, preset, engine, engine_path, seeds[0], {},
                      mix_file)
        first.scene.check(first.resolve())
        first.template.supports_rolling(rolling, first.profile)
        mixes = [load_mix(name, mix_file) for name in names]
        cases += [replace(first, mix=model.apply(m) if model else m, seed=seed, fill_mix=fill,
                          rolling=rolling)
                  for m in mixes for seed in seeds]
    return cases


def _by_scene(outcomes) -> dict[str, list]:
    """Outcomes grouped by scene name, in the order the scenes came."""
    groups: dict[str, list] = {}
    for o in outcomes:
        groups.setdefault(o.case.scene.name, []).append(o)
    return groups


def _run_all(cases, out, jobs, desc, partial=False):
    """Run ``cases`` as a batch; every failure is listed. Unless ``partial``, one failure
    raises EngineError here; with it, the failures come back as a third value, for the
    caller to report on the rest before it raises."""
    import time

    from .batch import run_batch
    from .errors import EngineError
    ctx = click.get_current_context(silent=True)
    meta = ctx.meta if ctx is not None else {}
    t0 = time.perf_counter()
    outcomes = run_batch(cases, out, jobs=jobs, desc=desc,
                         executor=meta.get("dem_orch.executor"),
                         scheduler=meta.get("dem_orch.scheduler"))
    failed = [o for o in outcomes if o.error]
    for o in failed:
        click.echo(f"  {o.case.scene.name} {o.case.mix.name} {o.case.fidelity.name} seed "
                   f"{o.case.seed}: failed: {o.error}", err=True)
    wall = time.perf_counter() - t0
    if partial:
        return [o for o in outcomes if not o.error], wall, failed
    if failed:
        raise EngineError(_failed_line(failed, outcomes))
    return outcomes, wall


def _failed_line(failed, outcomes, caveated=()) -> str:
    """How many of ``outcomes`` failed, and how many more were left out for a caveat."""
    counts = [f"{len(failed)} of {len(outcomes)} runs failed"] if failed else []
    if caveated:
        counts.append(f"{len(caveated)} left out for a caveat" if failed else
                      f"{len(caveated)} of {len(outcomes)} runs left out for a caveat")
    return ", ".join(counts) + " (listed above)"


def _raise_if_left_out(failed, finished, left_out: str, caveated=()) -> None:
    """After the ``finished`` runs' results are printed: the error naming the ``failed``
    ones and the ``caveated`` ones (finished, but not the scene's quantity), and
    ``left_out``, where the printed results leave them out."""
    if failed or caveated:
        from .errors import EngineError
        raise EngineError(f"{_failed_line(failed, finished + failed, caveated)}; {left_out}")


def _beside(stem: Path, suffix: str) -> Path:
    """``stem`` + ``suffix``; not ``with_suffix``: build keys such as liggghts-3.8.0 hold dots."""
    return stem.with_name(stem.name + suffix)


def _profile_record(profile) -> dict:
    return {"engine": profile.engine, "version": profile.version, "key": profile.key}


def _shown(df):
    return df.astype(object).where(df.notna(), "—").to_string(index=False)


@cli.command()
@batch_options
@click.option("--update-goldens", is_flag=True,
              help="store this run's results as the goldens of this engine build and preset")
def regress(mix_spec, preset, scene, engine, engine_path, mix_file, fill_from, jobs, out,
            update_goldens):
    """Run every mix of every scene (comma-separated) and compare with the goldens of this
    engine build; exit 1 on failure."""
    from . import regress as rg
    from .errors import InputError
    if update_goldens and fill_from:
        raise InputError("--update-goldens with --fill-from: goldens are of runs that fill "
                         "with their own mix; drop --fill-from")
    cases = _batch_cases(mix_spec, preset, scene, engine, engine_path, mix_file,
                         fill_from=fill_from)
    profile = cases[0].profile
    scenes = {c.scene.name: c.scene for c in cases}
    if not update_goldens:
        refs = {n: rg.load_reference(n, preset, profile.key) for n in scenes}
    outcomes, wall = _run_all(cases, out, jobs, "regress")
    n_bad = n_all = 0
    for name, group in _by_scene(outcomes).items():
        sc = scenes[name]
        results = {o.case.mix.name: rg.summary(o.metrics, sc) for o in group}
        if update_goldens:
            path = rg.golden_path(name, preset, profile.key)
            rg.write_goldens(path, results, f"dem-run regress --scene {name} --preset "
                             f"{preset} --update-goldens", _profile_record(profile), 1)
            click.echo(f"goldens of {name} for {len(results)} mixes written to {path}")
            continue
        goldens, scatter = refs[name]
        checks = []
        for mix, got in results.items():
            if mix not in goldens["mixes"]:
                raise click.ClickException(f"no golden for scene {name}, mix {mix}")
            checks += rg.compare(mix, got, goldens["mixes"][mix], scatter["sd"], sc)
        df = rg.table(checks, sc)
        click.echo(f"{profile.describe()}, scene {name}, preset {preset}; Δ = run − golden")
        click.echo(_shown(df))
        click.echo(rg.tolerance_line(scatter["sd"], sc))
        bad = int((~df["pass"]).sum())
        click.echo(f"{len(df) - bad} of {len(df)} mixes pass")
        n_bad, n_all = n_bad + bad, n_all + len(df)
    click.echo(f"{len(outcomes)} runs; wall time {wall:.1f} s with --jobs {jobs or 'auto'}")
    if n_bad:
        sys.exit(1)


@cli.command()
@batch_options
@click.option("--seeds", default="1,2,3,4", show_default=True, help="packing seeds")
def scatter(mix_spec, preset, scene, engine, engine_path, mix_file, fill_from, jobs, out,
            seeds):
    """Run each mix with several packing seeds and store the seed-to-seed scatter that the
    regression's tolerances come from."""
    from . import regress as rg
    from .errors import InputError
    if fill_from:
        raise InputError("--fill-from: the stored scatter is of runs that fill with their own "
                         "mix, as the goldens it sets tolerances for; drop --fill-from")
    seed_list = _seed_list(seeds)
    if len(seed_list) < 2:
        raise InputError("--seeds: the scatter needs at least two seeds")
    cases = _batch_cases(mix_spec, preset, scene, engine, engine_path, mix_file, seed_list)
    outcomes, wall = _run_all(cases, out, jobs, "scatter")
    profile = cases[0].profile
    for name, group in _by_scene(outcomes).items():
        sc = group[0].case.scene
        per_seed: dict[str, list[dict]] = {}
        for o in group:
            per_seed.setdefault(o.case.mix.name, []).append(rg.summary(o.metrics, sc))
        path = rg.scatter_path(name, preset, profile.key)
        data = rg.write_scatter(path, per_seed, f"dem-run scatter --scene {name} --preset "
                                f"{preset} --seeds {seeds}", _profile_record(profile))
        click.echo(f"scene {name}: " + rg.tolerance_line(data["sd"], sc))
        click.echo(f"  written to {path}")
    click.echo(f"{len(outcomes)} runs in {wall:.0f} s")


def _seed_list(seeds: str) -> tuple[int, ...]:
    from .errors import InputError
    try:
        return tuple(int(s) for s in seeds.split(","))
    except ValueError:
        raise InputError(f"--seeds {seeds!r}: expected comma-separated integers") from None


def _seed_means(outcomes) -> dict[str, dict]:
    """Each mix's metrics averaged over the seeds that finished (None where none gave a
    number): a mix's answer without one packing's luck."""
    values: dict[str, dict[str, list]] = {}
    for o in outcomes:
        for k, v in o.metrics.items():
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                values.setdefault(o.case.mix.name, {}).setdefault(k, []).append(v)
    return {mix: {k: sum(v) / len(v) for k, v in m.items()} for mix, m in values.items()}


@cli.command()
@batch_options
@_model_option
@_rolling_option
@click.option("--seeds", default="1", show_default=True,
              help="packing seeds; with several, each mix is compared by its mean over them")
def validate(mix_spec, preset, scene, engine, engine_path, mix_file, fill_from, jobs, out,
             model_path, rolling, seeds):
    """Simulated results next to the published experiments, for every scene given."""
    from . import validate as va
    model = _model(model_path, rolling)
    seed_list = _seed_list(seeds)
    cases = _batch_cases(mix_spec, preset, scene, engine, engine_path, mix_file, seed_list,
                         model=model, fill_from=fill_from, rolling=rolling)
    outcomes, wall, failed = _run_all(cases, out, jobs, "validate", partial=True)
    profile = cases[0].profile
    out.mkdir(parents=True, exist_ok=True)
    # The finished runs are compared even when some failed: the table says how many mixes
    # it holds, the failures are listed above it, and the exit status is still an error.
    caveated = []
    for name, group in _by_scene(outcomes).items():
        sc = group[0].case.scene
        # A run whose answer carries a caveat (a fill that arched: its slump counts a void)
        # is not the test's quantity; compared, it would pass for one.
        kept = []
        for o in group:
            notes = sc.caveats(o.metrics)
            if notes:
                click.echo(f"  {name} {o.case.mix.name} {o.case.fidelity.name} seed "
                           f"{o.case.seed}: left out: {'; '.join(notes)}", err=True)
                caveated.append(o)
            else:
                kept.append(o)
        group = kept
        df = va.compare(_seed_means(group), sc)
        if df.empty:
            click.echo(f"scene {name}: none of these mixes has published results")
            continue
        stats = va.statistics(df, {o.case.mix.name: o.case.mix for o in group})
        stem = out / (f"validate-{name}-{preset}-{profile.key}"
                      + (f"-{model_path.stem}" if model else "")
                      + (f"-fill{fill_from}" if fill_from else "")
                      + ("" if rolling == "relative" else f"-{rolling}")
                      + ("" if seed_list == (1,) else "-seeds" + "_".join(map(str, seed_list))))
        df.to_csv(_beside(stem, ".csv"), index=False, float_format="%.4g")
        stats.to_csv(_beside(stem, "-stats.csv"), index=False, float_format="%.4g")
        va.plot(df, sc, _beside(stem, ".png"), f"{profile.engine} {profile.version}, scene "
                f"{name}, preset {preset}"
                + ("" if rolling == "relative" else f", rolling {rolling}"))
        scale = {q: sc.spec(m).scale for q, m in va.quantities(sc).items()}
        unit = {q: sc.spec(m).unit for q, m in va.quantities(sc).items()}
        show = df.assign(simulated=[round(scale[q] * v, 2) for q, v in
                                    zip(df["quantity"], df["simulated"])],
                         measured=[round(scale[q] * v, 2) for q, v in
                                   zip(df["quantity"], df["measured"])],
                         unit=[unit[q] for q in df["quantity"]],
                         deviation=(100 * df["deviation"]).round(1))
        # A model's factors hold for the preset and engine they were fitted on; applied
        # elsewhere, the table is a test of how they carry over, and says so.
        fitted_on = model.fitted_on if model else {}
        elsewhere = ", ".join(
            f"{what} {fitted_on[key]}" for key, what, here in
            (("preset", "at preset", preset), ("engine", "on", profile.key))
            if fitted_on.get(key) not in (None, here))
        fitted = (f"; model {model_path.name}: " + ", ".join(
            f"{k} ×{v:.3g}" for k, v in model.factors.items())
            + (f", held-out error {100 * model.held_out_error:.1f} %"
               if model.held_out_error is not None else "")
            + (f" (fitted {elsewhere})" if elsewhere else "")
            ) if model else ""
        seeded = ("" if seed_list == (1,) else f"; seed {seed_list[0]}" if len(seed_list) == 1
                  else f"; each mix the mean of seeds {','.join(map(str, seed_list))}")
        click.echo(f"scene {name}; deviation % of measured{fitted}{seeded}")
        click.echo(show.to_string(index=False))
        click.echo(stats.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
        click.echo("rank_ceiling: the highest rank correlation a model can reach whose "
                   "answer moves one way with every friction and the cohesion")
        click.echo(f"written: {stem}.csv, {stem}.png")
    click.echo(f"wall time {wall:.0f} s")
    _raise_if_left_out(failed, outcomes, "the tables above leave them out", caveated)


@cli.command()
@click.option("--scene", default="slump", show_default=True, help="scene name or .toml")
@click.option("--preset", default="ci", show_default=True, help="fidelity preset")
@click.option("--mixes", "mix_spec", default=None,
              help="mixes to fit on, comma-separated [default: every mix with experiments "
                   "for the scene]")
@click.option("--factor", "factor_specs", multiple=True, required=True,
              metavar="NAME=LOW:HIGH",
              help="a model factor and the range of scales searched, e.g. gamma=0.25:4; "
                   "factors: gamma, mu_r, mu_s, e; repeatable")
@click.option("--trials", type=click.IntRange(min=1), default=12, show_default=True,
              help="questions of each fit, each a run of every mix it fits on: the "
                   "design's points (surface) or the sampler's trials (tpe)")
@click.option("--folds", type=click.IntRange(min=2), default=3, show_default=True,
              help="folds of the cross-validation over the mixes")
@click.option("--seed", "sampler_seed", type=int, default=1, show_default=True,
              help="the sampler's seed: the same seed asks the same questions, so a killed "
                   "fit resumes from its cached runs")
@click.option("--method", type=click.Choice(["surface", "tpe"]), default="surface",
              show_default=True,
              help="surface: a seeded Sobol design and quadratic response surfaces, the "
                   "same design for every fold, so the folds reuse the full fit's runs; "
                   "tpe: Optuna's adaptive sampler, a run per trial and fold")
@options(_engine_options)
@click.option("--mix-file", type=click.Path(path_type=Path), default=None,
              help="mixes CSV (default: cases/mixes.csv)")
@options(_pool_options)
@_rolling_option
@click.option("--write", "model_out", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("calibrated.toml"), show_default=True,
              help="the fitted model, for --model")
def fit(scene, preset, mix_spec, factor_specs, trials, folds, sampler_seed, method, engine,
        engine_path, mix_file, jobs, out, rolling, model_out):
    """Fit model factors (scales on mix parameters) to the published experiments, and
    report their error on mixes held out of the fit (k-fold over the mixes)."""
    import math
    from dataclasses import replace

    from . import fit as ft
    from .batch import run_batch
    from .errors import InputError
    from .experiments import load_experiments
    from .mixes import load_mix
    from .validate import quantities
    factors = [ft.Factor.parse(f) for f in factor_specs]
    first = _case(_mix_names("all", mix_file)[0], scene, preset, engine, engine_path, 1, {},
                  mix_file)
    first.template.supports_rolling(rolling, first.profile)
    first = replace(first, rolling=rolling)
    sc = first.scene
    exp = load_experiments()
    with_data = sorted(set(exp[(exp["test"] == sc.kind)
                               & exp["quantity"].isin(quantities(sc))]["mix"]))
    mixes = with_data if mix_spec is None else _mix_names(mix_spec, mix_file)
    missing = sorted(set(mixes) - set(with_data))
    if missing:
        raise InputError(f"mixes {', '.join(missing)} have no experiments for scene "
                         f"{sc.name}; fit on {', '.join(with_data)}")
    ft.folds(mixes, folds)
    ft.check_trials(method, trials, len(factors))
    first.scene.check(first.resolve())
    raw = {m: load_mix(m, mix_file) for m in mixes}
    ctx = click.get_current_context()
    questions, asked, told = [0], set(), set()

    def evaluate(values, names):
        questions[0] += len(names)
        point = tuple(sorted(values.items()))
        asked.update((point, m) for m in names)
        model = ft.Model(values)
        results, cases = {}, []
        for m in names:
            try:
                cases.append(replace(first, mix=model.apply(raw[m])))
            except InputError:
                results[m] = None   # a scale that leaves a parameter's range: a failed run
        outcomes = run_batch(cases, out, jobs=jobs, desc="fit",
                             executor=ctx.meta.get("dem_orch.executor"),
                             scheduler=ctx.meta.get("dem_orch.scheduler"))
        for o in outcomes:
            # A run whose answer carries a caveat (a fill that arched: the slump counts a
            # void) is not the scene's quantity: the fit leaves it out as it does a failure.
            why = o.error or "; ".join(sc.caveats(o.metrics))
            if why and (point, o.case.mix.name) not in told:
                # Once: the folds ask the full fit's questions again.
                told.add((point, o.case.mix.name))
                click.echo(f"  {o.case.mix.name} at {values}: left out: {why}", err=True)
            results[o.case.mix.name] = None if why else o.metrics
        return results

    cv = ft.cross_validate(evaluate, mixes, factors, sc, trials, folds, sampler_seed,
                           {"scene": sc.name, "preset": preset,
                            "engine": first.profile.key, "rolling": rolling}, method)
    model = cv.model
    model.write(model_out)
    for i, (part, f) in enumerate(zip(ft.folds(mixes, folds), cv.fold_fits), start=1):
        click.echo(f"fold {i}: fitted without {', '.join(part)}: "
                   + ", ".join(f"{k} ×{v:.3g}" for k, v in f.factors.items())
                   + " (error on the mixes fitted: "
                   + (f"{100 * f.error:.1f} %" if math.isfinite(f.error) else
                      f"{100 * f.predicted_error:.1f} % predicted by the surfaces")
                   + f"; {int(f.trials['failed'].astype(bool).sum())} of {len(f.trials)} "
                   "questions failed)")
    click.echo("fitted on all mixes: " + ", ".join(
        f"{k} ×{v:.3g} ± {model.spread[k]:.2g}" for k, v in model.factors.items())
        + f" (error {100 * model.fitted_on['error']:.1f} %)")
    click.echo(f"held-out error {100 * model.held_out_error:.1f} % (each mix predicted by "
               f"factors fitted without it); measured parameters as they are: "
               f"{100 * model.raw_error:.1f} %")
    click.echo(f"{len(asked)} distinct runs for {questions[0]} questions (a question "
               f"asked again, or answered before this fit, is read from disk); written: "
               f"{model_out}")


@cli.command()
@click.option("--mix", default="B1", show_default=True, help="mix name")
@click.option("--base", default="default", show_default=True,
              help="preset the ladder turns one knob at a time away from")
@click.option("--reference", default="real", show_default=True,
              help="finest preset: the answer the others are measured against")
@click.option("--scene", default="slump", show_default=True, help="scene name or .toml")
@options(_engine_options)
@click.option("--sizes", callback=_floats, default=None,
              help="size scales the ladder tries [default: 2.5,2.0,1.5]")
@click.option("--moduli", callback=_floats, default=None,
              help="shear moduli (Pa) the ladder tries [default: 1e8]")
@click.option("--dt-fractions", callback=_floats, default=None,
              help="timestep fractions of T_R the ladder tries [default: 0.15,0.05]")
@options(_pool_options)
def tradeoff(mix, base, reference, scene, engine, engine_path, sizes, moduli, dt_fractions,
             jobs, out):
    """CPU time against deviation from the reference, for a ladder of fidelities; rungs the
    scene refuses (e.g. grains too coarse for its gaps) are listed and left out."""
    from dataclasses import replace

    from . import tradeoff as tr
    from .errors import InputError
    from .fidelity import load_preset
    case = _case(mix, scene, base, engine, engine_path, 1, {})
    # Wall element size is a knob only where the walls are meshes.
    mesh = MESH_LADDER if getattr(case.profile.capabilities, "mesh_walls", False) else ()
    rungs = []
    name = _scene_name(scene)
    knobs = {k: v for k, v in (("sizes", sizes), ("moduli", moduli),
                                ("dt_fractions", dt_fractions)) if v is not None}
    for r in tr.ladder(load_preset(base, name), load_preset(reference, name),
                       mesh_sizes=mesh, **knobs):
        try:
            case.scene.check(replace(case, fidelity=r.fidelity).resolve())
            rungs.append(r)
        except InputError as exc:
            click.echo(f"  {r.fidelity.name}: left out: {exc}")
    cases = [replace(case, fidelity=r.fidelity) for r in rungs]
    from .errors import EngineError
    # A rung refused by the run's own checks (an overlap, a fill that arched) is a finding of
    # the ladder: the rest is still tabled, and the command then fails naming it.
    outcomes, wall, failed = _run_all(cases, out, jobs, "tradeoff", partial=True)
    done = {o.case.fidelity: o.metrics for o in outcomes}
    if rungs[-1].fidelity not in done:
        raise EngineError(f"the reference {reference} failed (listed above); the ladder has "
                          "nothing to measure against")
    kept = [r for r in rungs if r.fidelity in done]
    df = tr.table(kept, [done[r.fidelity] for r in kept], case.scene)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"tradeoff-{case.scene.name}-{mix}-{case.profile.key}"
    df.to_csv(_beside(stem, ".csv"), index=False, float_format="%.4g")
    tr.plot(df, case.scene, _beside(stem, ".png"), f"{case.profile.engine} "
            f"{case.profile.version}, {case.scene.name}, mix {mix}: cost against deviation "
            f"from the {reference} preset")
    cols = tr.shown_columns(case.scene)
    click.echo(df[cols].astype(object).where(df[cols].notna(), "—")
               .to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    click.echo(f"written: {stem}.csv, {stem}.png; wall time {wall:.0f} s")
    _raise_if_left_out(failed, outcomes, "the table above leaves them out")


@cli.command()
@click.option("--scene", default="slump_small", show_default=True,
              help="scene name or .toml")
@click.option("--preset", default="test", show_default=True, help="fidelity preset")
@click.option("--mix", "base", default="B1", show_default=True,
              help="mix the samples are named after (every parameter is screened)")
@click.option("--trajectories", type=click.IntRange(min=2), default=6, show_default=True,
              help="Morris trajectories: (factors + 1) runs each")
@click.option("--spread", type=click.FloatRange(0.05, 0.9), default=0.5, show_default=True,
              help="each factor from (1 - spread) to (1 + spread) times its nine-mix mean")
@click.option("--design-seed", type=int, default=1, show_default=True,
              help="seed of the Morris design (the packing seed stays 1)")
@options(_engine_options)
@click.option("--mix-file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="mixes CSV whose means the ranges centre on (default: cases/mixes.csv)")
@options(_pool_options)
def sensitivity(scene, preset, base, trajectories, spread, design_seed, engine, engine_path,
                mix_file, jobs, out):
    """Morris screening of the seven contact parameters of a mix: which moves the scene's
    results most, over a range around the nine mixes and over the mixes' own span."""
    import json
    from dataclasses import replace

    import pandas as pd

    from . import regress as rg
    from . import sensitivity as se
    from .mixes import load_mixes
    case = _case(base, scene, preset, engine, engine_path, 1, {}, mix_file)
    fs = se.factors(load_mixes(mix_file), spread)
    rows = se.design(fs, trajectories, design_seed)
    mixes = se.sample_mixes(case.mix, fs, rows)
    outcomes, wall = _run_all([replace(case, mix=m) for m in mixes], out, jobs, "sensitivity")
    specs = [m for m in case.scene.metrics if m.compare == "sigma"]
    names = [m.name for m in specs]
    runs = pd.DataFrame(rows, columns=[f.name for f in fs])
    runs.insert(0, "mix", [m.name for m in mixes])
    for name in names + ["particles", "engine_time"]:
        runs[name] = [o.metrics.get(name) for o in outcomes]
    table = se.indices(fs, rows, runs, names, design_seed)
    # The seed scatter of this scene and preset, where measured: the μ* it alone would give.
    scatter = rg.scatter_path(case.scene.name, preset, case.profile.key)
    sd = json.loads(scatter.read_text())["sd"] if scatter.exists() else {}
    floors = {n: se.noise_floor(sd[n]) if sd.get(n) is not None else None for n in names}
    table["noise_floor"] = table["metric"].map(floors)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"sensitivity-{case.scene.name}-{preset}-{case.profile.key}"
    runs.to_csv(_beside(stem, "-runs.csv"), index=False, float_format="%.6g")
    table.to_csv(_beside(stem, ".csv"), index=False, float_format="%.4g")
    se.plot(table, {m.name: (m.label, m.scale, m.unit) for m in specs}, _beside(stem, ".png"),
            f"{case.profile.engine} {case.profile.version}, {case.scene.name} at {preset}: "
            f"Morris, {trajectories} trajectories, factors ×{1 - spread:g}–{1 + spread:g} of "
            "the nine-mix mean", floors)
    for m in specs:
        t = table[table["metric"] == m.name].sort_values("rank")
        mean = runs[m.name].mean()
        floor = ("" if floors[m.name] is None else
                 f"; μ* of the seed scatter alone {m.scale * floors[m.name]:.1f}")
        click.echo(f"{m.label} ({m.unit}; mean over the design {m.scale * mean:.1f}{floor}):")
        for r in t.itertuples():
            click.echo(f"  {r.rank}. {se.FACTORS[r.factor]:<7} μ* {m.scale * r.mu_star:7.1f} "
                       f"± {m.scale * r.mu_star_conf:5.1f}   μ {m.scale * r.mu:+7.1f}   "
                       f"σ {m.scale * r.sigma:6.1f}   over the mixes "
                       f"{m.scale * r.over_the_mixes:5.1f}")
    click.echo(f"written: {stem}.csv, {stem}-runs.csv, {stem}.png; {len(outcomes)} runs, "
               f"wall time {wall:.0f} s")


@cli.command()
@click.option("--scene", default="slump", show_default=True, help="scene name or .toml")
@click.option("--fidelity", "preset", default="default", show_default=True,
              help="preset whose size scale and element size the meshes follow")
@click.option("--mesh-size", type=float, default=None, help="override: element size, m")
def meshes(scene, preset, mesh_size):
    """Generate (or reuse) the scene's wall meshes and print their checks."""
    from . import meshes as ms
    from .mixes import load_psd
    fid = _fidelity(preset, {"mesh_size": mesh_size}, scene)
    sc = _scene(scene, {})
    walls = sc.walls(load_psd().scaled(fid.size_scale))
    paths = ms.wall_meshes({w.name: w.shape for w in walls}, fid.mesh_size, ms.default_cache())
    click.echo(f"scene {sc.name}, element size {fid.mesh_size:g} m")
    for w in walls:
        r = ms.check_stl(paths[w.name], w.shape.area, w.shape.bbox)
        click.echo(f"  {w.name:<7} {r.triangles:6d} triangles  area {r.area:.5f} m² "
                   f"(analytic {w.shape.area:.5f}, {100 * (r.area / w.shape.area - 1):+.2f} %)"
                   f"  {paths[w.name]}")


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 600 else f"{seconds / 60:.0f} min"


@cli.command()
@click.option("--scene", "scenes", default="all", show_default=True,
              help="scene names, comma-separated, or all")
@click.option("--engine", default="lammps", show_default=True, help="engine name")
@click.option("--record", "record_dirs", multiple=True, type=click.Path(path_type=Path),
              help="measure this finished run and keep it in cases/costs.json as its "
                   "scene's reference at its size scale (repeatable)")
@click.option("--check", "check_dirs", multiple=True, type=click.Path(path_type=Path),
              help="predict this finished run from its scene's other measured runs and "
                   "print the prediction beside what it measured (repeatable)")
def cost(scenes, engine, record_dirs, check_dirs):
    """Grains and engine time (one core) each scene's presets will take, scaled from the
    measured runs of that scene on the engine (dem_orch/cost.py says how)."""
    import pandas as pd

    from . import cost as cm
    from .errors import InputError
    from .fidelity import Fidelity, load_presets
    from .mixes import load_psd
    from .scenes import available, load_scene
    if record_dirs:
        kept = cm.record([cm.measure(d) for d in record_dirs])
        click.echo(f"{cm.COSTS.name}: {len(kept)} measured runs")
    refs = cm.load()
    if check_dirs:
        rows = []
        for d in check_dirs:
            got = cm.measure(d)
            # A run is predicted from the others: a kept run would predict itself exactly.
            others = [r for r in cm.references_for(refs, got.scene, got.engine)
                      if r.run != got.run]
            if not others:
                raise InputError(f"{d}: no other measured run of scene {got.scene} on "
                                 f"{got.engine} to predict it from; record one with dem-run "
                                 "cost --record")
            fid = Fidelity("run", got.size_scale, got.shear_modulus, got.dt_fraction, 0.05,
                           sector=got.sector)
            pr = cm.predict(others, fid)
            measured_core = got.engine_time * got.processes
            rows.append({"run": got.run, "from": _cost_sources(pr),
                         "grains": f"{pr.grains_placed:,} / {got.grains_placed:,}",
                         "dt": f"{pr.dt / got.dt:.3f}",
                         "stage lengths": " ".join(
                             f"{pr.stage_times[k] / v['time']:.2f}"
                             for k, v in got.stages.items() if v["time"] > 0),
                         "particle-steps": f"{pr.particle_steps / got.particle_steps:.3f}",
                         "ranks": got.processes,
                         "core time": f"{pr.engine_time:.0f} / {measured_core:.0f} s",
                         "ratio": f"{pr.engine_time / measured_core:.2f}"})
        click.echo("predicted / measured (stage lengths per stage; core time: the engine's "
                   "wall time times its ranks):")
        click.echo(_shown(pd.DataFrame(rows)))
        return
    names = list(available()) if scenes == "all" else [s.strip() for s in scenes.split(",")]
    d_max = load_psd().d_max
    rows = []
    for name in names:
        scene = load_scene(name)
        measured = cm.references_for(refs, name, engine)
        limit = getattr(scene, "largest_size_scale", None)
        for preset, fid in load_presets(scene=name).items():
            row = {"scene": name, "preset": preset, "size": f"×{fid.size_scale:g}"}
            if limit is not None and fid.size_scale > limit(d_max) * (1 + 1e-9):
                rows.append(row | {"grains": "refused: grains too coarse for the scene"})
                continue
            if not measured:
                rows.append(row | {"grains": f"no measured {engine} run"})
                continue
            pr = cm.predict(measured, fid)
            rows.append(row | {"grains": f"{pr.grains_placed:,} → {pr.grains:,}",
                               "dt": f"{pr.dt:.2e} s",
                               "particle-steps": f"{pr.particle_steps:.2e}",
                               "engine time": _duration(pr.engine_time),
                               "from": _cost_sources(pr)})
    click.echo(f"{engine}, one core; grains placed → after the strike-off; scaled from the "
               "measured runs in the last column (the one whose time per particle-step it "
               "takes, and the size scales the stage lengths come from):")
    click.echo(_shown(pd.DataFrame(rows)))


def _cost_sources(pr) -> str:
    t = pr.timing
    # A run on several ranks lends its core time per particle-step (no one-core run).
    unit = "µs" if t.processes == 1 else f"core-µs, {t.processes} ranks"
    lengths = ", ".join(f"×{s:g}" for s in pr.length_scales)
    return (f"×{t.size_scale:g}, {t.engine_time:.0f} s, "
            f"{1e6 * t.core_cost_per_particle_step:.2f} {unit}; lengths {lengths}")


def _knobs(p) -> str:
    return (f"size ×{p.size_scale:g}, G {p.shear_modulus:.3g} Pa, dt {p.dt_fraction:g} T_R, "
            f"frames every {p.dump_interval:g} s")


@cli.command()
@click.argument("run_dirs", nargs=-1, required=True,
                type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", "out_file", type=click.Path(dir_okay=False, path_type=Path),
              required=True, help="PNG to write")
@click.option("--title", default=None, help="plot title (default: mix, scene and curve)")
def plot(run_dirs, out_file, title):
    """Overlay the curves of finished runs of one scene (e.g. one mix on both engines, or at
    two presets) on one PNG, each labelled by its engine build, preset and final value."""
    from .report import overlay
    click.echo(overlay(list(run_dirs), out_file, title))


@cli.command(name="list")
def list_() -> None:
    """List scenes, mixes, fidelity presets and the engines found on this machine."""
    from .engines.profiles import EXECUTABLES, find_engines, probe
    from .fidelity import load_presets, preset_notes, scene_overrides
    from .mixes import load_mixes
    from .scenes import available
    click.echo("scenes:  " + ", ".join(f"{n} ({k})" for n, k in available().items()))
    click.echo("mixes:   " + ", ".join(load_mixes()))
    notes = preset_notes()
    click.echo("presets:")
    for name, p in load_presets().items():
        click.echo(f"  {name:<8} {_knobs(p)} — {notes[name]}")
    for scene, own in scene_overrides().items():
        click.echo(f"presets of scene {scene} (where they differ):")
        presets, notes = load_presets(scene=scene), preset_notes(scene=scene)
        for name in own:
            click.echo(f"  {name:<8} {_knobs(presets[name])} — {notes[name]}")
    click.echo("engines:")
    for engine in EXECUTABLES:
        found = find_engines(engine)
        if not found:
            click.echo(f"  {engine}: none found")
        for exe in found:
            try:
                profile = probe(engine, exe)
                click.echo(f"  {profile.describe()}")
                summary = profile.contact_summary()
                if summary:
                    click.echo(f"    {summary}")
            except DemOrchError as exc:
                click.echo(f"  {engine} {exe}: unusable ({exc})")


if __name__ == "__main__":
    main()
