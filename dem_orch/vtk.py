"""Pictures of a run: a VTK time series for ParaView (grains and moving walls) and a PNG of
the final heap.

The series is one ``.vtu`` per frame for the grains, one per frame per wall, and a ``.pvd``
index that gives each file its simulated time (s). Lengths are metres throughout.
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Callable, Mapping

import meshio
import numpy as np

from .dumps import Frame
from .errors import InputError

#: Per-grain columns every frame must carry; written as point data with any other columns.
REQUIRED_COLUMNS = ("x", "y", "z", "radius", "vz")
#: Zero-padded width of the frame number in file names, so they sort in time order.
INDEX_WIDTH = 5
#: Image resolution, dots per inch: a 10-inch-wide figure is then 1200 px across.
PNG_DPI = 120
PNG_SIZE = (10.0, 4.5)  # inches, at most: top view and side view side by side
#: Height of a view inside the figure, and the width the axis labels, titles and colour bar
#: take beside the views, inches: a tall scene (a U-box) gets a narrower figure, not white space.
VIEW_HEIGHT, FRAME_WIDTH = 3.6, 2.3
#: Margin around the grains in the snapshot, as a fraction of their largest extent.
VIEW_MARGIN = 0.05

#: how the snapshot draws a wall shape of each kind: (top axes, side axes, shape) → None
DRAWN: dict[str, Callable] = {}

WallOffsets = Callable[[str, float], float] | Mapping[str, float | Callable[[float], float]]


def motion_offset(motion, start: float) -> Callable[[float], float]:
    """A moving wall's height above its starting position (m) at time t (s) of the series:
    ``motion`` (``scenes.base.Motion``) begins at ``start`` s."""
    def offset(t: float) -> float:
        return motion.offset(t - start)[2]
    return offset


def _offset(wall_offsets: WallOffsets | None, name: str, t: float) -> float:
    """A wall's z offset (m) at time t (s). Walls missing from a mapping stay put."""
    if wall_offsets is None:
        return 0.0
    if callable(wall_offsets):
        value = wall_offsets(name, t)
    else:
        value = wall_offsets.get(name, 0.0)
        value = value(t) if callable(value) else value
    if not (isinstance(value, (int, float)) and math.isfinite(value)):
        raise InputError(f"wall offset of {name} at t = {t:g} s is {value!r}; "
                         "allowed: a finite number of metres")
    return float(value)


def _particles(frame: Frame) -> meshio.Mesh:
    missing = [c for c in REQUIRED_COLUMNS if c not in frame.columns]
    if missing:
        raise InputError(f"frame at step {frame.step} lacks columns {missing}; the dump must "
                         f"carry {' '.join(REQUIRED_COLUMNS)}")
    n = len(frame)
    data = {k: np.asarray(v, dtype=float) for k, v in frame.columns.items()
            if k not in ("x", "y", "z")}
    return meshio.Mesh(frame.positions, [("vertex", np.arange(n).reshape(-1, 1))],
                       point_data=data)


