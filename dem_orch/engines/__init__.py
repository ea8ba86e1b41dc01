"""Engines: the profile (which binary, which version, what it can do, on this machine) and
the template (how that engine expresses a scene and how its output is read)."""

from .profiles import EngineProfile, detect, find_engines

__all__ = ["EngineProfile", "detect", "find_engines"]
