"""How far the max DLR of a window is off when the exact trajectory is only sampled.

The window statistics take the extremes of the mesh forces at the steps, plus the
vertex of the parabola through three samples around a local extremum
(``kernels.peak_between``). This script runs the fine fixed-step reference (Newmark,
``min(T_mesh / 96, 1 / (40 f_max))``, the reference of step_control_convergence.py),
records every step, and then samples that trajectory at S steps per mesh period
(several offsets of the first sample) with the same extreme rule: whatever a scheme
with S steps per mesh period computes, its max DLR cannot be reliably closer to the
reference than this sampling error (the steps are phase-locked to the mesh period
when S is an integer). No timing is measured.

Run: ``.venv/bin/python benchmarks/peak_sampling.py [--rpm ...] [--steps ...]
[--config default] [--geometry varying]``.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from planetary_twin.dynamics.kernels import peak_between
from planetary_twin.dynamics.stepper import StepControl, Stepper
from planetary_twin.model.config import load_config
from planetary_twin.model.lumped import build_model

RPM = math.pi / 30


def reference_forces(model, geometry: str, rpm: float, torque: float) -> tuple[np.ndarray, float]:
    """Mesh forces at every step of the fine reference over the window (after settling
    max(20 periods, 20 ms); window max(20 periods, 10 ms)), and its steps per period."""
    w = rpm * RPM
    tm = 1.0 / model.mesh_frequency(w)
    settle, window = max(20 * tm, 0.02), max(20 * tm, 0.01)
    stepping = StepControl(
        control="fixed", steps_per_mode_period=40.0, steps_per_mesh_period=96, error_limit=math.inf
    )
    s = Stepper(model, geometry=geometry, stepping=stepping)
    s.advance(settle, w, torque)
    s.set_recording(1, int(window / s.time_step(w)) + 16)  # the window only
    s.advance(window, w, torque)
    nm = 2 * model.n_planets
    forces = s.record_rows()[:, 1 + model.ndof : 1 + model.ndof + nm].copy()
    return forces, 1.0 / (s.time_step(w) * model.mesh_frequency(w))


def sampled_max(forces: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Per mesh: the max of the samples and of the parabola vertices (the kernel's rule)."""
    g = forces[idx]
    out = g.max(axis=0)
    for m in range(g.shape[1]):
        for i in range(1, g.shape[0] - 1):
            out[m] = max(out[m], peak_between(g[i - 1, m], g[i, m], g[i + 1, m]))
    return out


def main(argv: list[str] | None = None) -> int:
    """Print, per speed and steps per mesh period, the sampling error over the offsets."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rpm", type=float, nargs="*", default=[300.0, 1000.0, 3000.0])
    ap.add_argument("--steps", type=float, nargs="*", default=[24, 32, 40, 48, 64, 96])
    ap.add_argument("--config", default="default")
    ap.add_argument("--geometry", default="varying")
    ap.add_argument("--torque", type=float, default=1000.0)
    ap.add_argument("--offsets", type=int, default=5, help="first-sample offsets per S")
    args = ap.parse_args(argv)
    model = build_model(load_config(args.config))
    print(f"# {args.config}, {args.geometry} geometry, {args.torque:g} N m: max DLR of the")
    print("# reference sampled at S steps per mesh period, deviation from the reference's")
    print("| sun rpm | S | deviation over the offsets: min | max |")
    print("|---:|---:|---:|---:|")
    for rpm in args.rpm:
        forces, s_ref = reference_forces(model, args.geometry, rpm, args.torque)
        ref = forces.max(axis=0)
        for spp in args.steps:
            stride = s_ref / spp
            devs = []
            for off in np.linspace(0.0, stride, args.offsets, endpoint=False):
                idx = np.round(np.arange(off, len(forces) - 1, stride)).astype(int)
                devs.append(float(np.max(np.abs(sampled_max(forces, idx) / ref - 1.0))))
            print(f"| {rpm:g} | {spp:g} | {100 * min(devs):.2f} % | {100 * max(devs):.2f} % |")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
