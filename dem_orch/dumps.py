"""Reading LAMMPS and LIGGGHTS ``dump custom`` text files into per-frame arrays.

Every frame is read by its own ``ITEM: ATOMS`` header, and its ``ITEM: NUMBER OF ATOMS``
is checked against the atom lines that follow. A file the engine left cut off or damaged
raises :class:`~dem_orch.errors.DumpError` naming the frame: nothing is dropped, padded or
guessed. Gzip-compressed dumps (``dump custom/gz``, or gzip run on the file) are read as they
are.
"""

from __future__ import annotations

import csv
import io
import re
import zlib
from bisect import bisect_left
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Literal, overload

import numpy as np
import pandas as pd

from .errors import DumpError


@dataclass(frozen=True)
class Frame:
    """One snapshot: engine ``step``, box bounds (3×2, m), per-atom columns (SI units) and
    the simulated ``time`` (s) when the dump carries it (``dump_modify time yes``)."""

    step: int
    box: np.ndarray
    columns: dict[str, np.ndarray]
    time: float | None = None

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def positions(self) -> np.ndarray:
        return np.column_stack([self.columns["x"], self.columns["y"], self.columns["z"]])

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.columns)

    def unfolded(self, mirrors: tuple[str, ...]) -> "Frame":
        """The whole of which this frame is a sector: its grains and their images across the
        planes through the origin normal to each axis of ``mirrors`` ("x", "y"), each plane
        doubling the grains. A mirrored axis' position and velocity change sign; every
        other column is copied. Itself when there is no mirror."""
        columns, box = self.columns, self.box.copy()
        for axis in mirrors:
            image = {k: -v if k in (axis, f"v{axis}") else v for k, v in columns.items()}
            columns = {k: np.concatenate([v, image[k]]) for k, v in columns.items()}
            k = "xyz".index(axis)
            reach = float(np.abs(box[k]).max())
            box[k] = (-reach, reach)
        return Frame(self.step, box, columns, self.time) if mirrors else self

    def to_dump(self) -> str:
        """This frame as LAMMPS ``dump custom`` text (fixed boundaries, 7 digits; the time,
        when known, with every digit, as ``repr`` writes it)."""
        names = list(self.columns)
        head = [] if self.time is None else [f"ITEM: TIME\n{float(self.time)!r}\n"]
        head.append(f"ITEM: TIMESTEP\n{self.step}\nITEM: NUMBER OF ATOMS\n{len(self)}\n"
                    "ITEM: BOX BOUNDS ff ff ff\n")
        head += [f"{lo:.7g} {hi:.7g}\n" for lo, hi in self.box]
        head.append("ITEM: ATOMS" + "".join(" " + n for n in names) + "\n")
        table = np.column_stack([self.columns[n] for n in names]) if names else np.empty((0, 0))
        body = "".join(" ".join(f"{v:.7g}" for v in row) + "\n" for row in table)
        return "".join(head) + body


_ITEM = b"ITEM: "
_GZIP_MAGIC = b"\x1f\x8b"
#: the unit style every value of this package is in; a dump in another is refused
_UNITS = "si"
#: how engines spell a NaN (printf's ``%g``); ``inf`` is read by the parser itself
_NAN = ["nan", "-nan", "+nan", "NaN", "-NaN", "+NaN", "NAN", "-NAN", "+NAN"]
_INT = re.compile(r"[0-9]+\Z")
_FLOAT = re.compile(r"[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
                    r"|nan|inf|infinity)\Z", re.IGNORECASE)
# Strict: no default NA strings ("NA", "None", an empty field), no quoting, no comments, so a
# value is a number or the read fails; rows are never skipped.
_CSV = dict(header=None, index_col=False, dtype=float, engine="c", keep_default_na=False,
            skip_blank_lines=False, quoting=csv.QUOTE_NONE)
#: compressed bytes fed to zlib at a time, so what precedes a damaged spot is kept
_GZIP_CHUNK = 1 << 22


