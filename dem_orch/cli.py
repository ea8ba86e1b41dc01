"""``dem-run``: commands only — parse, call, print."""

from __future__ import annotations

import json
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


def _fidelity(preset: str, overrides: dict):
    from .fidelity import load_preset
    fid = load_preset(preset)
    changes = {k: v for k, v in overrides.items() if v is not None}
    return fid.replace(name=fid.name + ("+" if changes else ""), **changes) if changes else fid


def _settings(pairs: tuple[str, ...]) -> dict[str, dict[str, float]]:
    """``--set mix.e_pp=0.3 --set scene.lift_speed=0.1`` → {"mix": {...}, "scene": {...}}."""
    from .errors import InputError
    out: dict[str, dict[str, float]] = {"mix": {}, "scene": {}}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        group, dot, name = key.strip().partition(".")
        if not sep or not dot or group not in out or not name:
            raise InputError(f"--set {pair!r}: expected mix.<parameter>=<number> or "
                             "scene.<parameter>=<number>, e.g. --set mix.e_pp=0.3")
        try:
            out[group][name] = float(raw)
        except ValueError:
            raise InputError(f"--set {pair!r}: {raw!r} is not a number") from None
    return out


def _scene(scene: str, overrides: dict):
    from .scenes import load_scene
    path = Path(scene)
    if path.suffix == ".toml":
        if not path.is_file():
            from .errors import InputError
            raise InputError(f"scene file {scene} not found")
        return load_scene(path.stem, path, **overrides)
    return load_scene(scene, **overrides)


def _mix(mix: str, mix_file, overrides: dict):
    from .errors import InputError
    from .mixes import Mix, load_mix
    chosen = load_mix(mix, mix_file)
    unknown = set(overrides) - set(chosen.as_dict()) | ({"name"} & set(overrides))
    if unknown:
        known = [k for k in chosen.as_dict() if k != "name"]
        raise InputError(f"--set mix.{sorted(unknown)[0]}: unknown mix parameter; "
                         f"parameters: {', '.join(known)}")
    return chosen.replace(**overrides) if overrides else chosen


def _case(mix: str, scene: str, preset: str, engine: str, engine_path, seed: int, overrides,
          mix_file=None, settings=()):
    from .engines import detect
    from .mixes import load_materials, load_psd
    from .run import Case
    if seed < 0:
        raise click.BadParameter("must be >= 0", param_hint="--seed")
    changes = _settings(settings)
    materials = load_materials()
    return Case(mix=_mix(mix, mix_file, changes["mix"]), scene=_scene(scene, changes["scene"]),
                fidelity=_fidelity(preset, overrides), profile=detect(engine, engine_path),
                glass=materials["glass"], steel=materials["steel"], psd=load_psd(), seed=seed)


_fidelity_options = [
    click.option("--fidelity", "preset", default="default", show_default=True,
                 help="fidelity preset (see `dem-run list`)"),
    click.option("--size-scale", type=float, help="override: diameter factor"),
    click.option("--shear-modulus", type=float, help="override: model shear modulus, Pa"),
    click.option("--dt-fraction", type=float, help="override: timestep / Rayleigh time"),
    click.option("--dump-interval", type=float, help="override: seconds between frames"),
    click.option("--engine", default="lammps", show_default=True, help="engine name"),
    click.option("--engine-path", default=None, help="engine executable (default: found on PATH)"),
    click.option("--scene", default="slump", show_default=True,
                 help="scene name in cases/scenes, or a path to a scene .toml"),
    click.option("--mix-file", type=click.Path(path_type=Path), default=None,
                 help="mixes CSV in the format of cases/mixes.csv (default: that file)"),
    click.option("--set", "settings", multiple=True, metavar="GROUP.KEY=VALUE",
                 help="override one mix or scene parameter, e.g. mix.mu_s_pp=0.6 or "
                      "scene.lift_speed=0.1; repeatable"),
]


def fidelity_options(f):
    for opt in reversed(_fidelity_options):
        f = opt(f)
    return f


@cli.command()
@click.option("--mix", required=True, help="mix name, e.g. B1")
@fidelity_options
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("runs"),
              show_default=True, help="root of the run directories")
@click.option("--seed", type=int, default=1, show_default=True, help="packing seed")
@click.option("--force", is_flag=True, help="run again even if a finished run exists")
def slump(mix, preset, size_scale, shear_modulus, dt_fraction, dump_interval, engine,
          engine_path, scene, mix_file, settings, out, seed, force):
    """Run the slump test for one mix and print slump, slump flow and t500."""
    from .report import summary_table
    from .run import run_slump
    case = _case(mix, scene, preset, engine, engine_path, seed,
                 {"size_scale": size_scale, "shear_modulus": shear_modulus,
                  "dt_fraction": dt_fraction, "dump_interval": dump_interval},
                 mix_file, settings)
    metrics = run_slump(case, out, force=force)
    click.echo(summary_table(metrics))


@cli.command()
@click.option("--mix", required=True, help="mix name, e.g. B1")
@fidelity_options
@click.option("--seed", type=int, default=1, hidden=True)
def calibrate(mix, preset, size_scale, shear_modulus, dt_fraction, dump_interval, engine,
              engine_path, scene, mix_file, settings, seed):
    """Calibrate restitution → damping input by two-body runs and print the result."""
    from .run import calibrate_case
    case = _case(mix, scene, preset, engine, engine_path, seed,
                 {"size_scale": size_scale, "shear_modulus": shear_modulus,
                  "dt_fraction": dt_fraction, "dump_interval": dump_interval},
                 mix_file, settings)
    result = calibrate_case(case)
    click.echo(f"{case.profile.describe()}, mix {mix}, fidelity {case.fidelity.name}")
    for kind, r in result.items():
        click.echo(f"  {kind}: target e {r['target']:.3f}  {case.profile.capabilities.damping}"
                   f" input {r['input']:.5f}  measured e {r['measured']:.4f}  "
                   f"({r['runs']} collisions)")


@cli.command(name="list")
def list_() -> None:
    """List mixes, fidelity presets and the engines found on this machine."""
    from .engines.profiles import EXECUTABLES, find_engines, probe
    from .fidelity import load_presets, preset_notes
    from .mixes import load_mixes
    click.echo("mixes:   " + ", ".join(load_mixes()))
    notes = preset_notes()
    click.echo("presets:")
    for name, p in load_presets().items():
        click.echo(f"  {name:<8} size ×{p.size_scale:g}, G {p.shear_modulus:.3g} Pa, "
                   f"dt {p.dt_fraction:g} T_R, frames every {p.dump_interval:g} s — {notes[name]}")
    click.echo("engines:")
    for engine in EXECUTABLES:
        found = find_engines(engine)
        if not found:
            click.echo(f"  {engine}: none found")
        for exe in found:
            try:
                click.echo(f"  {probe(engine, exe).describe()}")
            except DemOrchError as exc:
                click.echo(f"  {engine} {exe}: unusable ({exc})")


if __name__ == "__main__":
    main()
