#!/bin/sh
# Installs what dem_orch needs on Debian: the engines (Debian packages, only where missing)
# and the package with its test extras, into the active virtual or conda environment, or else
# into .venv here (Debian's python3 refuses installs outside an environment, PEP 668).
# ./dev runs a command in the environment this picks. DEM_ORCH_PYPI_LAMMPS=1 also installs
# the PyPI LAMMPS build into .venv-lammps, where dem_orch finds it as a second LAMMPS build.
set -e
cd "$(dirname "$0")"
# The same choice as ./dev makes, so that its commands find what was installed here.
if [ -n "$VIRTUAL_ENV" ]; then
    env_dir=$VIRTUAL_ENV
elif [ -n "$CONDA_PREFIX" ]; then
    env_dir=$CONDA_PREFIX
else
    env_dir=.venv
fi
need=""
command -v lmp >/dev/null 2>&1 || need="$need lammps"
command -v liggghts >/dev/null 2>&1 || need="$need liggghts"
# The gmsh wheel links against these X and OpenGL libraries even without a screen.
for pkg in libglu1-mesa libgl1 libopengl0 libxcursor1 libxft2 libxinerama1 libxrender1 \
           libfontconfig1 libgomp1; do
    dpkg -s "$pkg" >/dev/null 2>&1 || need="$need $pkg"
done
# Debian ships venv's pip bootstrap (ensurepip) separately, in python3-venv; it also brings
# python3 itself where that is missing.
if { [ "$env_dir" = .venv ] || [ "${DEM_ORCH_PYPI_LAMMPS:-0}" = 1 ]; } &&
   ! python3 -c 'import ensurepip, venv' >/dev/null 2>&1; then
    need="$need python3-venv"
fi
if [ -n "$need" ]; then
    SUDO=""
    [ "$(id -u)" -ne 0 ] && SUDO=sudo
    # dpkg needs ldconfig and start-stop-daemon from the sbin directories, which a user's
    # PATH may lack.
    apt_path=$PATH:/usr/local/sbin:/usr/sbin:/sbin
    $SUDO env PATH="$apt_path" apt-get update -qq
    # Recommends would pull ParaView and Qt: not needed to run or read the VTK output.
    $SUDO env PATH="$apt_path" DEBIAN_FRONTEND=noninteractive \
        apt-get install -y -qq --no-install-recommends $need
fi
if [ "$env_dir" = .venv ]; then
    # A .venv left without pip (made before python3-venv was there) or whose Python is gone
    # is made again.
    if ! .venv/bin/python -m pip --version >/dev/null 2>&1; then
        python3 -m venv --clear .venv
        # git then ignores the environment without a rule in the checkout's .gitignore.
        echo '*' > .venv/.gitignore
    fi
fi
lammps_pid=""
if [ "${DEM_ORCH_PYPI_LAMMPS:-0}" = 1 ] && [ ! -x .venv-lammps/bin/lmp ]; then
    # Alongside the package's install: each pip unpacks one file at a time, on one core.
    # Plain `lammps` lacks libmpi; the [mpi] extra brings it.
    ( python3 -m venv .venv-lammps && .venv-lammps/bin/pip install -q "lammps[mpi]" ) &
    lammps_pid=$!
fi
"$env_dir/bin/python" -m pip install -q -e ".[test]"
if [ -n "$lammps_pid" ]; then
    wait "$lammps_pid"
fi