@dataclass
class _Layout:
    """Where one frame sits in the text: header values and the byte span of its atom lines."""

    index: int
    step: int
    time: float | None
    box: np.ndarray
    names: list[str]
    count: int
    start: int
    end: int
    line: int           # index of the first atom line in the file
    trailing: bool      # its first atom line ends in a space, as LIGGGHTS writes them


def _load(path: Path) -> tuple[bytes, tuple[str, bool] | None]:
    """The dump's text, decompressed when it is gzip, and what is wrong with the compressed
    stream (message, whether it is cut off), if anything."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise DumpError(f"cannot read dump {path}: {exc.strerror}", path) from None
    if not raw.startswith(_GZIP_MAGIC):
        return raw, None
    parts: list[bytes] = []
    rest = memoryview(raw)
    while rest:     # concatenated gzip members are one stream
        inflate, pos = zlib.decompressobj(wbits=31), 0
        while not inflate.eof and pos < len(rest):
            try:
                parts.append(inflate.decompress(rest[pos:pos + _GZIP_CHUNK]))
            except zlib.error as exc:
                return b"".join(parts), (f"damaged gzip data ({exc})", False)
            pos += _GZIP_CHUNK
        if not inflate.eof:
            parts.append(inflate.flush())
            return b"".join(parts), ("the gzip stream ends early", True)
        rest = memoryview(inflate.unused_data + rest[pos:])
        if rest and rest[:2] != _GZIP_MAGIC:
            return b"".join(parts), ("bytes after the end of the gzip stream", False)
    return b"".join(parts), None


class _Text:
    """A dump's text with the lines that start an item located once; atom lines are only
    counted (by numpy), never split in Python."""

    def __init__(self, data: bytes, path: Path, damage: tuple[str, bool] | None = None):
        self.data, self.path, self.damage = data, path, damage
        self.arr = np.frombuffer(data, np.uint8)
        # "I" is rare in numbers (only a spelled-out Inf), so looking for it is a memchr
        # through the atom lines.
        self.items, k = [], data.find(b"I")
        while k >= 0:
            if (k == 0 or data[k - 1] == 10) and data.startswith(_ITEM, k):
                self.items.append(k)
            k = data.find(b"I", k + 1)
        #: the last line has no newline: the file was cut in the middle of it
        self.partial = data[-1:] != b"\n"
        self.non_ascii = None if data.isascii() else re.search(rb"[\x80-\xff]", data).start()

    def newlines(self, start: int, end: int) -> int:
        return int(np.count_nonzero(self.arr[start:end] == 10))


class _Spans(io.RawIOBase):
    """Byte spans of one buffer read as one stream: the atom lines of many frames reach the
    parser without being copied together first."""

    def __init__(self, data: bytes, spans: list[tuple[int, int]]):
        self.view, self.spans, self.k = memoryview(data), spans, 0
        self.pos = spans[0][0] if spans else 0

    def readable(self) -> bool:
        return True

    def readinto(self, buffer) -> int:
        n, want = 0, len(buffer)
        while n < want and self.k < len(self.spans):
            end = self.spans[self.k][1]
            take = min(want - n, end - self.pos)
            buffer[n:n + take] = self.view[self.pos:self.pos + take]
            n, self.pos = n + take, self.pos + take
            if self.pos >= end:
                self.k += 1
                self.pos = self.spans[self.k][0] if self.k < len(self.spans) else end
        return n


class _Bad(Exception):
    """A damaged spot: what is wrong, the file's line index, whether the file ends there."""

    def __init__(self, what: str, line: int = 0, truncated: bool = False):
        super().__init__(what)
        self.what, self.line, self.truncated = what, line, truncated


