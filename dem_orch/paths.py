"""Where the project's data lives: the ``cases/`` and ``templates/`` trees."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASES = ROOT / "cases"
TEMPLATES = ROOT / "templates"
