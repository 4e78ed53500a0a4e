"""The streaming stepper: one object holding the whole dynamic state (paper Section 5).

``Stepper.advance(interval, sun_speed, torque)`` advances the model by any interval
under the current input speed and torque (held over the interval), with Newmark
(average acceleration) steps whose size follows the mesh period, a fixed-point
iteration with relaxation for the stiffness / geometry update and the unilateral
contact, fixed or rotating carrier. The rigid-body angles are integrated from the
speed, so mesh phases stay continuous when the inputs change. Failures (no
convergence, a non-finite state) become a status and a message; ``reset()`` starts
again from the static solution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from planetary_twin.dynamics import kernels
from planetary_twin.dynamics.options import (
    EXCITED_STEPS_PER_MESH_PERIOD,
    FOX_GOODWIN_BETA,
    STEP_CONTROLS,
    FixedPoint,
    Recording,
    StepControl,
)
from planetary_twin.dynamics.reference import ReferenceKernel
from planetary_twin.model.config import ConfigError
from planetary_twin.model.lumped import Model, body_index
from planetary_twin.model.matrices import (
    bearing_stiffness,
    centrifugal,
    gyroscopic,
    mass_diagonal,
    mean_mesh_stiffness,
    mesh_vector_rows,
)
from planetary_twin.model.mesh import (
    FAULT_COLUMNS,
    fault_table,
    line_geometry,
    mesh_params,
    planet_centres,
)
from planetary_twin.model.modal import mean_stiffness_matrix, rayleigh_coefficients
from planetary_twin.model.static import solve_static

__all__ = [
    "Stepper",
    "StepperError",
    "Snapshot",
    "WindowStats",
    "GEOMETRIES",
    "KERNELS",
    "STEP_CONTROLS",
    "EXCITED_STEPS_PER_MESH_PERIOD",
    "StepControl",
    "FixedPoint",
    "Recording",
]

_TOOTH_FIELDS = (  # the float fields of kernels.Gear that only a toothed model has
    "rb_sun",
    "rb_planet",
    "rb_ring",
    "pitch",
    "width",
    "tan_bb",
    "flank_sun",
    "flank_ring",
    "k0_sun",
    "k0_ring",
    "tip_sun",
    "tip_planet",
    "tip_ring",
)

GEOMETRIES = ("constant", "varying")
# generalized-α step rule (Stepper.steps_per_period; measured in docs/dynamics.md)
EXCITED_STEPS_PER_MODE_PERIOD = 19.0  # near resonance: steps per period of f_max
EXCITED_H1 = 24.0  # f_max / f_mesh below which the top modes are resolved fully
EXCITED_H2 = 64.0  # ... above which they are left to the dissipation
RESOLVED_STEPS_PER_MODE_PERIOD = 10.0  # from there up generalized-α steps are Newmark
# StepControl.low_speed_steps_per_mesh_period: the floor is steps_per_mesh_period up to
# f_max / f_mesh = LOW_SPEED_H1 and the low-speed value from LOW_SPEED_H2 on
LOW_SPEED_H1 = 36.0
LOW_SPEED_H2 = 48.0
#: Step operators (A⁻¹ and the damping and stiffness operators, 4 (3N + 9)² floats:
#: 14 kB with four planets) a Stepper keeps, the least recently used dropped first
OPERATOR_CACHE_SIZE = 128
#: Entries of the caches of step sizes and schemes (by speed level, by step; cleared
#: when full: with speed_quantum 0 every speed is a level)
STEP_CACHE_SIZE = 4096


def generalized_alpha(rho_inf: float) -> tuple[float, float, float, float]:
    """β, γ, α_m, α_f of generalized-α for a spectral radius ρ∞ at infinite frequency.

    Chung & Hulbert (1993), J. Appl. Mech. 60, 371-375, eq. (25):
    ``α_m = (2ρ∞ − 1) / (ρ∞ + 1)``, ``α_f = ρ∞ / (ρ∞ + 1)``, ``γ = 1/2 − α_m + α_f``,
    ``β = (1 − α_m + α_f)² / 4``: second order, unconditionally stable, with the least
    low-frequency dissipation for the chosen high-frequency one.
    """
    am = (2.0 * rho_inf - 1.0) / (rho_inf + 1.0)
    af = rho_inf / (rho_inf + 1.0)
    return 0.25 * (1.0 - am + af) ** 2, 0.5 - am + af, am, af


KERNELS = ("numba", "numpy")


#: Highest natural frequency a model may have to be stepped [Hz]. The time step follows
#: the highest mode (5 steps per period): at 1 MHz that is 5e6 steps per simulated
#: second, ~0.2 of real time at ~1 µs per step; the bundled gearboxes are at 1.1 to
#: 12.7 kHz. Every config value has its range, but their combinations (a 1e-9 kg m^2
#: inertia on a 10 m base radius behind 1e12 N/m) can reach 1e11 Hz, where even the
#: node's 0.1 ms warm-up step would take minutes.
MAX_NATURAL_FREQUENCY_HZ = 1e6


def _refuse_unsteppable(m: np.ndarray, k: np.ndarray, f_max: float) -> None:
    """ConfigError when the highest natural frequency ``f_max`` exceeds the limit."""
    if f_max <= MAX_NATURAL_FREQUENCY_HZ:
        return
    i = int(np.argmax(np.diag(k) / m))  # the stiffest DOF for its mass: the likely cause
    body = ("carrier", "ring", "sun")[i // 3] if i < 9 else "planet"
    dof = ("x", "y", "rotation")[i % 3]
    raise ConfigError(
        f"bodies.{body}",
        f"the highest natural frequency is {f_max:.3g} Hz, above "
        f"{MAX_NATURAL_FREQUENCY_HZ:g} Hz (the {body}'s {dof}: stiffness {k[i, i]:.3g} on "
        f"mass or inertia {m[i]:.3g}); the time step ({0.2 / f_max:.2g} s) could not keep "
        "up: give more mass or inertia, or lower the stiffnesses around it",
    )


class StepperError(RuntimeError):
    """The stepper failed (no convergence, non-finite state); call ``reset()``."""


@dataclass
class Snapshot:
    """Instantaneous values at the stepper's time (order: ``model.mesh_names``)."""

    t: float
    force: np.ndarray  # dynamic normal mesh force [N]
    deflection: np.ndarray  # normal mesh deflection [m]
    deflection_rate: np.ndarray  # [m/s]
    contact_length: np.ndarray  # [m]
    in_contact: np.ndarray  # bool


