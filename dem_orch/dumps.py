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


def iter_frames(path: Path) -> Iterator[Frame]:
    """Frames of a dump file, in file order. A truncated last frame (a run killed while
    writing) is dropped, not half-read.

    Each frame's atom rows are converted by numpy in one call on a slice of the file's text:
    no per-line Python work, which is what makes plain line-by-line readers slow.
    """
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise EngineError(f"cannot read dump {path}: {exc.strerror}") from None
    pos, size = 0, len(text)
    while pos < size:
        if not text.startswith(_HEADER, pos):
            line = text[pos:text.find("\n", pos)]
            raise EngineError(f"{path}: expected {_HEADER!r} at byte {pos}, got {line!r}; "
                              "is this a LAMMPS dump custom file?")
        head_end = pos
        for _ in range(9):
            head_end = text.find("\n", head_end) + 1
            if head_end == 0:
                return
        head = text[pos:head_end].split("\n")
        try:
            step, n = int(head[1]), int(head[3])
            box = np.array([[float(v) for v in head[5 + k].split()[:2]] for k in range(3)])
        except (IndexError, ValueError):
            return
        if not head[8].startswith("ITEM: ATOMS"):
            raise EngineError(f"{path}: expected 'ITEM: ATOMS' after timestep {step}, got "
                              f"{head[8]!r}")
        names = head[8].split()[2:]
        end = text.find(_HEADER, head_end)
        end = size if end < 0 else end
        block = text[head_end:end]
        # A frame cut off mid-line (or mid-number) is incomplete: its last row has no newline.
        if n and not block.endswith("\n"):
            return
        data = np.fromstring(block, sep=" ") if n else np.empty(0)
        if data.size != n * len(names):
            return
        data = data.reshape(n, len(names))
        yield Frame(step, box, {name: data[:, k] for k, name in enumerate(names)})
        pos = end


def read_frames(path: Path) -> list[Frame]:
    return list(iter_frames(path))
