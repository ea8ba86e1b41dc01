"""The VTK time series and the heap snapshot, read back."""

import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest
from matplotlib.image import imread

from dem_orch import meshes, vtk
from dem_orch.dumps import Frame
from dem_orch.errors import InputError
from dem_orch.fidelity import DEFAULT_MESH_SIZE
from dem_orch.mixes import load_psd
from dem_orch.scenes import load_scene

pytestmark = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")

SCENE = load_scene("slump_small")
COUNTS = (10, 12, 15)          # grains per frame: a growing fill
TIMES = (0.0, 0.5, 1.25)       # s
LIFT_START = 0.25              # s


def frame(n, step, seed=0):
    rng = np.random.default_rng(seed + n)
    cols = {"x": rng.uniform(-0.05, 0.05, n), "y": rng.uniform(-0.05, 0.05, n),
            "z": rng.uniform(0.0, 0.15, n), "radius": rng.uniform(0.003, 0.01, n),
            "vz": rng.normal(0.0, 0.1, n)}
    return Frame(step, np.array([[-0.25, 0.25]] * 3), cols)


@pytest.fixture(scope="module")
def frames():
    return [(t, frame(n, step)) for step, (t, n) in enumerate(zip(TIMES, COUNTS))]


@pytest.fixture(scope="module")
def walls(tmp_path_factory):
    shapes = {w.name: w.shape for w in SCENE.walls(load_psd().scaled(2.0))}
    return meshes.wall_meshes(shapes, DEFAULT_MESH_SIZE, tmp_path_factory.mktemp("walls"))


def cone_lift():
    (cone,) = [w for w in SCENE.walls(load_psd().scaled(2.0)) if w.motion]
    return vtk.motion_offset(cone.motion, LIFT_START)


def datasets(pvd):
    root = ET.parse(pvd).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    return [d.attrib for d in root.find("Collection").findall("DataSet")]


def test_lift_offset_known_values():
    lift = cone_lift()
    assert lift(0.0) == 0.0 and lift(LIFT_START) == 0.0
    assert lift(LIFT_START + 1.0) == pytest.approx(0.06)   # lift speed 0.06 m/s
    assert lift(100.0) == pytest.approx(SCENE.lift_height)


def test_particles_only_series_lists_every_frame(tmp_path, frames):
    pvd = vtk.write_series(frames, None, tmp_path)
    entries = datasets(pvd)
    assert [float(d["timestep"]) for d in entries] == list(TIMES)
    assert {d["file"] for d in entries} == {p.name for p in tmp_path.glob("*.vtu")}
    for d, (_, f) in zip(entries, frames):
        mesh = meshio.read(tmp_path / d["file"])
        assert len(mesh.points) == len(f)
        assert np.allclose(mesh.points, f.positions)
        assert len(mesh.get_cells_type("vertex")) == len(f)
        assert np.allclose(mesh.point_data["radius"], f["radius"])
        assert np.allclose(mesh.point_data["vz"], f["vz"])


def test_series_with_walls_moves_the_cone_during_the_lift(tmp_path, frames, walls):
    lift = cone_lift()
    pvd = vtk.write_series(frames, walls, tmp_path, wall_offsets={"cone": lift})
    entries = datasets(pvd)
    assert len(entries) == len(frames) * (1 + len(walls))
    assert {d["file"] for d in entries} == {p.name for p in tmp_path.glob("*.vtu")}
    by_name = {}
    for d in entries:
        by_name.setdefault(d["name"], []).append(d)
    assert set(by_name) == {"particles"} | set(walls)
    assert all(len(v) == len(frames) for v in by_name.values())
    stl = {name: meshio.read(p, file_format="stl") for name, p in walls.items()}
    for name, items in by_name.items():
        for d, (t, f) in zip(items, frames):
            mesh = meshio.read(tmp_path / d["file"])
            if name == "particles":
                assert len(mesh.points) == len(f)
                continue
            dz = lift(t) if name == "cone" else 0.0
            assert len(mesh.points) == len(stl[name].points)
            assert np.allclose(mesh.points, stl[name].points + [0, 0, dz])
            assert len(mesh.get_cells_type("triangle")) == len(
                stl[name].get_cells_type("triangle"))
    # The cone's bottom rim at the last frame: 1.0 s of lift at 0.06 m/s.
    last_cone = meshio.read(tmp_path / by_name["cone"][-1]["file"])
    assert last_cone.points[:, 2].min() == pytest.approx(0.06)


def test_offsets_as_callable_of_name_and_time(tmp_path, frames, walls):
    pvd = vtk.write_series(frames, {"plate": walls["plate"]}, tmp_path,
                           wall_offsets=lambda name, t: -0.01 * t)
    plates = [d for d in datasets(pvd) if d["name"] == "plate"]
    for d, t in zip(plates, TIMES):
        assert meshio.read(tmp_path / d["file"]).points[:, 2].max() == pytest.approx(-0.01 * t)


def test_constant_offset_in_a_mapping(tmp_path, frames, walls):
    pvd = vtk.write_series(frames[:1], {"funnel": walls["funnel"]}, tmp_path,
                           wall_offsets={"funnel": 0.5})
    funnel = [d for d in datasets(pvd) if d["name"] == "funnel"][0]
    z = meshio.read(tmp_path / funnel["file"]).points[:, 2]
    assert z.min() == pytest.approx(SCENE.cone_height + 0.5)