@dataclass
class WindowStats:
    """Statistics over the steps since the last reset of the window."""

    duration: float
    nstep: int
    max_force: np.ndarray
    min_force: np.ndarray
    mean_force: np.ndarray
    max_dlr: np.ndarray  # max of force / nominal static force of the errorless set
    min_dlr: np.ndarray  # at the torque of each step (NaN if never loaded)
    planet_share: np.ndarray  # (N,) mean sun-mesh force share, 1/N when perfect
    kgamma: float  # N * max share
    contact_loss: np.ndarray  # (2N,) bool: lost contact at least once
    mean_contact_ratio: np.ndarray  # mean contact length / (b / cos βb)
    mean_torque: float


class Stepper:
    """Streaming Newmark / fixed-point / contact integrator of one gear set.

    Parameters
    ----------
    model : Model
    geometry : {"varying", "constant"}
        Varying: centres moved by errors and deflections, pressure angles, engagement
        limits, planet spacing and mesh phases updated every step. Constant: the
        errorless, undeformed geometry (the classic model). A lumped model without
        tooth geometry always runs with constant geometry and constant stiffness.
    steps_per_mesh_period : int, optional
        Time steps per mesh period, at least: shorthand for the field of ``stepping``
        (which it replaces when given).
    kernel : {"numba", "numpy"}
        The compiled kernel, or the readable dense numpy reference.
    stepping : StepControl, optional
        Step control: scheme, step rule and error limit
        (:class:`~planetary_twin.dynamics.options.StepControl`).
    fixed_point : FixedPoint, optional
        Tolerance, relaxation and iteration limit of the fixed point of each step
        (:class:`~planetary_twin.dynamics.options.FixedPoint`); may be replaced
        between calls of ``advance``.
    recording : Recording, optional
        Which steps are kept for studies (:class:`~planetary_twin.dynamics.options.Recording`;
        :meth:`set_recording` changes it).
    """

    def __init__(
        self,
        model: Model,
        geometry: str = "varying",
        steps_per_mesh_period: int | None = None,
        kernel: str = "numba",
        *,
        stepping: StepControl | None = None,
        fixed_point: FixedPoint | None = None,
        recording: Recording | None = None,
    ):
        if geometry not in GEOMETRIES:
            raise ValueError(f"geometry must be one of {GEOMETRIES}, got {geometry!r}")
        if kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
        stepping = StepControl() if stepping is None else stepping
        fixed_point = FixedPoint() if fixed_point is None else fixed_point
        recording = Recording() if recording is None else recording
        for name, value, kind in (
            ("stepping", stepping, StepControl),
            ("fixed_point", fixed_point, FixedPoint),
            ("recording", recording, Recording),
        ):
            if not isinstance(value, kind):
                raise TypeError(f"{name} must be a {kind.__name__}, got {value!r}")
        if steps_per_mesh_period is not None:
            stepping = replace(stepping, steps_per_mesh_period=steps_per_mesh_period)
        self.model = model
        self.kernel = kernel
        self._stepping = stepping
        self.fixed_point = fixed_point
        self.recording = recording
        self.has_teeth = model.geometry is not None
        self.geometry = geometry if self.has_teeth else "constant"
        n = model.n_planets
        self._n = n
        self._m = mass_diagonal(model)
        self._kb = bearing_stiffness(model)
        self._kbar = mean_stiffness_matrix(model)
        self._a, self._b = rayleigh_coefficients(model)
        self._d = gyroscopic(model)
        self._l = centrifugal(model)
        self._k_mean = mean_mesh_stiffness(model)
        # highest natural frequency bounds the step when there is no mesh period
        lam = np.linalg.eigvals(self._kbar / self._m[:, None]).real
        self._f_max = math.sqrt(max(lam.max(), 1.0)) / (2 * math.pi)
        _refuse_unsteppable(self._m, self._kbar, self._f_max)
        self.params = p = mesh_params(model) if self.has_teeth else None
        flags = kernels.FLAG_TIME_VARYING_K if self.has_teeth else 0
        if self.geometry == "varying":
            flags |= kernels.FLAG_VARYING
        self._w_nominal, w_idx, line_cache = self._nominal_operator()
        tooth = {}  # the tooth data of the kernel's Gear (0 without teeth)
        if p is not None:
            tip = [math.sqrt(ra * ra - rb * rb) for ra, rb in zip(p.ra, p.rb)]
            tooth = dict(
                rb_sun=p.rb[0],
                rb_planet=p.rb[1],
                rb_ring=p.rb[2],
                pitch=p.pitch,
                width=p.width,
                tan_bb=p.tan_bb,
                flank_sun=p.flank_sun,
                flank_ring=p.flank_ring,
                k0_sun=p.k0[0],
                k0_ring=p.k0[1],
                tip_sun=tip[0],
                tip_planet=tip[1],
                tip_ring=tip[2],
            )
        tooth = {f: float(tooth.get(f, 0.0)) for f in _TOOTH_FIELDS}
        self._gear = kernels.Gear(
            flags=flags,
            n_planets=n,
            carrier_radius=float(model.base_radius["carrier"]),
            cos_bb=float(p.cos_bb if p is not None else model.cos_beta_b),
            error_radial=np.ascontiguousarray(model.error_radial, dtype=float),
            error_tangential=np.ascontiguousarray(model.error_tangential, dtype=float),
            separation=np.ascontiguousarray(model.separation, dtype=float),
            k_mean=np.ascontiguousarray(self._k_mean, dtype=float),
            w_idx=w_idx,
            line_cache=line_cache,
            m_diag=np.ascontiguousarray(self._m, dtype=float),
            faults=np.ascontiguousarray(
                fault_table(model) if p is not None else np.zeros((0, len(FAULT_COLUMNS)))
            ),
            **tooth,
        )
        # the compiled kernel or the numpy reference: the same signature
        self._run = (
            ReferenceKernel(model, p, self.geometry == "varying", self.has_teeth).run_steps
            if kernel == "numpy"
            else kernels.run_steps
        )
        self._rec = np.zeros((recording.capacity, 1 + model.ndof + 4 * n))
        # (dt, Ω_c): all that the effective matrix A depends on; the operators of the
        # last OPERATOR_CACHE_SIZE keys (the speed levels of StepControl.speed_quantum)
        self._op_key: tuple[float, float] | None = None
        self._op_cache: dict[tuple[float, float], tuple[np.ndarray, ...]] = {}
        self._ops: tuple[np.ndarray, ...] = ()  # those of _op_key
        # (Ω_c, torque): all that the external load depends on
        self._load_key: tuple[float, float] | None = None
        self.n_factorisations = 0  # inversions of A since construction
        # inputs of the cached kernels.Step
        self._step_key: tuple[float, float, float, FixedPoint, int] | None = None
        self._step_cache: kernels.Step | None = None
        # (β, γ, α_m, α_f) of the last Step
        self._last_scheme: tuple[float, float, float, float] | None = None
        self._entry = None  # the compiled run_steps for this stepper's argument types
        # time_step: the step of each speed level (the step control is fixed); time_step
        # and _step: (sun speed, dt, Ω_c, ω_sun, ω_ring, Ω_c of its level) of the last
        # sun speed (the node and the replay ask for each speed twice or more); the
        # width of a speed level in log ω and the error limit (both fixed with stepping)
        self._dt_levels: dict[float, float] = {}
        self._speed_last: tuple[float, float, float, float, float, float] | None = None
        quantum = float(stepping.speed_quantum)
        self._level_h = math.log1p(quantum) if quantum != 0.0 else 0.0
        self._error_limit = float(stepping.error_limit)
        # _step: the scheme of each step size, the load's parts (indices and per-Ω²
        # factors)
        self._schemes: dict[float, tuple[float, float, float, float]] = {}
        self._load_parts: tuple | None = None
        self._stats = np.zeros((2 * n, kernels.STAT_SIZE))
        self.reset()

    # ---------------------------------------------------------------- options
    @property
    def stepping(self) -> StepControl:
        """The step control, fixed at construction (the operators are cached on it)."""
        return self._stepping

    @property
    def step_control(self) -> str:
        """``"generalized-alpha"`` or ``"fixed"`` (``stepping.control``)."""
        return self.stepping.control

    @property
    def steps_per_mesh_period(self) -> int:
        """Least time steps per mesh period (``stepping.steps_per_mesh_period``)."""
        return self.stepping.steps_per_mesh_period

    @property
    def excited_steps_per_mesh_period(self) -> float:
        """Steps per mesh period where the mesh excites the top modes (``stepping``)."""
        return float(self.stepping.excited_steps_per_mesh_period)

    @property
    def rho_inf(self) -> float:
        """Spectral radius of generalized-α at infinite frequency (``stepping``)."""
        return float(self.stepping.rho_inf)

    # ------------------------------------------------------------------ state
    def reset(self, t: float = 0.0) -> None:
        """Forget the dynamic state; the next ``advance`` starts from the static solution.

        Parameters
        ----------
        t : float
            Model time to restart from [s].
        """
        self.x = np.zeros(self.model.ndof)
        self.v = np.zeros(self.model.ndof)
        self.acc = np.zeros(self.model.ndof)
        self._state = np.zeros(kernels.STATE_SIZE)  # clock and counters (kernels.STATE_*)
        self._state[kernels.STATE_T] = t
        self._state[kernels.STATE_PREPARE] = 1.0  # the Woodbury factors are not ready
        self._state[kernels.STATE_CONTRACTION] = 1.0  # contraction rate of the fixed point
        nm = 2 * self._n
        self._w_val = self._w_nominal.copy()  # structural vectors (varying: updated)
        self._w_ref = np.zeros((nm, 6))  # the kernel's Woodbury factors
        self._z_cols = np.zeros((nm, self.model.ndof))
        self._s_mat = np.zeros((nm, nm))
        self._hist = np.zeros((nm, 2))  # forces of the last two steps
        self._f_int = np.zeros(self.model.ndof)  # internal force (generalized-α)
        self._x_hist = np.zeros((2, self.model.ndof))  # earlier states (its predictor)
        self._work: kernels.Work | None = None  # the kernel's Work on these arrays (advance)
        self._t_target = t  # requested time; the model is at most a step behind
        self.status = "ok"
        self.message = ""
        self._initialised = False
        self._snap = np.zeros((2 * self._n, kernels.SNAP_SIZE))
        self._torque_time = 0.0
        self._window_t0 = t
        self.window_stats(reset=True)

    @property
    def t(self) -> float:
        """Model time [s]."""
        return float(self._state[kernels.STATE_T])

    @property
    def nstep(self) -> int:
        """Time steps taken since construction or the last reset."""
        return int(self._state[kernels.STATE_STEPS])

    @property
    def niter(self) -> int:
        """Fixed-point iterations (linear solves) since construction or the last reset."""
        return int(self._state[kernels.STATE_ITERATIONS])

    @property
    def n_woodbury_refreshes(self) -> int:
        """Preparations of the kernel's Woodbury factors since the last reset (the
        numpy reference solves densely and has none)."""
        return int(self._state[kernels.STATE_REFRESHES])

    @property
    def estimated_error(self) -> float:
        """Largest estimated local error of a step since the last window reset: the
        Zienkiewicz & Xie (1991) estimate ``(β − 1/6) dt² (a_{n+1} − a_n)`` of the
        DOFs, taken through each loaded mesh (``k_m |W_m · e|``) and divided by the
        nominal mesh force; 0 before any step."""
        return float(self._state[kernels.STATE_ERROR])

    def counters(self) -> dict[str, int]:
        """The work done: steps, iterations (linear solves), factorisations of the
        effective matrix A (since construction: A does not depend on the state) and
        refreshes of the Woodbury factors."""
        return {
            "steps": self.nstep,
            "iterations": self.niter,
            "factorisations": self.n_factorisations,
            "woodbury_refreshes": self.n_woodbury_refreshes,
        }

    @property
    def rigid_angles(self) -> tuple[float, float]:
        """Rigid-body angles of sun and ring relative to the carrier frame [rad]."""
        return float(self._state[kernels.STATE_THETA_SUN]), float(
            self._state[kernels.STATE_THETA_RING]
        )

    def scheme_at(self, dt: float) -> tuple[float, float, float, float]:
        """(β, γ, α_m, α_f) used for a step dt.

        ``"fixed"``: Newmark's average acceleration. ``"generalized-alpha"``: the
        same where the step resolves the highest mode with at least
        ``RESOLVED_STEPS_PER_MODE_PERIOD`` steps (nothing to damp there, and a Newmark
        step is cheaper), generalized-α with ``rho_inf`` where it does not; with
        ``StepControl.fox_goodwin_steps_per_mode_period`` q set, Fox-Goodwin's
        (β = 1/12, γ = 1/2) where the step resolves it with at least q.
        """
        fg = self.stepping.fox_goodwin_steps_per_mode_period
        if (
            self.step_control == "generalized-alpha"
            and fg > 0.0
            and dt * self._f_max * fg <= 1.0 + 1e-9
        ):
            return (FOX_GOODWIN_BETA, kernels.NEWMARK_GAMMA, 0.0, 0.0)
        if self.step_control == "generalized-alpha" and (
            dt * self._f_max * RESOLVED_STEPS_PER_MODE_PERIOD > 1.0
        ):
            return generalized_alpha(self.rho_inf)
        return (kernels.NEWMARK_BETA, kernels.NEWMARK_GAMMA, 0.0, 0.0)

    @property
    def scheme(self) -> str:
        """The scheme of the last ``advance``: ``"newmark"``, ``"generalized-alpha"`` or
        ``"fox-goodwin"`` (``""`` before any)."""
        if self._last_scheme is None:
            return ""
        if self._last_scheme[0] == FOX_GOODWIN_BETA:
            return "fox-goodwin"
        return "newmark" if self._last_scheme[2:] == (0.0, 0.0) else "generalized-alpha"

    def steps_per_period(self, sun_speed: float) -> float:
        """Steps per mesh period of generalized-α at a sun speed (the step rule).

        With ``h = f_max / f_mesh`` (the harmonic order of the mesh frequency that
        reaches the highest mode group): ``S = max(steps_per_mesh_period,
        min(excited_steps_per_mesh_period, EXCITED_STEPS_PER_MODE_PERIOD h) w(h))``,
        ``w = 1`` for ``h <= EXCITED_H1``, falling linearly in ``log h`` to 0 at
        ``EXCITED_H2``. Below ``EXCITED_H1`` the mesh harmonics excite the top modes
        (up to 12.7 kHz on the default gearbox) strongly and the step resolves them;
        above ``EXCITED_H2`` (low speed) their response to the weak high harmonics
        stays below 1 % of the force and generalized-α damps them instead. See
        docs/dynamics.md for the measurements behind the constants.

        With ``StepControl.fox_goodwin_steps_per_mode_period`` q set:
        ``S_fg = max(steps_per_mesh_period, q h)`` where it is at most S (those steps are
        Fox-Goodwin's, :meth:`scheme_at`); continuous in the speed as S is.

        With ``StepControl.low_speed_steps_per_mesh_period`` S_low set, the floor
        ``steps_per_mesh_period`` above is ``S_low`` from ``h = LOW_SPEED_H2`` on (low
        speed), falling to it linearly in ``log h`` from ``h = LOW_SPEED_H1``; continuous
        in the speed too.
        """
        f = self.model.mesh_frequency(sun_speed) if self.has_teeth else None
        if not f:
            return math.inf
        h = self._f_max / f
        w = min(max(math.log(EXCITED_H2 / h) / math.log(EXCITED_H2 / EXCITED_H1), 0.0), 1.0)
        band = min(self.excited_steps_per_mesh_period, EXCITED_STEPS_PER_MODE_PERIOD * h)
        floor = float(self.steps_per_mesh_period)
        low = self.stepping.low_speed_steps_per_mesh_period
        if low > 0.0 and h > LOW_SPEED_H1:
            u = min(math.log(h / LOW_SPEED_H1) / math.log(LOW_SPEED_H2 / LOW_SPEED_H1), 1.0)
            floor -= (floor - low) * u
        rule = max(floor, band * w)
        fg = self.stepping.fox_goodwin_steps_per_mode_period
        if fg > 0.0:
            return min(rule, max(floor, fg * h))
        return rule

    def speed_level(self, sun_speed: float) -> float:
        """The sun speed [rad/s] whose time step and operator A a step at ``sun_speed``
        uses: ``sun_speed`` itself, or its level of ``StepControl.speed_quantum``."""
        h = self._level_h  # log1p(speed_quantum), 0 for the exact speed
        if h == 0.0 or sun_speed <= 0.0:
            return sun_speed
        return math.exp(h * round(math.log(sun_speed) / h))

    def time_step(self, sun_speed: float) -> float:
        """Target time step at a sun speed [s] (see ``step_control``; the step of its
        :meth:`speed_level`)."""
        last = self._speed_last
        if last is not None and last[0] == sun_speed:
            return last[1]
        return self._speed_entry(sun_speed)[1]

    def _speed_entry(self, sun_speed: float) -> tuple[float, float, float, float, float, float]:
        """``(sun_speed, dt, Ω_c, ω_sun, ω_ring, Ω_c of its level)`` at a sun speed: the
        time step of its level and the speeds of ``model.speeds`` (ω relative to the
        carrier), kept for the last sun speed."""
        level = self.speed_level(sun_speed)
        dt = self._dt_levels.get(level)
        if dt is None:
            if len(self._dt_levels) >= STEP_CACHE_SIZE:  # exact speeds (quantum 0)
                self._dt_levels.clear()
            dt = self._dt_levels[level] = self._time_step(level)
        omega_c, w_sun, w_ring = self.model.speeds(sun_speed)
        omega_level = omega_c if level == sun_speed else self.model.speeds(level)[0]
        entry = self._speed_last = (sun_speed, dt, omega_c, w_sun, w_ring, omega_level)
        return entry

    def _time_step(self, sun_speed: float) -> float:
        f = self.model.mesh_frequency(sun_speed) if self.has_teeth else None
        dt = 1.0 / (f * self.steps_per_mesh_period) if f else math.inf
        max_step = float(self.stepping.max_step)
        if self.step_control == "generalized-alpha" and self.has_teeth:
            if not f:
                return max_step
            return min(1.0 / (f * self.steps_per_period(sun_speed)), max_step)
        per_mode = float(self.stepping.steps_per_mode_period)
        if per_mode > 0:
            dt = min(dt, 1.0 / (per_mode * self._f_max))
        elif not self.has_teeth:
            dt = min(dt, 5.0 / (self._f_max * self.steps_per_mesh_period))
        return dt

    # --------------------------------------------------------------- stepping
    def advance(self, interval: float, sun_speed: float, torque: float) -> None:
        """Advance the model time by ``interval`` under constant input speed and torque.

        The steps have the size of :meth:`time_step`; the model time ``t`` stays
        within one step behind the requested time, and the remainder is simulated by
        later calls, so the result does not depend on how an interval is cut into
        calls.

        Parameters
        ----------
        interval : float
            Model time to simulate [s], >= 0.
        sun_speed : float
            Absolute sun (input shaft) speed [rad/s], >= 0.
        torque : float
            Input torque on the sun [N m], >= 0.

        Raises
        ------
        ValueError
            Non-finite or negative inputs.
        StepperError
            The stepper failed (now or earlier, until ``reset``); see ``message``.
        """
        if not (  # plain floats (the node, the replay): one chained test; NaN fails it
            interval.__class__ is float
            and sun_speed.__class__ is float
            and torque.__class__ is float
            and 0.0 <= interval < math.inf
            and 0.0 <= sun_speed < math.inf
            and 0.0 <= torque < math.inf
        ):
            for name, value in (
                ("interval", interval),
                ("sun_speed", sun_speed),
                ("torque", torque),
            ):
                if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                    raise ValueError(
                        f"{name} must be a finite, non-negative number, got {value!r}"
                    )
        if interval == 0:
            return
        if self.status != "ok":
            raise StepperError(f"the stepper has failed ({self.message}); call reset()")
        if not self._initialised:
            self._initialise(float(torque), self.model.speeds(float(sun_speed))[0])
        # Fixed steps of the target size; what is left of the interval (less than a
        # step) carries into the next call, so cutting an interval into several calls
        # does not change the result. Without any time scale (no mesh period, no mode
        # bound) the interval is one step.
        self._t_target += interval
        dt = self.time_step(sun_speed)
        if math.isinf(dt):
            dt = self._t_target - self.t
        nsteps = int(math.floor((self._t_target - self.t) / dt + 1e-9))
        if nsteps <= 0:
            return
        step = self._step(dt, float(sun_speed), float(torque))
        work = self._work
        if (
            work is None
            or work.x is not self.x
            or work.v is not self.v
            or work.acc is not self.acc
            or work.rec is not self._rec
        ):
            work = self._work = kernels.Work(
                self._state,
                self.x,
                self.v,
                self.acc,
                self._w_val,
                self._w_ref,
                self._z_cols,
                self._s_mat,
                self._hist,
                self._stats,
                self._snap,
                self._rec,
                self._f_int,
                self._x_hist,
            )
        args = (nsteps, self._gear, step, work)
        if self._entry is not None:
            code = self._entry(*args)
        else:
            code = self._run(*args)
            if self._run is kernels.run_steps and kernels.HAVE_NUMBA:
                self._entry = kernels.compiled_entry(kernels.run_steps, args)
        if code:
            self.status = "failed"
            self.message = {
                kernels.FAIL_CONVERGENCE: f"the fixed-point iteration did not converge in "
                f"{self.fixed_point.max_iter} iterations at t = {self.t:.6f} s",
                kernels.FAIL_NONFINITE: f"the state became non-finite at t = {self.t:.6f} s",
            }[code]
            raise StepperError(self.message)
        self._torque_time += torque * nsteps * dt
        error_limit = self._error_limit
        if error_limit < math.inf and self.estimated_error > error_limit:
            err = self.estimated_error
            self.status = "failed"
            self.message = (
                f"step control {self.step_control!r} cannot follow these inputs: "
                f"estimated local error {err:.3g} of the nominal mesh force exceeds "
                f"error_limit {error_limit:g} at t = {self.t:.6f} s "
                f"(sun speed {sun_speed * 30 / math.pi:.6g} rpm, step {dt:.3g} s); "
                f"use step_control='fixed' or more steps_per_mesh_period"
            )
            raise StepperError(self.message)

    def _step(self, dt: float, sun_speed: float, torque: float) -> kernels.Step:
        """The kernel's :class:`~planetary_twin.dynamics.kernels.Step`, cached on its inputs (the
        node calls ``advance`` at 100 Hz with inputs that rarely change)."""
        fp = self.fixed_point
        key = (dt, sun_speed, torque, fp, self.recording.every)
        if key == self._step_key and self._step_cache is not None:
            return self._step_cache
        speeds = self._speed_last  # the step and A follow the speed's level
        if speeds is None or speeds[0] != sun_speed:
            speeds = self._speed_entry(sun_speed)
        omega_c, w_sun, w_ring, omega_level = speeds[2:]
        a_mat, a_inv_t, c_tot_t, k_lin_t = self._operator(dt, omega_level)
        f_ext = self._load(omega_c, torque)
        tol_force = max(fp.tol * self.model.nominal_mesh_force(max(torque, 1e-9)), 1e-6)
        inv_nominal = 1.0 / self.model.nominal_mesh_force(torque) if torque > 0 else 0.0
        scheme = self._schemes.get(dt)
        if scheme is None:
            if len(self._schemes) >= STEP_CACHE_SIZE:
                self._schemes.clear()
            scheme = self._schemes[dt] = self.scheme_at(dt)
        beta, gamma, alpha_m, alpha_f = scheme
        if scheme != self._last_scheme:
            if alpha_m or alpha_f:  # (re)entering generalized-α: its carried state is stale
                self._state[kernels.STATE_F_INT] = 0.0
                self._state[kernels.STATE_X_HIST] = 0.0
            self._last_scheme = scheme
        self._step_cache = kernels.Step(  # by position, in the order of its fields
            float(dt),  # dt
            beta,
            gamma,
            alpha_m,
            alpha_f,
            float(w_sun),
            float(w_ring),
            a_mat,
            a_inv_t,
            c_tot_t,
            k_lin_t,
            f_ext,
            float(tol_force),
            float(fp.relaxation),
            int(fp.max_iter),
            float(inv_nominal),
            self.recording.every,
        )
        self._step_key = key
        return self._step_cache

    def _initialise(self, torque: float, omega_c: float) -> None:
        if torque > 0:
            self.x = solve_static(self.model, torque, carrier_speed=omega_c).x.copy()
        self._initialised = True

    def _operator(self, dt: float, omega_c: float):
        """A (mass, damping, gyroscopic, bearings, centrifugal softening: all but the
        meshes), its inverse transposed and the damping operator transposed, cached
        on exactly what they depend on: the step and the carrier speed (the last
        OPERATOR_CACHE_SIZE of them)."""
        key = (dt, omega_c)
        if key == self._op_key:
            return self._ops
        ops = self._op_cache.pop(key, None)
        if ops is None:
            ops = self._build_operator(dt, omega_c)
            if len(self._op_cache) >= OPERATOR_CACHE_SIZE:  # the least recently used
                del self._op_cache[next(iter(self._op_cache))]
        self._op_cache[key] = self._ops = ops  # (re)inserted: the most recently used
        self._state[kernels.STATE_PREPARE] = 1.0  # the Woodbury factors depend on A
        self._op_key = key
        return ops

    def _build_operator(self, dt: float, omega_c: float) -> tuple[np.ndarray, ...]:
        """The operators of :meth:`_operator`, built (one inversion of A)."""
        b, g, am, af = self.scheme_at(dt)
        c_tot = self._a * np.diag(self._m) + self._b * self._kbar
        k_eff = self._kb.copy()
        if omega_c:
            c_tot = c_tot + 2 * omega_c * self._d
            k_eff -= omega_c**2 * self._l
        if am == 0.0 and af == 0.0:  # Newmark
            a_mat = k_eff + np.diag(self._m) / (b * dt * dt) + g / (b * dt) * c_tot
        else:  # generalized-α, divided by 1 − α_f (see kernels.Step)
            mass = (1.0 - am) / (1.0 - af) / (b * dt * dt)
            a_mat = k_eff + mass * np.diag(self._m) + g / (b * dt) * c_tot
        self.n_factorisations += 1
        return (
            a_mat,
            np.ascontiguousarray(np.linalg.inv(a_mat).T),
            np.ascontiguousarray(c_tot.T),
            np.ascontiguousarray(k_eff.T),
        )

    def _load(self, omega_c: float, torque: float) -> np.ndarray:
        """External load: input torque and centrifugal forcing, cached on (Ω_c, T)."""
        key = (omega_c, torque)
        if key != self._load_key:
            self._f_ext = self._load_vector(omega_c, torque)
            self._load_key = key
        return self._f_ext

    def _load_vector(self, omega_c: float, torque: float) -> np.ndarray:
        """``torque_vector + centrifugal_forcing`` (model.matrices), the same floats
        bit for bit (each entry the same operations), without their Python loop."""
        parts = self._load_parts
        if parts is None:
            model = self.model
            rc = model.base_radius["carrier"]
            planets = tuple(  # (index of x, R_C + e_x, e_y) as Python floats
                (body_index("planet", j), float(rc + ex), float(ey))
                for j, (ex, ey) in enumerate(zip(model.error_radial, model.error_tangential))
            )
            parts = self._load_parts = (body_index("sun") + 2, planets, model.ndof)
        i_sun, planets, ndof = parts
        f = np.zeros(ndof)
        if omega_c:  # torque_vector(T) + centrifugal_forcing(Ω_c): 0 + x where one is 0
            w2 = omega_c**2 * self.model.mass["planet"]
            f[i_sun] = torque + 0.0
            for p, bx, ey in planets:
                f[p] = 0.0 + w2 * bx
                f[p + 1] = 0.0 + w2 * ey
        else:
            f[i_sun] = torque
        return f

    def _nominal_operator(self):
        """Sparse rows of the errorless structural vectors
        (:func:`~planetary_twin.model.matrices.mesh_vector_rows`) and the constant line
        data of the kernel (``kernels.LC_*``)."""
        n = self._n
        model = self.model
        w_val, w_idx = mesh_vector_rows(model)
        cache = np.zeros((2 * n, kernels.LC_SIZE))
        sun_xy, ring_xy, px, py, _ = planet_centres(model, None, with_errors=False)
        for m in range(2 * n):
            j = m % n
            cache[m, kernels.LC_COS_PSI] = math.cos(model.psi[j])
            cache[m, kernels.LC_SIN_PSI] = math.sin(model.psi[j])
            if self.params is not None:
                internal = m >= n
                c = ring_xy if internal else sun_xy
                k = 2 if internal else 0
                out = line_geometry(
                    internal,
                    c[0],
                    c[1],
                    px[j],
                    py[j],
                    self.params.rb[k],
                    self.params.rb[1],
                    self.params.ra[k],
                    self.params.ra[1],
                )
                cache[m, : kernels.LC_COS_PSI] = (
                    out[0],
                    out[2],
                    out[3],
                    out[4],
                    math.cos(out[0]),
                    math.sin(out[0]),
                )
        return w_val, w_idx, cache

    # ---------------------------------------------------------------- outputs
    def snapshot(self) -> Snapshot:
        """Instantaneous mesh values at the current model time."""
        s = self._snap.T.copy()  # one copy; its rows are contiguous
        force = s[kernels.SNAP_FORCE]
        return Snapshot(
            self.t,
            force,
            s[kernels.SNAP_DEFLECTION],
            s[kernels.SNAP_RATE],
            s[kernels.SNAP_LENGTH],
            force > 0,
        )

    def window_stats(self, reset: bool = True) -> WindowStats:
        """Statistics since the last window reset (max/min force and DLR, shares, Kγ).

        Parameters
        ----------
        reset : bool
            Start a new window after reading this one.
        """
        n = self._n
        s = self._stats
        count = int(s[0, kernels.STAT_COUNT])
        duration = self.t - self._window_t0
        mean_torque = self._torque_time / duration if duration > 0 else 0.0
        if count:
            mean = s[:, kernels.STAT_SUM_FORCE] / count
            total = mean[:n].sum()
            share = mean[:n] / total if total > 0 else np.full(n, np.nan)
            loaded = np.isfinite(s[:, kernels.STAT_MAX_DLR])
            max_dlr = np.where(loaded, s[:, kernels.STAT_MAX_DLR], np.nan)
            min_dlr = np.where(loaded, s[:, kernels.STAT_MIN_DLR], np.nan)
            width = self.params.width / self.params.cos_bb if self.params else np.nan
            out = WindowStats(
                duration,
                count,
                s[:, kernels.STAT_MAX_FORCE].copy(),
                s[:, kernels.STAT_MIN_FORCE].copy(),
                mean,
                max_dlr,
                min_dlr,
                share,
                float(n * np.max(share)),
                s[:, kernels.STAT_LOSS] > 0,
                s[:, kernels.STAT_SUM_LENGTH] / count / width,
                mean_torque,
            )
        else:
            nan = np.full(2 * n, np.nan)
            out = WindowStats(
                0.0,
                0,
                nan,
                nan,
                nan,
                nan,
                nan,
                np.full(n, np.nan),
                math.nan,
                np.zeros(2 * n, bool),
                nan,
                0.0,
            )
        if reset:
            s[:, kernels.STAT_MAX_FORCE] = s[:, kernels.STAT_MAX_DLR] = -np.inf
            s[:, kernels.STAT_MIN_FORCE] = s[:, kernels.STAT_MIN_DLR] = np.inf
            for c in (
                kernels.STAT_SUM_FORCE,
                kernels.STAT_SUM_LENGTH,
                kernels.STAT_LOSS,
                kernels.STAT_COUNT,
            ):
                s[:, c] = 0.0
            self._window_t0 = self.t
            self._torque_time = 0.0
            self._state[kernels.STATE_ERROR] = 0.0
        return out

    def set_planet_errors(self, radial: np.ndarray, tangential: np.ndarray) -> None:
        """Replace the planet position errors of the running twin (a calibration adopted).

        The model's errors and the initial separations they cause (Eq. 8) change in place,
        so everything holding the model (the pipeline, the life monitor) follows; the
        kernel's copies and the caches of the load are refreshed. The dynamic state is
        kept: the twin settles to the new errors in a transient, as the machine would.

        Parameters
        ----------
        radial, tangential : array (N,)
            New errors [m].
        """
        from planetary_twin.model.rigid_motion import initial_separations

        n = self.model.n_planets
        er = np.array(radial, dtype=float).reshape(-1)
        et = np.array(tangential, dtype=float).reshape(-1)
        if er.size != n or et.size != n or not (np.isfinite(er).all() and np.isfinite(et).all()):
            raise ValueError(f"planet errors must be {n} finite values each [m]")
        self.model.error_radial = er
        self.model.error_tangential = et
        self.model.separation = initial_separations(self.model)
        for field, value in (
            ("error_radial", er),
            ("error_tangential", et),
            ("separation", self.model.separation),
        ):
            np.copyto(getattr(self._gear, field), value)
        self._load_key = None  # centrifugal forcing holds the errors
        self._load_parts = None
        self._step_key = None
        self._state[kernels.STATE_PREPARE] = 1.0  # refactor once: cheap, and no stale data

    def set_recording(self, every: int, capacity: int) -> None:
        """Record every ``every``-th step into a new buffer of ``capacity`` rows (0: off);
        what was recorded and not read is dropped."""
        if not (isinstance(every, int) and every >= 0 and isinstance(capacity, int)):
            raise ValueError(f"record every / capacity must be integers >= 0, got {every!r}")
        self.recording = Recording(every, max(capacity, 0))
        self._rec = np.zeros((self.recording.capacity, 1 + self.model.ndof + 4 * self._n))
        self._state[kernels.STATE_RECORDS] = 0

    def record_rows(self, clear: bool = True) -> np.ndarray:
        """The recorded rows as a view (no copy), ``[t, x (ndof), force (2N), contact
        length (2N)]`` each (``kernels.REC_*``); valid until the next ``advance``."""
        rows = self._rec[: int(self._state[kernels.STATE_RECORDS])]
        if clear:
            self._state[kernels.STATE_RECORDS] = 0
        return rows

    def records(self, clear: bool = True) -> dict[str, np.ndarray]:
        """Recorded steps (see ``Recording``): t, x, force, contact_length."""
        r = int(self._state[kernels.STATE_RECORDS])
        nd, nm = self.model.ndof, 2 * self._n
        rec = self._rec[:r]
        out = {
            "t": rec[:, 0].copy(),
            "x": rec[:, 1 : 1 + nd].copy(),
            "force": rec[:, 1 + nd : 1 + nd + nm].copy(),
            "contact_length": rec[:, 1 + nd + nm :].copy(),
        }
        if clear:
            self._state[kernels.STATE_RECORDS] = 0
        return out
