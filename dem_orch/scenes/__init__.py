"""Scenes: a standard flow test as geometry, stages and metrics."""

from .slump import SlumpScene, load_scene

__all__ = ["SlumpScene", "load_scene"]
