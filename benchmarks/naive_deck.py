"""Our rendered slump deck against a straightforward deck of the same scene, on this machine.

The straightforward deck is what one writes by hand for this test: the same grains, contacts
and walls, but a 1 m cube as the domain, a fixed fill time (the scene's cap) and a fixed 4 s of
flow instead of stopping when the heap is at rest, and every per-atom column dumped every
0.05 s. Both run on the same engine, one after the other; the script prints wall times, their
ratio, dump sizes and the metrics of both, which must agree within the seed scatter.

    python benchmarks/naive_deck.py [--mix B1] [--fidelity default]
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

from dem_orch.dumps import read_frames
from dem_orch.engines import detect, lammps
from dem_orch.execute import run_engine
from dem_orch.fidelity import load_preset
from dem_orch.metrics import SlumpMetrics, analyse
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.run import Case, calibrate_case
from dem_orch.scenes import load_scene

ALL_COLUMNS = "id type x y z vx vy vz fx fy fz omegax omegay omegaz radius"
NAIVE_FLOW_TIME = 4.0       # s after the lift starts
NAIVE_BOX = ((-0.5, 0.5), (-0.5, 0.5), (-0.05, 0.95))   # m


def naive(text: str, data: str, dt: float, fill_steps: int) -> tuple[str, str]:
    """The hand-written variant of a rendered deck and its data file."""
    text = re.sub(r"^fix\s+\w+ all halt .*\n", "", text, flags=re.M)
    text = re.sub(r"^unfix\s+(fill_rest|flow_rest)\n", "", text, flags=re.M)
    text = re.sub(r"^restart .*\n", "", text, flags=re.M)
    text = re.sub(r"^run\s+\d+ upto$", f"run             {fill_steps}", text, flags=re.M)
    flow = round(NAIVE_FLOW_TIME / dt)
    lines = text.splitlines()
    last_run = max(i for i, line in enumerate(lines) if line.startswith("run "))
    lines[last_run] = f"run             {flow}"
    text = "\n".join(lines) + "\n"
    text = re.sub(r"^(dump\s+frames all custom \d+ \S+) .*$", rf"\1 {ALL_COLUMNS}", text,
                  flags=re.M)
    for axis, (lo, hi) in zip("xyz", NAIVE_BOX):
        data = re.sub(rf"^\S+ \S+ {axis}lo {axis}hi$", f"{lo} {hi} {axis}lo {axis}hi", data,
                      flags=re.M)
    return text, data


def run(directory: Path, profile, text: str, data: str) -> float:
    directory.mkdir(parents=True)
    (directory / "packing.data").write_text(data)
    (directory / "slump.in").write_text(text)
    t0 = time.perf_counter()
    run_engine(profile, directory / "slump.in")
    return time.perf_counter() - t0


def metrics(directory: Path, case: Case, dt: float, lift_step: int) -> dict:
    s = case.scene
    psd = case.psd.scaled(case.fidelity.size_scale)
    frames = [f for f in read_frames(directory / "frames.dump") if f.step >= lift_step]
    m = SlumpMetrics(cone_height=s.cone_height, gap=s.body_gap * psd.d_min,
                     axis_radius=s.axis_radius, rising_speed=s.upward_speed * s.lift_speed,
                     directions=s.spread_directions)
    _, result = analyse((((f.step - lift_step) * dt, f) for f in frames), m)
    return result


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mix", default="B1")
    ap.add_argument("--fidelity", default="default")
    args = ap.parse_args()
    mats = load_materials()
    profile = detect("lammps")
    case = Case(load_mix(args.mix), load_scene("slump"), load_preset(args.fidelity), profile,
                mats["glass"], mats["steel"], load_psd())
    inputs = {k: v["input"] for k, v in calibrate_case(case).items()}
    deck = lammps.render_slump(case.mix, case.scene, case.fidelity, profile, case.glass,
                               case.steel, case.psd, case.seed, inputs)
    dt = deck.meta["dt"]
    with tempfile.TemporaryDirectory() as tmp:
        ours_dir, naive_dir = Path(tmp) / "ours", Path(tmp) / "naive"
        t_ours = run(ours_dir, profile, deck.text, deck.files["packing.data"])
        lift = int(float((ours_dir / lammps.LIFT_STEP_FILE).read_text()))
        n_text, n_data = naive(deck.text, deck.files["packing.data"], dt,
                               deck.meta["fill_steps"])
        t_naive = run(naive_dir, profile, n_text, n_data)
        naive_lift = int(float((naive_dir / lammps.LIFT_STEP_FILE).read_text()))
        m_ours = metrics(ours_dir, case, dt, lift)
        m_naive = metrics(naive_dir, case, dt, naive_lift)
        size = {d.name: (d / "frames.dump").stat().st_size / 1e6 for d in (ours_dir, naive_dir)}
    print(f"{profile.describe()}, mix {args.mix}, fidelity {args.fidelity}")
    print(f"{'':8}{'wall s':>8}{'dump MB':>9}{'slump mm':>10}{'flow mm':>9}")
    for name, t, m in (("ours", t_ours, m_ours), ("naive", t_naive, m_naive)):
        print(f"{name:8}{t:8.1f}{size[name]:9.1f}{1e3 * m['slump']:10.0f}"
              f"{1e3 * m['slump_flow']:9.0f}")
    print(f"speed-up {t_naive / t_ours:.2f}x; dumps {size['naive'] / size['ours']:.1f}x smaller;"
          f" Δslump {1e3 * (m_ours['slump'] - m_naive['slump']):+.0f} mm, Δflow "
          f"{1e3 * (m_ours['slump_flow'] - m_naive['slump_flow']):+.0f} mm")


if __name__ == "__main__":
    main()
