"""Convergence of the step controls against a fine fixed-step reference.

For each gearbox, geometry and sun speed: the max and min dynamic load ratio of every
mesh and the planet shares over a window, from the fine reference (Newmark average
acceleration, step ``min(T_mesh / 96, 1 / (20 f_max))``) and from each candidate step
control; printed as the largest deviation over the meshes (relative, in %, for the
DLRs; absolute for the shares), the estimated local error of the candidate
(``Stepper.estimated_error``), its steps per mesh period and its steps per simulated
second (the cost). Every run starts from the static solution, settles for
``max(settle periods, settle time)`` and then measures ``max(window periods, window
time)``.

Run: ``.venv/bin/python benchmarks/step_control_convergence.py [--rpm ...]
[--config default case2] [--geometry constant varying] [--candidates ...] [--json FILE]``.
No timing is measured here (see stepper_benchmark.py for the speed).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from planetary_twin.dynamics.stepper import StepControl, Stepper
from planetary_twin.model.config import load_config
from planetary_twin.model.lumped import build_model

RPM = math.pi / 30
LIFE_PIECE_STEPS = 20000  # steps per piece fed to the life accumulator (--life)

# candidates: "fixed" (Newmark, mode bound 5: the default before generalized-α),
# "fixed:MODE:SPM" (Newmark, MODE steps per highest-mode period, SPM per mesh period),
# "galpha:RHO:SPM" (generalized-α with ρ∞ = RHO, SPM steps per mesh period),
# "excited:N" (the default rule with excited_steps_per_mesh_period = N),
# "default" (the Stepper's default), "fg:Q" (the default rule with Fox-Goodwin steps
# where they resolve the top modes with Q steps per period), "twin" (the node's and the
# replay's step control: planetary_twin.twin.pipeline's TWIN_* settings), "twinfloor:S"
# (the twin's with S steps per mesh period at least, at every speed), "twinlow:S" (the
# twin's with StepControl.low_speed_steps_per_mesh_period S: S at low speed, tapered)
DEFAULT_CANDIDATES = ["default", "fixed", "excited:32", "twin", "fixed:0:24"]
EXPLORED = [
    "fixed",
    "fixed:0:24",
    "galpha:0.9:24",
    "galpha:0.8:24",
    "galpha:0.6:24",
    "galpha:0.8:32",
    "galpha:0.8:48",
    "default",
]


def options(spec: str) -> dict:
    """Stepper options of a candidate spec (see DEFAULT_CANDIDATES)."""
    kind, *rest = spec.split(":")
    if kind == "default":
        return {}
    if kind == "twin":
        from planetary_twin.twin import pipeline

        return {
            "excited_steps_per_mesh_period": pipeline.TWIN_EXCITED_STEPS_PER_MESH_PERIOD,
            "speed_quantum": pipeline.TWIN_SPEED_QUANTUM,
            "fox_goodwin_steps_per_mode_period": pipeline.TWIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD,
            "low_speed_steps_per_mesh_period": pipeline.TWIN_LOW_SPEED_STEPS_PER_MESH_PERIOD,
        }
    if kind == "twinlike":  # "twinlike:E:Q": the twin's shape with E and Q of one's own
        from planetary_twin.twin import pipeline

        return {
            "excited_steps_per_mesh_period": float(rest[0]),
            "speed_quantum": pipeline.TWIN_SPEED_QUANTUM,
            "fox_goodwin_steps_per_mode_period": float(rest[1]),
        }
    if kind == "twinfloor":  # "twinfloor:S": the twin's setting with S steps per mesh period
        from planetary_twin.twin import pipeline  # at least (the floor), wherever it applies

        return {
            "excited_steps_per_mesh_period": pipeline.TWIN_EXCITED_STEPS_PER_MESH_PERIOD,
            "speed_quantum": pipeline.TWIN_SPEED_QUANTUM,
            "fox_goodwin_steps_per_mode_period": pipeline.TWIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD,
            "steps_per_mesh_period": int(rest[0]),
            "low_speed_steps_per_mesh_period": 0.0,
        }
    if kind == "twinlow":  # "twinlow:S": the twin's setting, S steps per mesh period at
        return {**options("twin"), "low_speed_steps_per_mesh_period": float(rest[0])}  # low speed
    if kind == "fg":
        return {"fox_goodwin_steps_per_mode_period": float(rest[0])}
    if kind == "fixed":
        if not rest:
            return {"control": "fixed"}
        mode, spm = rest
        return {
            "control": "fixed",
            "steps_per_mode_period": float(mode),
            "steps_per_mesh_period": int(spm),
        }
    if kind == "excited":
        return {"excited_steps_per_mesh_period": float(rest[0])}
    if kind == "galpha":
        rho, spm = rest
        return {
            "control": "generalized-alpha",
            "rho_inf": float(rho),
            "steps_per_mesh_period": int(spm),
        }
    raise ValueError(f"unknown candidate {spec!r}")


def run(model, geometry, rpm, torque, settle, window, options, life=False) -> dict:  # noqa: PLR0913
    """One run: window statistics and cost of a Stepper with ``options``; with ``life``
    also the fatigue damage and the largest stress of every channel over the window
    (a :class:`~planetary_twin.life.accumulator.LifeAccumulator` fed every step, as the
    twin's life monitor is)."""
    s = Stepper(model, geometry=geometry, stepping=StepControl(error_limit=math.inf, **options))
    w = rpm * RPM
    s.advance(settle, w, torque)
    s.window_stats(reset=True)
    n0 = s.nstep
    acc = None
    if life:
        from planetary_twin.life.accumulator import LifeAccumulator

        acc = LifeAccumulator(model)
        s.set_recording(1, LIFE_PIECE_STEPS + 2)
        piece = s.time_step(w) * LIFE_PIECE_STEPS
        left = window
        while left > 0:  # in pieces that the record buffer holds
            s.advance(min(piece, left), w, torque)
            rows = s.records()
            acc.feed(rows["t"], rows["force"], w)
            left -= piece
    else:
        s.advance(window, w, torque)
    err = s.estimated_error
    ws = s.window_stats()
    out = {
        "max_dlr": ws.max_dlr,
        "min_dlr": ws.min_dlr,
        "share": ws.planet_share,
        "error": err,
        "steps_per_period": 1.0 / (s.time_step(w) * model.mesh_frequency(w)),
        "steps_per_s": (s.nstep - n0) / ws.duration,
    }
    if acc is not None:
        acc.flush()
        out["damage"] = acc.damage.copy()
        out["stress_max"] = acc.stress_max.copy()
    return out


def compare(ref: dict, r: dict) -> dict:
    """Largest deviations of a run from the reference over the meshes."""

    def rel(a, b):
        ok = np.isfinite(a) & np.isfinite(b) & (np.abs(b) > 0)
        return float(np.max(np.abs(a[ok] / b[ok] - 1))) if ok.any() else math.nan

    life = {}
    if "damage" in r:
        hit = ref["damage"] > 0
        life = {
            "damage_pct": 100 * rel(r["damage"][hit], ref["damage"][hit]) if hit.any() else None,
            "stress_pct": 100 * rel(r["stress_max"], ref["stress_max"]),
            "damaged_channels": int(hit.sum()),
        }
    return {
        **life,
        "max_dlr_pct": 100 * rel(r["max_dlr"], ref["max_dlr"]),
        "min_dlr_pct": 100 * rel(r["min_dlr"], ref["min_dlr"]),
        "min_dlr_abs": float(np.nanmax(np.abs(r["min_dlr"] - ref["min_dlr"]))),
        "share_abs": float(np.nanmax(np.abs(r["share"] - ref["share"]))),
        "error": r["error"],
        "steps_per_period": r["steps_per_period"],
        "steps_per_s": r["steps_per_s"],
    }


def _life_cells(c: dict) -> str:
    damage = "-" if c["damage_pct"] is None else f"{c['damage_pct']:.2f} %"
    return f" {damage} ({c['damaged_channels']} ch.) | {c['stress_pct']:.2f} % |"


def main(argv: list[str] | None = None) -> int:
    """Run the study and print one table per gearbox and geometry."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--rpm", type=float, nargs="*", default=[30, 100, 300, 1000, 3000, 10000, 18000]
    )
    ap.add_argument("--config", nargs="*", default=["default", "case2"])
    ap.add_argument("--geometry", nargs="*", default=["varying", "constant"])
    ap.add_argument("--candidates", nargs="*", default=DEFAULT_CANDIDATES)
    ap.add_argument("--reference", default="fixed:40:96", help="candidate spec of the reference")
    ap.add_argument("--torque", type=float, default=1000.0)
    ap.add_argument("--settle-periods", type=float, default=20.0)
    ap.add_argument("--settle-time", type=float, default=0.02, help="[s], at least")
    ap.add_argument("--window-periods", type=float, default=20.0)
    ap.add_argument("--window-time", type=float, default=0.01, help="[s], at least")
    ap.add_argument(
        "--life",
        action="store_true",
        help="also the fatigue damage and largest stress per channel (every step fed to a "
        "LifeAccumulator, as the twin's life monitor; use a torque whose stresses pass "
        "the endurance limits, e.g. 3000 N m on the default gearbox)",
    )
    ap.add_argument("--json", help="also write the rows to this JSON file")
    args = ap.parse_args(argv)
    rows = []
    for name in args.config:
        model = build_model(load_config(name))
        for geometry in args.geometry:
            print(f"\n# {name}, {geometry} geometry, {args.torque:g} N m")
            print(
                "| sun rpm | step control | steps/mesh period | steps per sim. s | "
                "max DLR dev. | min DLR dev. | share dev. | estimated error |"
                + (" damage dev. | max stress dev. |" if args.life else "")
            )
            print("|---:|---|---:|---:|---:|---:|---:|---:|" + ("---:|---:|" if args.life else ""))
            for rpm in args.rpm:
                tm = 1.0 / model.mesh_frequency(rpm * RPM)
                settle = max(args.settle_periods * tm, args.settle_time)
                window = max(args.window_periods * tm, args.window_time)
                ref = run(
                    model,
                    geometry,
                    rpm,
                    args.torque,
                    settle,
                    window,
                    options(args.reference),
                    args.life,
                )
                for cand in args.candidates:
                    r = run(
                        model, geometry, rpm, args.torque, settle, window, options(cand), args.life
                    )
                    c = compare(ref, r)
                    rows.append(
                        {"config": name, "geometry": geometry, "rpm": rpm, "candidate": cand, **c}
                    )
                    print(
                        f"| {rpm:g} | {cand} | {c['steps_per_period']:.1f} | "
                        f"{c['steps_per_s']:,.0f} | {c['max_dlr_pct']:.2f} % | "
                        f"{c['min_dlr_pct']:.2f} % | {c['share_abs']:.5f} | {c['error']:.2g} |"
                        + (_life_cells(c) if args.life else "")
                    )
                    sys.stdout.flush()
    if args.json:
        with open(args.json, "x", encoding="utf-8") as f:
            json.dump(rows, f, indent=1, allow_nan=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