def _read_wall(name: str, path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        with warnings.catch_warnings():
            # meshio first probes every STL as binary; on ASCII text that overflows harmlessly.
            warnings.simplefilter("ignore", RuntimeWarning)
            mesh = meshio.read(path, file_format="stl")
    except (OSError, meshio.ReadError, ValueError) as exc:
        raise InputError(f"wall {name}: cannot read mesh {path}: {exc}") from None
    return np.asarray(mesh.points, dtype=float), mesh.get_cells_type("triangle")


def _check_times(frames: list[tuple[float, Frame]]) -> None:
    if not frames:
        raise InputError("write_series: no frames to write")
    times = [t for t, _ in frames]
    if not all(math.isfinite(t) for t in times):
        raise InputError("write_series: frame times must be finite numbers of seconds")
    # ParaView keys a collection by time: two frames at one time would hide one of them.
    if any(b <= a for a, b in zip(times, times[1:])):
        raise InputError("write_series: frame times must increase strictly")


def write_pvd(entries: list[tuple[float, int, str, str]], path: Path) -> Path:
    """A ParaView collection index: one ``DataSet`` per (time s, part, name, file), file
    names relative to the index."""
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    collection = ET.SubElement(root, "Collection")
    for time, part, name, file in entries:
        ET.SubElement(collection, "DataSet", timestep=repr(float(time)), group="",
                      part=str(part), name=name, file=file)
    ET.indent(root)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path


def write_empty_vtu(path: Path) -> Path:
    """An unstructured grid of no points and no cells: a part with nothing to show at this
    time (meshio writes no readable empty piece)."""
    root = ET.Element("VTKFile", type="UnstructuredGrid", version="0.1",
                      byte_order="LittleEndian")
    piece = ET.SubElement(ET.SubElement(root, "UnstructuredGrid"), "Piece",
                          NumberOfPoints="0", NumberOfCells="0")
    ET.SubElement(ET.SubElement(piece, "Points"), "DataArray", type="Float64",
                  NumberOfComponents="3", format="ascii")
    cells = ET.SubElement(piece, "Cells")
    for name in ("connectivity", "offsets"):
        ET.SubElement(cells, "DataArray", type="Int64", Name=name, format="ascii")
    ET.SubElement(cells, "DataArray", type="UInt8", Name="types", format="ascii")
    ET.indent(root)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path


def write_series(frames: list[tuple[float, Frame]], meshes: dict[str, Path] | None,
                 directory: Path, wall_offsets: WallOffsets | None = None,
                 until: Mapping[str, float] | None = None) -> Path:
    """Write a VTK time series and return its ``series.pvd`` index.

    ``frames`` are (time s, frame) pairs in time order; each frame becomes
    ``particles_NNNNN.vtu`` (VTK_VERTEX cells, point data radius and vz, m and m/s, and any
    other dump column). Each wall of ``meshes`` (name → STL, m) becomes ``<name>_NNNNN.vtu``
    per frame, moved up by its z offset at that time (m): ``wall_offsets`` is a callable
    (name, t) → dz or a mapping name → dz or name → callable(t) → dz; walls it omits stay put
    (see :func:`motion_offset`). A wall named in ``until`` is there up to that time (s)
    and an empty mesh after it (a gate removed at t = 0 shows in the first frame only), so
    the part keeps a dataset at every time. Files of an earlier, longer series in the same
    directory are left alone but are not listed in the index.
    """
    _check_times(frames)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    walls = {name: _read_wall(name, Path(p)) for name, p in (meshes or {}).items()}
    entries = []
    for i, (t, frame) in enumerate(frames):
        file = f"particles_{i:0{INDEX_WIDTH}d}.vtu"
        meshio.write(directory / file, _particles(frame))
        entries.append((t, 0, "particles", file))
        for part, (name, (points, triangles)) in enumerate(walls.items(), start=1):
            file = f"{name}_{i:0{INDEX_WIDTH}d}.vtu"
            if until and name in until and t > until[name]:
                write_empty_vtu(directory / file)
            else:
                moved = points + np.array([0.0, 0.0, _offset(wall_offsets, name, t)])
                meshio.write(directory / file, meshio.Mesh(moved, [("triangle", triangles)]))
            entries.append((t, part, name, file))
    return write_pvd(entries, directory / "series.pvd")


# --- snapshot ---

def _view_limits(frame: Frame, extent: float | None) -> tuple[float, float]:
    """Half-width of the view about the axis and height of the side view, m."""
    r = frame["radius"]
    reach = np.hypot(frame["x"], frame["y"]) + r
    half = extent if extent is not None else float(reach.max()) * (1 + VIEW_MARGIN)
    top = float((frame["z"] + r).max()) * (1 + VIEW_MARGIN)
    return half, top


def _draw_grains(ax, u: np.ndarray, v: np.ndarray, radius: np.ndarray, colour: np.ndarray,
                 norm) -> object:
    """Grains as circles of their true size (m) in data units, coloured by ``colour``."""
    from matplotlib.collections import EllipseCollection
    circles = EllipseCollection(2 * radius, 2 * radius, np.zeros_like(radius), units="xy",
                                offsets=np.column_stack([u, v]), offset_transform=ax.transData,
                                cmap="viridis", norm=norm, linewidths=0)
    circles.set_array(colour)
    ax.add_collection(circles)
    return circles


#: line style of a wall that stood until t = 0 and was removed then (a gate)
REMOVED_STYLE = {"ls": "--", "ec": "tab:red", "lw": 1.0}


def _draw_bars(top_ax, side_ax, bars, removed: bool = False) -> None:
    """Round bars as grey discs from above and as their outlines from the side."""
    from matplotlib.patches import Circle, Rectangle
    for x, y in bars.centres:
        top_ax.add_patch(Circle((x, y), bars.radius, fc="0.55", ec="k", lw=0.6, zorder=3))
        side_ax.add_patch(Rectangle((x - bars.radius, bars.z0), 2 * bars.radius,
                                    bars.z1 - bars.z0, fill=False, ec="0.35", lw=0.6,
                                    zorder=3))


def _draw_vfunnel(top_ax, side_ax, funnel, removed: bool = False) -> None:
    """The funnel's inner outline: its x–z profile from the side (the depth runs along the
    line of sight) and its top opening from above."""
    from matplotlib.patches import Polygon, Rectangle
    wo, wt = funnel.outlet_width / 2, funnel.top_width / 2
    zo = funnel.z0 + funnel.outlet_height
    profile = [(-wt, funnel.z1), (-wo, zo), (-wo, funnel.z0), (wo, funnel.z0), (wo, zo),
               (wt, funnel.z1)]
    side_ax.add_patch(Polygon(profile, closed=False, fill=False, ec="0.25", lw=1.0,
                              zorder=3))
    top_ax.add_patch(Rectangle((-wt, -funnel.depth / 2), 2 * wt, funnel.depth, fill=False,
                               ec="0.25", lw=1.0, zorder=3))
    top_ax.add_patch(Rectangle((-wo, -funnel.depth / 2), 2 * wo, funnel.depth, fill=False,
                               ec="0.25", lw=0.6, ls=":", zorder=3))


def _draw_gate(top_ax, side_ax, gate, removed: bool = False) -> None:
    """The gate's plate: its upper face from the side, its outline from above; dashed red
    when it was removed at t = 0."""
    from matplotlib.patches import Rectangle
    style = REMOVED_STYLE if removed else {"ec": "0.25", "lw": 1.0}
    w, d = gate.width / 2, gate.depth / 2
    side_ax.add_patch(Rectangle((-w, gate.z - gate.thickness), 2 * w, gate.thickness,
                                fill=False, zorder=3, **style))
    top_ax.add_patch(Rectangle((-w, -d), 2 * w, 2 * d, fill=False, zorder=3, **style))
    if removed:
        side_ax.annotate("gate, removed at t = 0", (w, gate.z - gate.thickness / 2),
                         xytext=(4, 0), textcoords="offset points", va="center",
                         fontsize=7, color=REMOVED_STYLE["ec"])


def _draw_ubox(top_ax, side_ax, box, removed: bool = False) -> None:
    """The U-box's inner outline (floor, outer walls, the partition above its opening) from
    the side and from above."""
    from matplotlib.patches import Polygon, Rectangle
    xo, d, h = box.half_width, box.depth / 2, box.partition / 2
    zp = box.z0 + box.opening
    side_ax.add_patch(Polygon([(-xo, box.z1), (-xo, box.z0), (xo, box.z0), (xo, box.z1)],
                              closed=False, fill=False, ec="0.25", lw=1.0, zorder=3))
    side_ax.add_patch(Rectangle((-h, zp), 2 * h, box.z1 - zp, fc="0.75", ec="0.25", lw=0.8,
                                zorder=3))
    top_ax.add_patch(Rectangle((-xo, -d), 2 * xo, 2 * d, fill=False, ec="0.25", lw=1.0,
                               zorder=3))
    top_ax.add_patch(Rectangle((-h, -d), 2 * h, 2 * d, fill=False, ec="0.25", lw=0.6, ls=":",
                               zorder=3))


def _draw_panel(top_ax, side_ax, panel, removed: bool = False) -> None:
    """A plate (the U-box's gate) where it stands in the frame drawn, from the side and from
    above."""
    from matplotlib.patches import Rectangle
    style = REMOVED_STYLE if removed else {"ec": "tab:red", "lw": 1.0}
    (x0, y0, z0), (x1, y1, z1) = panel.lo, panel.hi
    side_ax.add_patch(Rectangle((x0, z0), x1 - x0, z1 - z0, fill=False, zorder=4, **style))
    top_ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, zorder=4, **style))


