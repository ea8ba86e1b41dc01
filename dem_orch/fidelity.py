"""Fidelity: the knobs that trade accuracy for speed, and the named presets of cases/."""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from .errors import InputError
from .mixes import _check, _in_file, _key, _number, _path, _read_toml, _shown, _table
from .paths import CASES
from .shapes import SECTOR_MIRRORS

#: Wall element size, m. By the chord bound h²/(24 r²) it keeps the faceted area within 1 % on
#: any wall of radius 20 mm or more: the 30 mm top of the half-size test cone and up.
DEFAULT_MESH_SIZE = 0.01

#: A fidelity's name is part of every run directory's name: derived names add "+" (an override)
#: or a knob's value ("G1e+08"), but a path separator, whitespace or a leading "." never fits.
FIDELITY_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,59}")
#: A preset's name is typed on the command line and shown in tables: kept to the mix names' set.
PRESET_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,39}")


@dataclass(frozen=True)
class Fidelity:
    """How finely a scene is modelled.

    size_scale     every particle diameter × this (coarse graining; count falls as 1/s³)
    shear_modulus  model shear modulus of the particles, Pa (stiffness reduction; T_R ∝ 1/√G)
    dt_fraction    timestep as a fraction of the Rayleigh time of the smallest sphere
    dump_interval  simulated seconds between frames written for the metrics
    mesh_size      element size of the wall meshes, m (see dem_orch.meshes for its relation
                   to the area error of a curved wall)
    sector         degrees of an axisymmetric scene modelled: 360 the whole, 180 or 90 a
                   half or a quarter between mirror planes (grains fall as sector / 360);
                   scenes without that symmetry refuse anything but 360
    """

    name: str
    size_scale: float
    shear_modulus: float
    dt_fraction: float
    dump_interval: float
    mesh_size: float = DEFAULT_MESH_SIZE
    sector: float = 360.0

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and FIDELITY_NAME.fullmatch(self.name)):
            raise InputError(f"fidelity name {_shown(self.name)} is not a safe directory name; "
                             "use up to 60 letters, digits, '_', '-', '.' or '+', not starting "
                             "with '.', '-' or '+'")

        def check(field_: str, ok, allowed: str) -> None:
            _check(f"fidelity {self.name}: {field_}", getattr(self, field_), ok, allowed)
        # Coarser than ×4 puts fewer than three of the largest grains across the cone's top.
        check("size_scale", lambda v: 0.25 <= v <= 4, "0.25 <= size_scale <= 4")
        check("shear_modulus", lambda v: 1e5 <= v <= 1e11, "1e5 <= G <= 1e11 Pa")
        # Beyond one Rayleigh time the explicit integration of a Hertz contact diverges.
        check("dt_fraction", lambda v: 0 < v <= 1.0, "0 < dt_fraction <= 1")
        check("dump_interval", lambda v: 1e-4 <= v <= 1.0, "1e-4 <= dump_interval <= 1 s")
        # The triangle count grows as 1/h²: 914 on the standard cone at 0.02 m, some 3.7e5 at
        # 1 mm, already slower to mesh and to contact-search than the run it serves. Above
        # 0.1 m a wall is a handful of facets and fails the area check of dem_orch.meshes.
        check("mesh_size", lambda v: 1e-3 <= v <= 0.1, "1e-3 <= mesh_size <= 0.1 m")
        check("sector", lambda v: float(v) in SECTOR_MIRRORS,
              " or ".join(f"{k:g}" for k in SECTOR_MIRRORS) + " degrees")

    def replace(self, **changes) -> "Fidelity":
        return Fidelity(**(asdict(self) | changes))

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def mirrors(self) -> tuple[str, ...]:
        """The axes normal to the mirror planes that cut the modelled sector."""
        return SECTOR_MIRRORS[float(self.sector)]


#: knobs a preset may leave out, at the Fidelity default
OPTIONAL = {"sector": Fidelity.sector}


