#!/bin/sh
# Installs what dem_orch needs on Debian: the engines (Debian packages, only where missing)
# and the package with its test extras. DEM_ORCH_PYPI_LAMMPS=1 also installs the PyPI
# LAMMPS build into .venv-lammps, where dem_orch finds it as a second LAMMPS build.
set -e
cd "$(dirname "$0")"
need=""
command -v lmp >/dev/null 2>&1 || need="$need lammps"
command -v liggghts >/dev/null 2>&1 || need="$need liggghts"
# The gmsh wheel links against these X and OpenGL libraries even without a screen.
for pkg in libglu1-mesa libgl1 libopengl0 libxcursor1 libxft2 libxinerama1 libxrender1 \
           libfontconfig1 libgomp1; do
    dpkg -s "$pkg" >/dev/null 2>&1 || need="$need $pkg"
done
if [ -n "$need" ]; then
    SUDO=""
    [ "$(id -u)" -ne 0 ] && SUDO=sudo
    $SUDO apt-get update -qq
    # Recommends would pull ParaView and Qt: not needed to run or read the VTK output.
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $need
fi
python3 -m pip install -q -e ".[test]"
if [ "${DEM_ORCH_PYPI_LAMMPS:-0}" = 1 ] && [ ! -x .venv-lammps/bin/lmp ]; then
    python3 -m venv .venv-lammps
    # Plain `lammps` lacks libmpi; the [mpi] extra brings it.
    .venv-lammps/bin/pip install -q "lammps[mpi]"
fi
