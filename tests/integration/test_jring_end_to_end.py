"""The J-Ring end to end on each engine, on the half-size test scene (8 bars Ø10 mm around
the half-size cone): the CLI's table, the paired slump run, the passing ability from both,
the bars in the deck and in the snapshot."""

import json
import subprocess
import sys

import pytest

from dem_orch.scenes import load_scene

ENGINES = [pytest.param("lammps", marks=pytest.mark.engine("lammps")),
           pytest.param("liggghts", marks=pytest.mark.engine("liggghts"))]


@pytest.fixture(scope="module", params=ENGINES)
def jring_run(request, shared_runs):
    out = shared_runs / request.param
    proc = subprocess.run([sys.executable, "-m", "dem_orch.cli", "jring", "--mix", "B1",
                           "--scene", "jring_small", "--fidelity", "test", "--engine",
                           request.param, "--out", str(out)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    (ring,) = out.glob("jring_small-B1-test-s1-*")
    (slump,) = out.glob("slump_small-B1-test-s1-*")
    return request.param, proc.stdout, ring, slump


def test_table_names_every_jring_result(jring_run):
    _, stdout, ring, slump = jring_run
    for row in ("J-Ring slump flow", "t500", "blocking step", "passing ability PA",
                "paired run", "wall time"):
        assert row in stdout, row
    assert str(slump) in stdout


def test_passing_ability_is_the_paired_slump_flow_less_the_jring_flow(jring_run):
    _, _, ring, slump = jring_run
    m = json.loads((ring / "metrics.json").read_text())
    s = json.loads((slump / "metrics.json").read_text())
    assert m["passing_ability"] == pytest.approx(s["slump_flow"] - m["slump_flow"])
    # Same mix, fidelity, seed and engine: the same grains were placed in the same cone.
    assert m["particles"] == s["particles"]
    for key in ("mix", "fidelity", "seed", "engine"):
        assert m[key] == s[key], key


def test_heap_spreads_past_the_bars_and_is_higher_inside(jring_run):
    _, _, ring, _ = jring_run
    m = json.loads((ring / "metrics.json").read_text())
    scene = load_scene("jring_small")
    # The heap reaches past the ring (Ø160 mm) but not past the plate, and lost no grains.
    assert scene.circle_diameter < m["slump_flow"] < scene.slump.plate_size
    assert m["lost_grains"] <= 0.01 * m["particles"]
    # Heights inside and just outside the bars are on the heap: above the plate, below the
    # cone's top, and the centre stands higher than the outside.
    assert 0 < m["height_outside"] < m["height_centre"] < scene.slump.cone_height
    assert m["blocking_step"] == pytest.approx(m["height_centre"] - m["height_outside"])


def test_deck_holds_every_bar_of_the_scene(jring_run):
    engine, _, ring, _ = jring_run
    deck = (ring / "jring.in").read_text()
    scene = load_scene("jring_small")
    if engine == "lammps":
        for x, y in scene.ring.centres:
            assert f"cylinder z {x:.10g} {y:.10g} {scene.ring.radius:.10g} 0 " \
                   f"{scene.bar_height:.10g} side out" in deck
        bars = [line for line in deck.splitlines() if line.startswith("fix             bars_")]
        assert len(bars) == scene.bars and all("wall/gran/region" in b for b in bars)
    else:
        assert (ring / "wall-bars.stl").is_file()
        assert "meshes plate cone funnel collar bars" in deck
        assert "meshes plate cone bars" in deck


def test_snapshot_is_written(jring_run):
    _, _, ring, _ = jring_run
    assert (ring / "snapshot.png").read_bytes()[:4] == b"\x89PNG"
