"""Where a step's time goes: the compiled kernel's helpers timed one by one.

A Stepper in the twin's setting (planetary_twin.twin.pipeline's TWIN_* step settings,
default gearbox, varying geometry, 1000 N m) is advanced to a steady state; then each
helper of ``dynamics.kernels`` is called in a compiled loop on that state's arrays
(the same sizes, values and branches as in a step), and the whole step is timed by
``advance`` in 10 ms chunks. Each figure is the fastest of many short runs (a shared
machine only ever adds time); the helpers' sum is a little above the step's, since
in the step the out-of-order core overlaps them. Per step the kernel calls the
predictor, ``_geometry``, ``_deflections`` and ``_drift`` once, then per fixed-point
iteration ``_assemble``, ``_solve`` and ``_correct`` (and ``_geometry``,
``_deflections``, ``_residual`` when the stopping test must re-evaluate the
operator), then ``_newmark_update``, ``_local_error`` and ``_window_stats``
(generalized-α: also ``_mesh_force`` and ``_shift_history``).

Run: ``.venv/bin/python benchmarks/step_cost_breakdown.py [--rpm ...] [--cpu N]``.
No timing is asserted anywhere.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np
from numba import njit

from planetary_twin.dynamics import kernels as k
from planetary_twin.dynamics.stepper import StepControl, Stepper
from planetary_twin.model.config import load_config
from planetary_twin.model.lumped import build_model
from planetary_twin.twin.pipeline import (
    TWIN_EXCITED_STEPS_PER_MESH_PERIOD,
    TWIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD,
    TWIN_SPEED_QUANTUM,
)

RPM = math.pi / 30
CALLS = 2000  # calls per timed run
RUNS = 200  # timed runs; the fastest counts


@njit
def _geometry_loop(n, x, g, w_val, kst, length):
    for i in range(n):
        k._geometry(x, 1e-4 * i, -0.5e-4 * i, g, w_val, kst, length)


@njit
def _predict_ga_loop(n, co, dt, f_ext, c_t, kl_t, m, x, v, a, f_int, x_hist, tmp, rhs0, xi):  # noqa: PLR0913 - the kernel's arrays one by one
    for _ in range(n):
        k._predict_generalized_alpha(
            co, dt, True, f_ext, c_t, kl_t, m, x, v, a, f_int, x_hist, tmp, rhs0, xi
        )


@njit
def _predict_nm_loop(n, co, dt, f_ext, c_t, m, x, v, a, tmp, rhs0, xi):  # noqa: PLR0913 - the kernel's arrays one by one
    for _ in range(n):
        k._predict_newmark(co, dt, f_ext, c_t, m, x, v, a, tmp, rhs0, xi)


@njit
def _solve_loop(n, a_inv_t, rhs, kk, w_ref, w_idx, z_cols, s_mat, cap, y, out):  # noqa: PLR0913 - the kernel's arrays one by one
    for _ in range(n):
        k._solve(a_inv_t, rhs, kk, w_ref, w_idx, z_cols, s_mat, cap, y, out)


@njit
def _assemble_correct_loop(n, w_idx, sep, w_val, w_ref, kst, defl, xi, rhs0, kk, force, rhs, xg):  # noqa: PLR0913 - the kernel's arrays one by one
    dnew = np.empty_like(defl)
    xc = xi.copy()
    for _ in range(n):
        k._assemble(True, w_idx, sep, w_val, w_ref, kst, defl, xi, rhs0, kk, force, rhs)
        k._correct(1.0, w_idx, sep, w_val, kst, kk, defl, xg, xc, dnew, force)


@njit
def _bookkeeping_loop(n, x, w_val, w_ref, w_idx, sep, defl, kst, force, da, stats, hist, length):  # noqa: PLR0913 - the kernel's arrays one by one
    for _ in range(n):
        k._deflections(x, w_val, w_idx, sep, defl)
        k._drift(w_val, w_ref)
        k._local_error(1e-12, w_idx, w_val, kst, force, da)
        k._window_stats(1e-4, True, stats, hist, force, length)


def fastest(fn, *args) -> float:
    """ns per call: the fastest of RUNS runs of CALLS calls."""
    fn(10, *args)
    best = math.inf
    for _ in range(RUNS):
        t0 = time.perf_counter()
        fn(CALLS, *args)
        best = min(best, time.perf_counter() - t0)
    return 1e9 * best / CALLS


def step_ns(s: Stepper, w: float) -> tuple[float, float]:
    """ns per step of ``advance`` in 10 ms chunks (fastest chunk of 100) and iterations."""
    best = math.inf
    i0, n0 = s.niter, s.nstep
    for _ in range(100):
        n = s.nstep
        t0 = time.perf_counter()
        s.advance(0.01, w, 1000.0)
        best = min(best, (time.perf_counter() - t0) / (s.nstep - n))
    return 1e9 * best, (s.niter - i0) / (s.nstep - n0)


def breakdown(model, rpm: float) -> list[tuple[str, float]]:
    """The helpers' and the step's ns at a steady state of the twin at ``rpm``."""
    s = Stepper(
        model,
        geometry="varying",
        stepping=StepControl(
            excited_steps_per_mesh_period=TWIN_EXCITED_STEPS_PER_MESH_PERIOD,
            fox_goodwin_steps_per_mode_period=TWIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD,
            speed_quantum=TWIN_SPEED_QUANTUM,
        ),
    )
    w = rpm * RPM
    s.advance(0.05, w, 1000.0)
    total, iters = step_ns(s, w)
    g, p, wk = s._gear, s._step_cache, s._work
    assert p is not None and wk is not None
    nm = 2 * g.n_planets
    sc = k._scratch(p, wk.x.shape[0], nm)
    x = wk.x.copy()
    w_val = wk.w_val.copy()
    k._geometry(x, 0.0, 0.0, g, w_val, sc.kst, sc.length)
    defl = np.empty(nm)
    k._deflections(x, w_val, g.w_idx, g.separation, defl)
    force = np.maximum(sc.kst * defl, 0.0)
    rows = [("_geometry", fastest(_geometry_loop, x, g, w_val, sc.kst.copy(), sc.length.copy()))]
    if s.scheme == "generalized-alpha":
        rows.append(
            (
                "_predict_generalized_alpha",
                fastest(
                    _predict_ga_loop, sc.co, p.dt, p.f_ext, p.c_tot_t, p.k_lin_t, g.m_diag, x,
                    wk.v.copy(), wk.acc.copy(), wk.f_int.copy(), wk.x_hist.copy(),
                    sc.tmp, sc.rhs0, sc.xi,
                ),
            )
        )  # fmt: skip
    else:
        rows.append(
            (
                "_predict_newmark",
                fastest(
                    _predict_nm_loop, sc.co, p.dt, p.f_ext, p.c_tot_t, g.m_diag, x,
                    wk.v.copy(), wk.acc.copy(), sc.tmp, sc.rhs0, sc.xi,
                ),
            )
        )  # fmt: skip
    rhs = p.f_ext + 1e3 * np.sin(np.arange(x.shape[0]))
    rows.append(
        (
            "_solve (Woodbury)",
            fastest(
                _solve_loop, p.a_inv_t, rhs, sc.kst.copy(), wk.w_ref, g.w_idx, wk.z_cols,
                wk.s_mat, sc.cap, sc.y, np.empty_like(x),
            ),
        )
    )  # fmt: skip
    rows.append(
        (
            "_assemble + _correct",
            fastest(
                _assemble_correct_loop, g.w_idx, g.separation, w_val, wk.w_ref, sc.kst.copy(),
                defl, x, rhs, sc.kk, sc.force, sc.rhs, x * (1 + 1e-6),
            ),
        )
    )  # fmt: skip
    rows.append(
        (
            "_deflections + _drift + _local_error + _window_stats",
            fastest(
                _bookkeeping_loop, x, w_val, wk.w_ref, g.w_idx, g.separation, defl.copy(),
                sc.kst, force, np.zeros_like(x), wk.stats.copy(), wk.hist.copy(), sc.length,
            ),
        )
    )  # fmt: skip
    rows.append((f"the step ({s.scheme}, {iters:.3f} iterations)", total))
    return rows


def main(argv: list[str] | None = None) -> int:
    """Print the breakdown per speed."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rpm", type=float, nargs="*", default=[300.0, 1000.0, 3000.0])
    ap.add_argument("--cpu", type=int, default=None, help="pin to this CPU")
    args = ap.parse_args(argv)
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})
    model = build_model(load_config("default"))
    cpus = sorted(os.sched_getaffinity(0))
    load = os.getloadavg()[0]
    print(f"# step cost breakdown, twin setting, default gearbox, CPU(s) {cpus}, load {load:.2f}")
    print("| sun rpm | part | ns per call |")
    print("|---:|---|---:|")
    for rpm in args.rpm:
        for name, ns in breakdown(model, rpm):
            print(f"| {rpm:g} | {name} | {ns:.0f} |")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