def _error(text: _Text, bad: _Bad, index: int, step: int | None) -> DumpError:
    where = f"frame {index} ({'step unknown' if step is None else f'step {step}'})"
    truncated = bad.truncated
    cause = "the engine stopped while writing it (killed, or the disk full): rerun the case"
    if truncated and text.damage:
        # The text ends where the compressed stream does: that says why.
        cause, truncated = text.damage
    head = "dump cut off" if truncated else "corrupt dump"
    tail = f"; {cause}" if bad.truncated else ""
    msg = f"{text.path}: {head} in {where}, line {bad.line + 1}: {bad.what}{tail}"
    return DumpError(msg, text.path, index, step, truncated)


def _number(text: str, what: str, line: int, pattern: re.Pattern = _FLOAT) -> str:
    if not pattern.match(text):
        raise _Bad(f"{what} {text!r} is not a {'count' if pattern is _INT else 'number'}", line)
    return text


def _not_text(raw: bytes, line: int) -> _Bad:
    return _Bad(f"bytes that are not text ({raw[:40]!r})", line)


def _layouts(text: _Text) -> Iterator[_Layout]:
    """The frames' headers in file order, each checked against the atom lines that follow."""
    data, size = text.data, len(text.data)
    index, pos, line_no = 0, 0, 0     # frame, byte offset and index of the current line
    while pos < size:
        step: int | None = None

        def read(what: str, *items: str) -> str:
            """The next header line; ``items``, the header lines that may stand there."""
            nonlocal pos, line_no
            if pos >= size:
                raise _Bad(f"the file ends before {what}", line_no - 1, True)
            end = data.find(b"\n", pos)
            raw = data[pos:] if end < 0 else data[pos:end]
            pos, line_no = (size if end < 0 else end + 1), line_no + 1
            try:
                line = raw.decode("ascii").rstrip()
            except UnicodeDecodeError:
                raise _not_text(raw, line_no - 1) from None
            # A line the cut went through is a beginning of what belongs there; anything
            # else is not a dump.
            if end < 0 and (not items or any(item.startswith(line) or line.startswith(item)
                                             for item in items)):
                raise _Bad(f"the file ends inside {what}", line_no - 1, True)
            return line

        def expect(line: str, item: str) -> None:
            if line != item:
                hint = "; is this a LAMMPS dump custom file?" if line_no == 1 else ""
                raise _Bad(f"expected {item!r}, got {line[:60]!r}{hint}", line_no - 1)

        try:
            line = read("'ITEM: TIMESTEP'", "ITEM: UNITS", "ITEM: TIME", "ITEM: TIMESTEP")
            if line == "ITEM: UNITS":
                units = read("the unit style").strip()
                if units != _UNITS:
                    raise _Bad(f"units {units!r}; values here are read as SI ('units si')",
                               line_no - 1)
                line = read("'ITEM: TIMESTEP'", "ITEM: TIME", "ITEM: TIMESTEP")
            time = None
            if line == "ITEM: TIME":
                time = float(_number(read("the time").strip(), "time", line_no - 1))
                line = read("'ITEM: TIMESTEP'", "ITEM: TIMESTEP")
            expect(line, "ITEM: TIMESTEP")
            step = int(_number(read("the timestep").strip(), "timestep", line_no - 1, _INT))
            atoms = "ITEM: NUMBER OF ATOMS"
            expect(read(repr(atoms), atoms), atoms)
            count = int(_number(read("the atom count").strip(), "atom count", line_no - 1,
                                _INT))
            line = read("'ITEM: BOX BOUNDS'", "ITEM: BOX BOUNDS")
            if line.split()[:3] != ["ITEM:", "BOX", "BOUNDS"]:
                expect(line, "ITEM: BOX BOUNDS")
            if "xy" in line.split()[3:]:
                raise _Bad("a triclinic box; only orthogonal boxes are read", line_no - 1)
            box = []
            for axis in "xyz":
                values = read(f"the {axis} bounds").split()
                if len(values) != 2:
                    raise _Bad(f"{len(values)} values for the {axis} bounds, not 2",
                               line_no - 1)
                box.append([float(_number(v, f"{axis} bound", line_no - 1)) for v in values])
            line = read("'ITEM: ATOMS'", "ITEM: ATOMS")
            names = line.split()[2:]
            if line.split()[:2] != ["ITEM:", "ATOMS"]:
                expect(line, "ITEM: ATOMS")
            dup = sorted({c for c in names if names.count(c) > 1})
            if dup:
                raise _Bad(f"column {dup[0]!r} named twice in {line!r}", line_no - 1)
            if count and not names:
                raise _Bad(f"{count} atoms and no column names", line_no - 1)
            # The atom lines run to the next line that starts an item, or to the end.
            start = pos
            k = bisect_left(text.items, start)
            end = text.items[k] if k < len(text.items) else size
            if text.non_ascii is not None and start <= text.non_ascii < end:
                at = data.rfind(b"\n", 0, text.non_ascii) + 1
                stop = data.find(b"\n", at)
                raise _not_text(data[at:size if stop < 0 else stop],
                                line_no + text.newlines(start, at))
            lines = text.newlines(start, end)
            if end == size and text.partial:
                tail = data[data.rfind(b"\n") + 1:]
                if lines == count and _ITEM.startswith(tail):
                    end -= len(tail)    # the cut is in the next frame's first line
                elif lines < count:
                    raise _Bad(f"the file ends inside atom line {lines + 1} of {count}",
                               line_no + lines, True)
                else:
                    raise _Bad(f"'ITEM: NUMBER OF ATOMS' says {count}, {lines + 1} atom "
                               "lines follow", line_no + count)
            elif lines < count and end == size:
                raise _Bad(f"the file ends after {lines} of {count} atom lines",
                           line_no + lines - 1, True)
            if lines != count:
                raise _Bad(f"'ITEM: NUMBER OF ATOMS' says {count}, {lines} atom lines follow",
                           line_no + min(lines, count))
        except _Bad as bad:
            raise _error(text, bad, index, step) from None
        yield _Layout(index, step, time, np.array(box), names, count, start, end, line_no,
                      count > 0 and data[data.find(b"\n", start) - 1] == 32)
        index, pos, line_no = index + 1, end, line_no + count


