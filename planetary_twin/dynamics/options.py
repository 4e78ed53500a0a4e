"""The Stepper's options, grouped: step control, fixed-point tuning and recording.

Each group is a small frozen dataclass that checks its values when it is built (a
``ValueError`` naming the value and its range), so that a :class:`Stepper
<planetary_twin.dynamics.stepper.Stepper>` receives only valid options::

    Stepper(model, geometry="varying",
            step=StepControl(control="fixed"),
            fixed_point=FixedPoint(tol=1e-10),
            recording=Recording(every=1, capacity=5000))

The measurements behind the defaults are in docs/dynamics.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "StepControl",
    "FixedPoint",
    "Recording",
    "STEP_CONTROLS",
    "RHO_INF",
    "EXCITED_STEPS_PER_MESH_PERIOD",
    "ERROR_LIMIT",
    "MAX_SPEED_QUANTUM",
    "FOX_GOODWIN_BETA",
    "MIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD",
]

STEP_CONTROLS = ("generalized-alpha", "fixed")
RHO_INF = 0.8  # default high-frequency spectral radius of generalized-α
# generalized-α step rule (Stepper.steps_per_period; measured in docs/dynamics.md)
EXCITED_STEPS_PER_MESH_PERIOD = 96  # while the mesh harmonics excite the top modes
ERROR_LIMIT = math.inf  # default bound of the estimated local error (off: diagnostics only)
MAX_SPEED_QUANTUM = 0.02  # widest speed level of the operator cache (relative)
FOX_GOODWIN_BETA = 1.0 / 12.0  # Newmark's β of the Fox-Goodwin step (γ = 1/2)
# Fox-Goodwin is stable for ω dt < √6, i.e. more than 2π/√6 = 2.57 steps per period of
# a mode; 3.5 leaves a factor 1.86 on the stiffness (mesh stiffness above its mean)
MIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD = 3.5
#: Least ``low_speed_steps_per_mesh_period`` other than 0 (off) [-].
MIN_LOW_SPEED_STEPS_PER_MESH_PERIOD = 4


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass(frozen=True)
class StepControl:
    """How the step size is chosen (and bounded by the estimated error).

    Parameters
    ----------
    control : {"generalized-alpha", "fixed"}
        ``"generalized-alpha"`` (default): Chung & Hulbert's generalized-α with
        high-frequency dissipation ``rho_inf``, step ``min(T_mesh / S, max_step)`` with
        S from :meth:`Stepper.steps_per_period`: the cost follows the mesh frequency,
        the modes above what the step resolves are damped instead of bounding it.
        ``"fixed"``: Newmark's average acceleration with the fine step bounded by the
        highest mode (``steps_per_mode_period``), for references.
    steps_per_mesh_period : int
        Time steps per mesh period, at least (both controls), >= 4.
    excited_steps_per_mesh_period : float
        Generalized-α: steps per mesh period while the mesh harmonics excite the highest
        mode group; lower is faster and less accurate at middle speeds (the trade-off
        is tabulated in docs/dynamics.md). The twin runs 32, the studies 96.
    steps_per_mode_period : float
        ``"fixed"`` only: time steps per period of the highest natural frequency f_max
        of the mean-stiffness model; the step is ``min(T_mesh / steps_per_mesh_period,
        1 / (steps_per_mode_period f_max))``. Newmark's average acceleration does not
        damp what it cannot resolve, so at low speed the mesh period alone would leave
        the stiff modes that the contact-line kinks excite ringing unresolved; 0
        switches the bound off.
    rho_inf : float
        Spectral radius of generalized-α at infinite frequency, in [0, 1]: 1 keeps every
        mode (no dissipation), 0 annihilates the unresolved ones in one step.
    max_step : float
        Largest step of generalized-α [s] (low speeds, standstill).
    error_limit : float
        The stepper fails (status, message) when the estimated local error of a step
        (Zienkiewicz & Xie, as a mesh force over the nominal one; see
        ``Stepper.estimated_error``) exceeds this; ``inf`` switches the check off.
    speed_quantum : float
        Relative width of the speed levels, in [0, MAX_SPEED_QUANTUM], on which the time
        step and the step operator (the inverse of the effective matrix A, which
        depends on the step and the carrier speed) are chosen and cached: the step and
        A follow the level ``exp(h round(ln ω / h))``, ``h = ln(1 + speed_quantum)``,
        of the sun speed ω, while the kinematics (mesh phases) and the loads follow ω
        itself. 0 (default): the exact speed, A rebuilt at every speed change. The
        twin runs ``TWIN_SPEED_QUANTUM`` (planetary_twin.twin.pipeline); the effect on
        the results is measured in docs/dynamics.md.
    low_speed_steps_per_mesh_period : float
        Generalized-α only; 0 (default): off, ``steps_per_mesh_period`` is the least
        number of steps per mesh period at every speed. Otherwise the least number where
        the mesh harmonics are far below the top modes, at least 4 and at most
        ``steps_per_mesh_period``: with ``h = f_max / f_mesh``, the floor is this value
        for ``h >= LOW_SPEED_H2`` (48: below about 350 rpm on the default gearbox),
        ``steps_per_mesh_period`` for ``h <= LOW_SPEED_H1`` (36: above about 465 rpm)
        and falls linearly in ``log h`` between (planetary_twin.dynamics.stepper;
        continuous in the speed). There generalized-α damps the top modes whatever the
        step, and the step only has to follow the mesh period: fewer steps at equal
        accuracy (docs/dynamics.md, "Fewer steps at low speed"). The twin runs
        ``TWIN_LOW_SPEED_STEPS_PER_MESH_PERIOD`` (planetary_twin.twin.pipeline).
    fox_goodwin_steps_per_mode_period : float
        Generalized-α only; 0 (default): off. Otherwise q, at least
        ``MIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD`` (3.5; the scheme is stable below
        ω dt = √6, 2.57 steps per mode period): wherever
        ``max(steps_per_mesh_period, q f_max / f_mesh)`` steps per mesh period are no
        more than the generalized-α rule's, the stepper takes that many Fox-Goodwin
        steps (Newmark with β = 1/12, γ = 1/2: no dissipation, fourth-order phase for
        the undamped modes, where average acceleration's period error is second
        order) instead: fewer steps and a smaller error where the mesh harmonics
        excite the top modes at high speed (docs/dynamics.md, "Fox-Goodwin where the
        step resolves the top modes"). The twin runs
        ``TWIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD`` (planetary_twin.twin.pipeline).
    """

    control: str = "generalized-alpha"
    steps_per_mesh_period: int = 24
    excited_steps_per_mesh_period: float = EXCITED_STEPS_PER_MESH_PERIOD
    steps_per_mode_period: float = 5.0
    rho_inf: float = RHO_INF
    max_step: float = 2e-3
    error_limit: float = ERROR_LIMIT
    speed_quantum: float = 0.0
    fox_goodwin_steps_per_mode_period: float = 0.0
    low_speed_steps_per_mesh_period: float = 0.0

    def __post_init__(self) -> None:
        if self.control not in STEP_CONTROLS:
            raise ValueError(f"step control must be one of {STEP_CONTROLS}, got {self.control!r}")
        spm = self.steps_per_mesh_period
        if not (isinstance(spm, int) and not isinstance(spm, bool) and spm >= 4):
            raise ValueError(f"steps_per_mesh_period must be an integer >= 4, got {spm!r}")
        ex = self.excited_steps_per_mesh_period
        if not (_number(ex) and 0 < ex < math.inf):
            raise ValueError(
                "excited_steps_per_mesh_period must be a positive number (at most "
                f"steps_per_mesh_period applies), got {ex!r}"
            )
        smp = self.steps_per_mode_period
        if not (_number(smp) and math.isfinite(smp) and smp >= 0):
            raise ValueError(f"steps_per_mode_period must be >= 0 (0: off), got {smp!r}")
        if not (_number(self.rho_inf) and 0 <= self.rho_inf <= 1):
            raise ValueError(f"rho_inf must be in [0, 1], got {self.rho_inf!r}")
        if not (_number(self.max_step) and 0 < self.max_step < math.inf):
            raise ValueError(
                f"max_step must be a positive number of seconds, got {self.max_step!r}"
            )
        if not (_number(self.error_limit) and self.error_limit > 0):
            raise ValueError(f"error_limit must be > 0 (inf: off), got {self.error_limit!r}")
        sq = self.speed_quantum
        if not (_number(sq) and 0 <= sq <= MAX_SPEED_QUANTUM):
            raise ValueError(
                f"speed_quantum must be in [0, {MAX_SPEED_QUANTUM:g}] (0: exact), got {sq!r}"
            )
        low = self.low_speed_steps_per_mesh_period
        if not (_number(low) and (low == 0 or MIN_LOW_SPEED_STEPS_PER_MESH_PERIOD <= low <= spm)):
            raise ValueError(
                "low_speed_steps_per_mesh_period must be 0 (off) or a number from "
                f"{MIN_LOW_SPEED_STEPS_PER_MESH_PERIOD} to steps_per_mesh_period ({spm}), "
                f"got {low!r}"
            )
        fg = self.fox_goodwin_steps_per_mode_period
        if not (
            _number(fg) and (fg == 0 or MIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD <= fg < math.inf)
        ):
            raise ValueError(
                "fox_goodwin_steps_per_mode_period must be 0 (off) or a number >= "
                f"{MIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD:g} (stability), got {fg!r}"
            )


@dataclass(frozen=True)
class FixedPoint:
    """Tuning of the fixed-point iteration of each step (geometry, stiffness, contact).

    Parameters
    ----------
    tol : float
        Convergence: mesh-force residual below ``tol`` times the nominal mesh force
        (at least 1e-6 N), in (0, 1).
    relaxation : float
        Relaxation factor, in (0, 1] (halved after 8 iterations).
    max_iter : int
        Iterations per step before the stepper fails, >= 1.
    """

    tol: float = 1e-4
    relaxation: float = 1.0
    max_iter: int = 50

    def __post_init__(self) -> None:
        if not (_number(self.tol) and 0 < self.tol < 1):
            raise ValueError(f"tol must be in (0, 1), got {self.tol!r}")
        if not (_number(self.relaxation) and 0 < self.relaxation <= 1):
            raise ValueError(f"relaxation must be in (0, 1], got {self.relaxation!r}")
        mi = self.max_iter
        if not (isinstance(mi, int) and not isinstance(mi, bool) and mi >= 1):
            raise ValueError(f"max_iter must be an integer >= 1, got {mi!r}")


@dataclass(frozen=True)
class Recording:
    """Which steps the stepper keeps for studies (``Stepper.record_rows``).

    Parameters
    ----------
    every : int
        Keep every ``every``-th step (t, DOFs, forces, contact lengths); 0 keeps
        nothing.
    capacity : int
        Size of the record buffer (rows), >= 0; steps past it are not kept.
    """

    every: int = 0
    capacity: int = 0

    def __post_init__(self) -> None:
        for name in ("every", "capacity"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 0):
                raise ValueError(f"recording {name} must be an integer >= 0, got {v!r}")
