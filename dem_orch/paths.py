"""Where the project's data lives: the ``cases/``, ``templates/`` and ``meshes/`` trees, and
the user's cache."""

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASES = ROOT / "cases"
TEMPLATES = ROOT / "templates"
MESHES = ROOT / "meshes"


def user_cache() -> Path:
    """The package's directory in the user's cache (``$XDG_CACHE_HOME``, else ``~/.cache``),
    read at each call so that a changed environment is followed."""
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "dem_orch"