def test_missing_column_is_refused(tmp_path):
    f = frame(5, 0)
    cols = {k: v for k, v in f.columns.items() if k != "vz"}
    with pytest.raises(InputError, match=r"frame at step 0 lacks columns \['vz'\]"):
        vtk.write_series([(0.0, Frame(0, f.box, cols))], None, tmp_path)


def test_times_must_increase(tmp_path):
    with pytest.raises(InputError, match="frame times must increase strictly"):
        vtk.write_series([(0.5, frame(3, 0)), (0.5, frame(4, 1))], None, tmp_path)
    with pytest.raises(InputError, match="no frames"):
        vtk.write_series([], None, tmp_path)


def test_bad_offset_is_refused(tmp_path, walls):
    with pytest.raises(InputError, match="wall offset of plate at t = 0 s is nan"):
        vtk.write_series([(0.0, frame(3, 0))], {"plate": walls["plate"]}, tmp_path,
                         wall_offsets={"plate": float("nan")})


def _heap(half_width, height, n=200, seed=7):
    rng = np.random.default_rng(seed)
    cols = {"x": rng.uniform(-half_width, half_width, n),
            "y": rng.uniform(-half_width, half_width, n),
            "z": rng.uniform(0.0, height, n), "radius": np.full(n, 0.002),
            "vz": np.zeros(n)}
    return Frame(7, np.array([[-1.0, 1.0]] * 3), cols)


def test_snapshot_png_keeps_its_height_and_narrows_for_a_tall_scene(tmp_path):
    # A flat heap (a slump's spread) fills the set size; a column five times taller than
    # wide (a U-box chamber) keeps the height and drops the white space beside its side view.
    flat = vtk.snapshot_png(_heap(0.3, 0.05), tmp_path / "flat.png", title="B1 at rest")
    tall = vtk.snapshot_png(_heap(0.05, 0.5), tmp_path / "tall.png", title="B1 at rest")
    assert flat.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (h_flat, w_flat), (h_tall, w_tall) = (imread(p).shape[:2] for p in (flat, tall))
    assert (w_flat, h_flat) == (round(vtk.PNG_SIZE[0] * vtk.PNG_DPI),
                                round(vtk.PNG_SIZE[1] * vtk.PNG_DPI))
    assert h_tall == h_flat
    assert w_tall < 0.75 * w_flat


def test_snapshot_of_an_empty_frame_is_refused(tmp_path):
    empty = Frame(3, np.zeros((3, 2)), {k: np.empty(0) for k in ("x", "y", "z", "radius")})
    with pytest.raises(InputError, match="snapshot of step 3: no grains"):
        vtk.snapshot_png(empty, tmp_path / "empty.png")


def test_a_wall_removed_at_a_time_is_an_empty_piece_after_it(tmp_path, frames, walls):
    # The plate stands to t = 0.5 s: the frames at 0 and 0.5 s carry its mesh, the one at
    # 1.25 s an unstructured grid of no points, so the part keeps a dataset at every time.
    pvd = vtk.write_series(frames, {"plate": walls["plate"]}, tmp_path, until={"plate": 0.5})
    plates = [d for d in datasets(pvd) if d["name"] == "plate"]
    assert [float(d["timestep"]) for d in plates] == list(TIMES)
    stl = meshio.read(walls["plate"], file_format="stl")
    for d in plates[:2]:
        assert len(meshio.read(tmp_path / d["file"]).points) == len(stl.points)
    piece = ET.parse(tmp_path / plates[2]["file"]).getroot().find("UnstructuredGrid/Piece")
    assert piece.get("NumberOfPoints") == "0" and piece.get("NumberOfCells") == "0"


def test_snapshot_draws_the_funnel_and_the_removed_gate_dashed(tmp_path):
    from dem_orch.shapes import Gate, VFunnel
    funnel = VFunnel(0.49, 0.425, 0.065, 0.15, 0.075, 0.2, 0.01)
    gate = Gate(0.085, 0.095, 0.2, 0.01)
    rng = np.random.default_rng(3)
    n = 200
    f = Frame(0, np.zeros((3, 2)), {"x": rng.uniform(-0.03, 0.03, n),
                                    "y": rng.uniform(-0.03, 0.03, n),
                                    "z": rng.uniform(0.2, 0.5, n),
                                    "radius": np.full(n, 0.004)})
    plain = imread(vtk.snapshot_png(f, tmp_path / "plain.png"))
    drawn = imread(vtk.snapshot_png(f, tmp_path / "funnel.png", walls=[funnel],
                                    removed=[gate]))
    assert plain.shape[0] == drawn.shape[0]

    def red(img):   # matplotlib's tab:red, the removed wall's colour
        return np.all(np.abs(img[..., :3] - np.array([214, 39, 40]) / 255) < 0.06,
                      axis=-1).sum()
    assert red(plain) == 0 and red(drawn) > 30
    # Standing, the gate is drawn in the funnel's grey, not dashed red.
    standing = imread(vtk.snapshot_png(f, tmp_path / "closed.png", walls=[funnel, gate]))
    assert red(standing) == 0
