"""Dump parsing throughput: dem_orch.dumps.read_frames against numpy.loadtxt on the same
file, measured in one run on this machine. Prints MB/s of each and their ratio.

    python benchmarks/parse_dumps.py [DUMP]      (default: a synthetic 2,500-grain dump)
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dem_orch.dumps import Frame, read_frames

GRAINS, FRAMES, REPEATS = 2500, 60, 3


def synthetic(path: Path) -> None:
    rng = np.random.default_rng(0)
    box = np.array([[-0.5, 0.5], [-0.5, 0.5], [-0.01, 0.7]])
    with open(path, "w") as fh:
        for k in range(FRAMES):
            cols = {"x": rng.uniform(-0.3, 0.3, GRAINS), "y": rng.uniform(-0.3, 0.3, GRAINS),
                    "z": rng.uniform(0, 0.3, GRAINS), "radius": rng.uniform(3e-3, 1e-2, GRAINS),
                    "vz": rng.normal(0, 0.1, GRAINS)}
            fh.write(Frame(1000 * k, box, cols).to_dump())


def loadtxt_frames(path: Path) -> int:
    """The straightforward way: split on the header lines, loadtxt each block."""
    lines = path.read_text().splitlines()
    i, n_frames = 0, 0
    while i < len(lines):
        n = int(lines[i + 3])
        np.loadtxt(lines[i + 9:i + 9 + n], ndmin=2)
        i += 9 + n
        n_frames += 1
    return n_frames


def best_of(fn, path: Path) -> float:
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        fn(path)
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tmp) / "frames.dump"
        if len(sys.argv) == 1:
            synthetic(path)
        mb = path.stat().st_size / 1e6
        assert len(read_frames(path)) == loadtxt_frames(path)
        ours = best_of(read_frames, path)
        theirs = best_of(loadtxt_frames, path)
        print(f"file {mb:.1f} MB; dem_orch {mb / ours:.1f} MB/s; numpy.loadtxt "
              f"{mb / theirs:.1f} MB/s; ratio {theirs / ours:.2f}x (best of {REPEATS})")


if __name__ == "__main__":
    main()