def _parse(text: _Text, batch: list[_Layout], width: int, trailing: bool) -> np.ndarray | None:
    """The ``width`` numbers of every atom line of the frames ``batch``, or None when a line
    does not hold exactly that many. A single space is pandas' fastest separator; it serves
    LAMMPS' lines and LIGGGHTS' (which end in a space, read as one empty extra field);
    other spacing takes the whitespace separator."""
    tries = [(" ", width + 1, True)] if trailing else [(" ", width, False)]
    tries.append((r"\s+", width, False))
    for sep, fields, spare in tries:
        na = {k: _NAN for k in range(width)} | ({width: [""]} if spare else {})
        try:
            lines = _Spans(text.data, [(lay.start, lay.end) for lay in batch])
            table = pd.read_csv(lines, sep=sep, na_values=na, **_CSV).to_numpy()
        except (ValueError, pd.errors.ParserError):
            continue
        if table.shape[1] != fields or (spare and not np.isnan(table[:, width]).all()):
            continue
        return table[:, :width]
    return None


def _diagnose(text: _Text, lay: _Layout) -> _Bad:
    """The first atom line of a frame the parser refused, and why."""
    width = len(lay.names)
    for j, raw in enumerate(text.data[lay.start:lay.end].split(b"\n")[:lay.count]):
        values = raw.split()
        if len(values) != width:
            return _Bad(f"{len(values)} values, the 'ITEM: ATOMS' header names {width} columns",
                        lay.line + j)
        for v in values:
            token = v.decode("ascii", "replace")
            if not _FLOAT.match(token) or (token.lower().lstrip("+-") == "nan"
                                           and token not in _NAN):
                return _Bad(f"{token[:40]!r} is not a number", lay.line + j)
    return _Bad("atom lines that are not numbers", lay.line)


