"""Mixes, materials and the size distribution: loading ``cases/`` into validated objects."""

from __future__ import annotations

import csv
import math
import tomllib
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from .errors import InputError
from .paths import CASES


def _check(name: str, value: float, ok: bool, allowed: str) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and ok):
        raise InputError(f"{name} = {value!r} is out of range; allowed: {allowed}")


@dataclass(frozen=True)
class Material:
    """An intrinsic material. density kg/m³, shear_modulus Pa, poisson dimensionless."""

    name: str
    density: float
    shear_modulus: float
    poisson: float

    def __post_init__(self) -> None:
        p = f"material {self.name}"
        _check(f"{p}: density", self.density, self.density > 0, "> 0 kg/m³")
        _check(f"{p}: shear_modulus", self.shear_modulus, self.shear_modulus > 0, "> 0 Pa")
        # ν ≥ 0.5 makes E = 2G(1+ν) and the Hertz factors (1−ν²) meaningless for a solid.
        _check(f"{p}: poisson", self.poisson, 0 <= self.poisson < 0.5, "0 <= ν < 0.5")


@dataclass(frozen=True)
class SizeDistribution:
    """Sphere diameters (m) and their fractions by volume (sum 1)."""

    diameters: tuple[float, ...]
    volume_fractions: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.diameters) != len(self.volume_fractions) or not self.diameters:
            raise InputError("size distribution: diameters and volume_fractions must be "
                             "non-empty lists of equal length")
        for d in self.diameters:
            _check("size distribution: diameter", d, d > 0, "> 0 m")
        for f in self.volume_fractions:
            _check("size distribution: volume fraction", f, f >= 0, ">= 0")
        total = sum(self.volume_fractions)
        _check("size distribution: sum of volume fractions", total,
               abs(total - 1.0) < 1e-3, "1 ± 0.001")

    def scaled(self, factor: float) -> "SizeDistribution":
        """The same fractions with every diameter multiplied by ``factor`` (coarse graining)."""
        return SizeDistribution(tuple(d * factor for d in self.diameters), self.volume_fractions)

    @property
    def d_min(self) -> float:
        return min(self.diameters)

    @property
    def d_max(self) -> float:
        return max(self.diameters)

    @property
    def d_mean_volume(self) -> float:
        """Volume-weighted mean diameter, m."""
        return sum(d * f for d, f in zip(self.diameters, self.volume_fractions))


@dataclass(frozen=True)
class Mix:
    """One mix's measured contact parameters (Li et al. 2021); dimensionless except γ (J/m²).

    ``gamma`` is in the study's convention: F_pullout = 1.5·π·γ·R*.
    """

    name: str
    e_pw: float
    e_pp: float
    mu_r_pw: float
    mu_r_pp: float
    mu_s_pw: float
    mu_s_pp: float
    gamma: float

    def __post_init__(self) -> None:
        p = f"mix {self.name}"
        for f in ("e_pw", "e_pp"):
            v = getattr(self, f)
            # e = 0 has no finite damping ratio and e = 1 is undamped: both outside the model.
            _check(f"{p}: {f}", v, 0 < v < 1, "0 < e < 1")
        for f in ("mu_r_pw", "mu_r_pp", "mu_s_pw", "mu_s_pp"):
            v = getattr(self, f)
            _check(f"{p}: {f}", v, 0 <= v <= 10, "0 <= μ <= 10")
        _check(f"{p}: gamma", self.gamma, 0 <= self.gamma <= 100, "0 <= γ <= 100 J/m²")

    def replace(self, **changes: float) -> "Mix":
        data = asdict(self) | changes
        return Mix(**data)

    def as_dict(self) -> dict:
        return asdict(self)


_MIX_COLUMNS = {"e_pw": "e_pw", "e_pp": "e_pp", "mu_r_pw": "mu_r_pw", "mu_r_pp": "mu_r_pp",
                "mu_s_pw": "mu_s_pw", "mu_s_pp": "mu_s_pp", "gamma": "gamma_J_m2"}


def load_mixes(path: Path | None = None) -> dict[str, Mix]:
    """All mixes of a CSV file (default ``cases/mixes.csv``), keyed by name."""
    path = path or CASES / "mixes.csv"
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as exc:
        raise InputError(f"cannot read mix file {path}: {exc.strerror}") from None
    mixes = {}
    for n, row in enumerate(rows, start=2):
        name = (row.get("mix") or "").strip()
        if not name:
            raise InputError(f"{path}:{n}: a row without a mix name")
        values = {}
        for field_, column in _MIX_COLUMNS.items():
            raw = row.get(column)
            try:
                values[field_] = float(raw)
            except (TypeError, ValueError):
                raise InputError(f"{path}:{n}: mix {name}: column {column} = {raw!r} "
                                 "is not a number") from None
        mixes[name] = Mix(name=name, **values)
    return mixes


def load_mix(name: str, path: Path | None = None) -> Mix:
    """One mix by name; an unknown name lists the known ones."""
    mixes = load_mixes(path)
    if name not in mixes:
        raise InputError(f"unknown mix {name!r}; known mixes: {', '.join(mixes)}")
    return mixes[name]


def _read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path} is not valid TOML: {exc}") from None


def load_materials(path: Path | None = None) -> dict[str, Material]:
    data = _read_toml(path or CASES / "materials.toml")
    names = {f.name for f in fields(Material)} - {"name"}
    out = {}
    for key, props in data.items():
        missing = names - set(props)
        if missing:
            raise InputError(f"material {key}: missing {', '.join(sorted(missing))}")
        out[key] = Material(name=key, **{k: float(props[k]) for k in names})
    return out


def load_psd(path: Path | None = None) -> SizeDistribution:
    data = _read_toml(path or CASES / "psd.toml")
    try:
        return SizeDistribution(tuple(map(float, data["diameters"])),
                                tuple(map(float, data["volume_fractions"])))
    except KeyError as exc:
        raise InputError(f"size distribution: missing {exc.args[0]}") from None
