"""Where the project's data lives: the ``cases/``, ``templates/`` and ``meshes/`` trees."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASES = ROOT / "cases"
TEMPLATES = ROOT / "templates"
MESHES = ROOT / "meshes"
