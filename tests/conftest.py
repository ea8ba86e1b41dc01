import shutil

import pytest


def pytest_collection_modifyitems(config, items):
    if shutil.which("lmp"):
        return
    skip = pytest.mark.skip(reason="no lmp on PATH: install with `apt-get install lammps`")
    for item in items:
        if "engine" in item.keywords:
            item.add_marker(skip)
