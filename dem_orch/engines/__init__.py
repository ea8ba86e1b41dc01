"""Engines: the profile (which binary, which version, what it can do, on this machine) and
the template (how that engine expresses a scene and how its output is read)."""

from .profiles import EngineProfile, detect, find_engines

__all__ = ["EngineProfile", "detect", "find_engines", "template"]


def template(engine: str):
    """The template module of ``engine`` ("lammps" or "liggghts"). Imported on demand: the
    templates import the scene and packing modules, which must not load with the profiles."""
    from . import lammps, liggghts
    return {"lammps": lammps, "liggghts": liggghts}[engine]