def _frame(lay: _Layout, table: np.ndarray) -> Frame:
    return Frame(lay.step, lay.box, {c: table[:, k] for k, c in enumerate(lay.names)}, lay.time)


def _frames(text: _Text, batch: list[_Layout]) -> Iterator[Frame]:
    """The frames of consecutive layouts with the same column count and line ends, parsed
    with one pass of pandas' C reader; frame by frame only to find a damaged one."""
    width, trailing = len(batch[0].names), batch[0].trailing
    table = _parse(text, batch, width, trailing)
    if table is not None and len(table) == sum(lay.count for lay in batch):
        row = 0
        for lay in batch:
            yield _frame(lay, table[row:row + lay.count])
            row += lay.count
        return
    for lay in batch:
        table = _parse(text, [lay], width, trailing)
        if table is None or len(table) != lay.count:
            raise _error(text, _diagnose(text, lay), lay.index, lay.step)
        yield _frame(lay, table)


def iter_frames(path: Path) -> Iterator[Frame]:
    """Frames of a dump file (plain text or gzip), in file order.

    Raises :class:`DumpError` at the first frame that is cut off (the file ends inside it)
    or damaged (a count that disagrees with its atom lines, a value that is not a number,
    a column named twice, bytes that are not text), after yielding the frames before it. An
    empty file is an error too: an engine writes its first frame when the run starts.

    The atom lines of all frames go through pandas' C reader in one pass (one per change
    of the column count); the checks are a count of newlines per frame and the header
    lines, no Python work per atom line.
    """
    path = Path(path)
    data, damage = _load(path)
    if not data:
        what, truncated = damage or ("the file is empty", True)
        raise DumpError(f"{path}: no frames: {what}", path, 0, None, truncated)
    text = _Text(data, path, damage)
    layouts: list[_Layout] = []
    pending = None
    try:
        for lay in _layouts(text):
            layouts.append(lay)
    except DumpError as exc:
        pending = exc
    batch: list[_Layout] = []
    for lay in layouts:
        if not lay.count:
            yield from (_frames(text, batch) if batch else ())
            batch = []
            yield Frame(lay.step, lay.box, {c: np.empty(0) for c in lay.names}, lay.time)
            continue
        if batch and (len(lay.names), lay.trailing) != (len(batch[0].names),
                                                        batch[0].trailing):
            yield from _frames(text, batch)
            batch = []
        batch.append(lay)
    if batch:
        yield from _frames(text, batch)
    if pending is not None:
        raise pending
    if damage:
        # Every frame in the text is whole, yet the compressed stream says there is more.
        what, truncated = damage
        head = "dump cut off" if truncated else "corrupt dump"
        raise DumpError(f"{path}: {head} in frame {len(layouts)} (step unknown), after the "
                        f"end of frame {len(layouts) - 1} (step {layouts[-1].step}): {what}",
                        path, len(layouts), None, truncated)


@overload
def read_frames(path: Path, *, partial_ok: Literal[False] = False) -> list[Frame]: ...
@overload
def read_frames(path: Path, *, partial_ok: Literal[True]) -> tuple[list[Frame],
                                                                   DumpError | None]: ...


def read_frames(path: Path, *, partial_ok: bool = False):
    """All frames of a dump file; see :func:`iter_frames` for what raises :class:`DumpError`.

    With ``partial_ok`` nothing in the file's content raises: the result is the complete
    frames before the first damaged one and that error (``None`` for an intact file), for
    callers that keep what a stopped run wrote. A file that cannot be opened still raises.
    """
    frames: list[Frame] = []
    try:
        frames.extend(iter_frames(path))
    except DumpError as exc:
        if not partial_ok or exc.frame is None:
            raise
        return frames, exc
    return (frames, None) if partial_ok else frames
