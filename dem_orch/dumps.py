"""Reading LAMMPS ``dump custom`` text files into per-frame arrays."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np
import pandas as pd

from .errors import EngineError


@dataclass(frozen=True)
class Frame:
    """One snapshot: engine ``step``, box bounds (3×2, m) and per-atom columns."""

    step: int
    box: np.ndarray
    columns: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def positions(self) -> np.ndarray:
        return np.column_stack([self.columns["x"], self.columns["y"], self.columns["z"]])

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.columns)

    def to_dump(self) -> str:
        """This frame as LAMMPS ``dump custom`` text (fixed boundaries, 7 digits)."""
        names = list(self.columns)
        head = [f"ITEM: TIMESTEP\n{self.step}\nITEM: NUMBER OF ATOMS\n{len(self)}\n"
                "ITEM: BOX BOUNDS ff ff ff\n"]
        head += [f"{lo:.7g} {hi:.7g}\n" for lo, hi in self.box]
        head.append("ITEM: ATOMS " + " ".join(names) + "\n")
        table = np.column_stack([self.columns[n] for n in names]) if names else np.empty((0, 0))
        body = "".join(" ".join(f"{v:.7g}" for v in row) + "\n" for row in table)
        return "".join(head) + body


_HEADER = "ITEM: TIMESTEP"
_ATOMS = "ITEM: ATOMS"
#: lines of a frame's header that carry numbers: the step, the atom count, three box rows
_NUMERIC_HEADER = 5


def iter_frames(path: Path) -> Iterator[Frame]:
    """Frames of a dump file, in file order. A truncated last frame (a run killed while
    writing) is dropped, not half-read.

    The whole file goes through pandas' C reader once, with the ``ITEM:`` lines skipped as
    comments; the frames are then slices of one array. No Python work per line, which is
    what makes line-by-line readers slow.
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096).decode(errors="replace")
            fh.seek(0, 2)
            size = fh.tell()
            fh.seek(max(0, size - 1))
            complete = fh.read(1) == b"\n"
    except OSError as exc:
        raise EngineError(f"cannot read dump {path}: {exc.strerror}") from None
    if not size:
        return
    if not head.startswith(_HEADER):
        raise EngineError(f"{path}: expected {_HEADER!r} on line 1, got "
                          f"{head.splitlines()[0]!r}; is this a LAMMPS dump custom file?")
    at = head.find(_ATOMS)
    if at < 0:
        return
    names = head[at:head.find("\n", at)].split()[2:]
    # One spare column: LIGGGHTS ends every row with a space. A single-space separator is
    # pandas' fastest path (a regex one is half as fast).
    width = max(len(names), 2) + 1
    try:
        table = pd.read_csv(path, sep=" ", header=None, comment="I", names=range(width),
                            dtype=float, engine="c").to_numpy()
    except (ValueError, pd.errors.ParserError) as exc:
        raise EngineError(f"{path}: not a readable dump ({exc})") from None
    pos, rows = 0, len(table)
    while pos + _NUMERIC_HEADER <= rows:
        step, n = table[pos, 0], table[pos + 1, 0]
        if not (np.isfinite(step) and np.isfinite(n)):
            return
        n = int(n)
        start, end = pos + _NUMERIC_HEADER, pos + _NUMERIC_HEADER + n
        # The last frame of a file cut mid-line is incomplete even if its rows are all there.
        if end > rows or (end == rows and not complete):
            return
        data = table[start:end, :len(names)]
        yield Frame(int(step), table[pos + 2:pos + 5, :2],
                    {name: data[:, k] for k, name in enumerate(names)})
        pos = end


def read_frames(path: Path) -> list[Frame]:
    return list(iter_frames(path))
