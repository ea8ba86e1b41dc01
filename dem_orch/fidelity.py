"""Fidelity: the knobs that trade accuracy for speed, and the named presets of cases/."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from .errors import InputError
from .mixes import _read_toml
from .paths import CASES

#: Wall element size, m. By the chord bound h²/(24 r²) it keeps the faceted area within 1 % on
#: any wall of radius 20 mm or more: the 30 mm top of the half-size test cone and up.
DEFAULT_MESH_SIZE = 0.01


@dataclass(frozen=True)
class Fidelity:
    """How finely a scene is modelled.

    size_scale     every particle diameter × this (coarse graining; count falls as 1/s³)
    shear_modulus  model shear modulus of the particles, Pa (stiffness reduction; T_R ∝ 1/√G)
    dt_fraction    timestep as a fraction of the Rayleigh time of the smallest sphere
    dump_interval  simulated seconds between frames written for the metrics
    mesh_size      element size of the wall meshes, m (see dem_orch.meshes for its relation
                   to the area error of a curved wall)
    """

    name: str
    size_scale: float
    shear_modulus: float
    dt_fraction: float
    dump_interval: float
    mesh_size: float = DEFAULT_MESH_SIZE

    def __post_init__(self) -> None:
        def check(field_: str, ok: bool, allowed: str) -> None:
            value = getattr(self, field_)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and ok):
                raise InputError(f"fidelity {self.name}: {field_} = {value!r} is out of range;"
                                 f" allowed: {allowed}")
        # Coarser than ×4 puts fewer than three of the largest grains across the cone's top.
        check("size_scale", 0.25 <= self.size_scale <= 4, "0.25 <= size_scale <= 4")
        check("shear_modulus", 1e5 <= self.shear_modulus <= 1e11, "1e5 <= G <= 1e11 Pa")
        # Beyond one Rayleigh time the explicit integration of a Hertz contact diverges.
        check("dt_fraction", 0 < self.dt_fraction <= 1.0, "0 < dt_fraction <= 1")
        check("dump_interval", 1e-4 <= self.dump_interval <= 1.0, "1e-4 <= dump_interval <= 1 s")
        check("mesh_size", self.mesh_size > 0, "mesh_size > 0 m")

    def replace(self, **changes) -> "Fidelity":
        return Fidelity(**(asdict(self) | changes))

    def as_dict(self) -> dict:
        return asdict(self)


def load_presets() -> dict[str, Fidelity]:
    data = _read_toml(CASES / "fidelity.toml")
    names = {f.name for f in fields(Fidelity)} - {"name"}
    out = {}
    for key, values in data.get("preset", {}).items():
        unknown = set(values) - names - {"note"}
        missing = names - set(values)
        if unknown or missing:
            raise InputError(f"fidelity preset {key}: unknown {sorted(unknown)} "
                             f"missing {sorted(missing)}")
        out[key] = Fidelity(name=key, **{k: float(values[k]) for k in names})
    return out


def load_preset(name: str) -> Fidelity:
    presets = load_presets()
    if name not in presets:
        raise InputError(f"unknown fidelity preset {name!r}; presets: {', '.join(presets)}")
    return presets[name]


def preset_notes() -> dict[str, str]:
    data = _read_toml(CASES / "fidelity.toml")
    return {k: v.get("note", "") for k, v in data.get("preset", {}).items()}