def _preset_tables(path: Path | None) -> tuple[Path, dict[str, dict], dict[str, dict]]:
    """The checked ``[preset.<name>]`` tables of a fidelity file (default
    ``cases/fidelity.toml``) and its ``[scene.<scene>.<preset>]`` overrides: only known keys,
    every number a number, ``note`` text; an override names a preset of the file."""
    path = Path(path) if path else CASES / "fidelity.toml"
    data = _read_toml(path, "fidelity file")
    numbers = [f.name for f in fields(Fidelity) if f.name != "name"]
    _table(path, "the top level", data, ["preset", "scene"], ["preset"])
    presets = data["preset"]
    if not isinstance(presets, dict) or not presets:
        raise InputError(f"{_path(path)}: no presets; add a [preset.<name>] table with "
                         f"{', '.join(numbers)}")
    for name, values in presets.items():
        _preset_name(path, name)
        _table_with_note(path, f"[preset.{name}]", values, numbers,
                         [k for k in numbers if k not in OPTIONAL])
    scenes = data.get("scene", {})
    _table(path, "[scene]", scenes, scenes.keys() if isinstance(scenes, dict) else ())
    for scene, table in scenes.items():
        _table(path, f"[scene.{scene}]", table, presets.keys())
        for name, values in table.items():
            where = f"[scene.{scene}.{name}]"
            _table_with_note(path, where, values, numbers)
            # Checked whichever scene is asked for: a bad override fails every load alike.
            merged = OPTIONAL | presets[name] | values
            _in_file(path, Fidelity, name=name,
                     **{k: _number(path, f"{where} {k}" if k in values else
                                   f"[preset.{name}] {k}", merged[k]) for k in numbers})
    return path, presets, scenes


def _preset_name(path: Path, name: str) -> None:
    if not PRESET_NAME.fullmatch(name):
        raise InputError(f"{_path(path)}: preset name {_key(name)} is not allowed; use 1–40 "
                         "letters, digits, '_', '-' or '.', starting with a letter, digit or "
                         "'_'")


def _table_with_note(path: Path, where: str, values, numbers, required=()) -> None:
    _table(path, where, values, [*numbers, "note"], required)
    note = values.get("note", "")
    if not isinstance(note, str):
        raise InputError(f"{_path(path)}: {where} note = {_shown(note)} is not text; write "
                         'note = "<text>"')


def _merged(presets: dict, scenes: dict, scene: str | None) -> dict[str, dict]:
    """Each preset's table with ``scene``'s overrides over it (its note too, if it has one)."""
    own = scenes.get(scene, {}) if scene else {}
    return {name: OPTIONAL | values | own.get(name, {}) for name, values in presets.items()}


def load_presets(path: Path | None = None, scene: str | None = None) -> dict[str, Fidelity]:
    """The named presets of a fidelity file (default ``cases/fidelity.toml``), as they apply
    to the scene named ``scene``: its ``[scene.<scene>.<preset>]`` tables replace the knobs
    they give (a scene whose gaps refuse the general preset's coarse grains has its own)."""
    path, presets, scenes = _preset_tables(path)
    numbers = [f.name for f in fields(Fidelity) if f.name != "name"]
    return {name: _in_file(path, Fidelity, name=name,
                           **{k: _number(path, f"[preset.{name}] {k}", values[k])
                              for k in numbers})
            for name, values in _merged(presets, scenes, scene).items()}


def load_preset(name: str, scene: str | None = None) -> Fidelity:
    """Preset ``name`` as it applies to the scene named ``scene`` (see load_presets)."""
    presets = load_presets(scene=scene)
    if name not in presets:
        raise InputError(f"unknown fidelity preset {_shown(name)}; presets: {', '.join(presets)}")
    return presets[name]


def preset_notes(path: Path | None = None, scene: str | None = None) -> dict[str, str]:
    """Each preset's ``note`` for ``scene`` (empty when it has none)."""
    _, presets, scenes = _preset_tables(path)
    return {k: v.get("note", "") for k, v in _merged(presets, scenes, scene).items()}


def scene_overrides(path: Path | None = None) -> dict[str, dict[str, dict]]:
    """Scene name → preset → the knobs (and note) its ``[scene.<scene>.<preset>]`` table
    replaces."""
    return _preset_tables(path)[2]