DRAWN["bars"] = _draw_bars
DRAWN["ubox"] = _draw_ubox
DRAWN["panel"] = _draw_panel
DRAWN["vfunnel"] = _draw_vfunnel
DRAWN["gate"] = _draw_gate


def snapshot_png(frame: Frame, path: Path, *, title: str | None = None,
                 extent: float | None = None, dpi: int = PNG_DPI, walls=(),
                 removed=()) -> Path:
    """A PNG of one frame, normally the heap at rest: top view (x, y) and side view (x, z),
    grains drawn to scale and coloured by height z (m). ``extent`` is the half-width of the
    view about the axis (m), by default that of the grains and the drawn walls; ``walls``
    are the shapes standing in the scene, drawn over the grains where they stand in the
    grains' way (the plate and the lifted cone are not drawn); ``removed`` the shapes that
    stood until t = 0 (a gate), drawn dashed where they were."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    if extent is not None and not (math.isfinite(extent) and extent > 0):
        raise InputError(f"snapshot extent = {extent!r} is out of range; allowed: > 0 m")
    missing = [c for c in ("x", "y", "z", "radius") if c not in frame.columns]
    if missing or not len(frame):
        raise InputError(f"snapshot of step {frame.step}: "
                         + (f"columns {missing} missing" if missing else "no grains"))
    drawn = [(w, False) for w in walls if w.kind in DRAWN]
    drawn += [(w, True) for w in removed if w.kind in DRAWN]
    half, top = _view_limits(frame, extent)
    top = max([top, *((1 + VIEW_MARGIN) * w.z1 for w, _ in drawn)])
    if extent is None:
        half = max([half, *((1 + VIEW_MARGIN) * max(abs(c) for c in w.bbox[0][:2] +
                                                     w.bbox[1][:2]) for w, _ in drawn)])
    x, y, z, r = frame["x"], frame["y"], frame["z"], frame["radius"]
    norm = Normalize(float(z.min()), float(z.max()) if z.max() > z.min() else float(z.min()) + 1)
    # A bare Figure on the Agg canvas: no pyplot state, no display needed.
    # The side view's width over its height, as drawn to scale; the top view is square.
    side = min(2 * half / top, 1.4)
    width = min(PNG_SIZE[0], VIEW_HEIGHT * (1 + side) + FRAME_WIDTH)
    fig = Figure(figsize=(width, PNG_SIZE[1]), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    top_ax, side_ax = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, side]})
    side_ax.xaxis.set_major_locator(MaxNLocator(3 if side < 0.5 else 6))
    # Highest grains drawn last in the top view, so the heap's crown shows.
    up = np.argsort(z)
    _draw_grains(top_ax, x[up], y[up], r[up], z[up], norm)
    top_ax.set(xlim=(-half, half), ylim=(-half, half), xlabel="x (m)", ylabel="y (m)",
               title="top view", aspect="equal")
    # The side view looks along +y: grains of lowest y are nearest and drawn last, on top.
    order = np.argsort(-y)
    circles = _draw_grains(side_ax, x[order], z[order], r[order], z[order], norm)
    side_ax.set(xlim=(-half, half), ylim=(0, top), xlabel="x (m)", ylabel="z (m)",
                title="side view", aspect="equal")
    for w, gone in drawn:
        DRAWN[w.kind](top_ax, side_ax, w, removed=gone)
    fig.colorbar(circles, ax=side_ax, label="z (m)", shrink=0.8)
    if title:
        fig.suptitle(title)
    fig.savefig(path)
    return Path(path)
