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


def iter_frames(path: Path) -> Iterator[Frame]:
    """Frames of a dump file, in file order. A truncated last frame (a run killed while
    writing) is dropped, not half-read."""
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as exc:
        raise EngineError(f"cannot read dump {path}: {exc.strerror}") from None
    i, n_lines = 0, len(lines)
    while i < n_lines:
        if lines[i].strip() != "ITEM: TIMESTEP":
            raise EngineError(f"{path}:{i + 1}: expected 'ITEM: TIMESTEP', got {lines[i]!r}; "
                              "is this a LAMMPS dump custom file?")
        try:
            step = int(lines[i + 1])
            n = int(lines[i + 3])
            box = np.array([[float(v) for v in lines[i + 5 + k].split()[:2]] for k in range(3)])
            header = lines[i + 8].split()
        except (IndexError, ValueError):
            return
        if header[:2] != ["ITEM:", "ATOMS"]:
            raise EngineError(f"{path}:{i + 9}: expected 'ITEM: ATOMS', got {lines[i + 8]!r}")
        names = header[2:]
        start, end = i + 9, i + 9 + n
        if end > n_lines:
            return
        if n:
            data = np.array(" ".join(lines[start:end]).split(), dtype=float)
            if data.size != n * len(names):
                return
            data = data.reshape(n, len(names))
        else:
            data = np.empty((0, len(names)))
        yield Frame(step, box, {name: data[:, k] for k, name in enumerate(names)})
        i = end


def read_frames(path: Path) -> list[Frame]:
    return list(iter_frames(path))
