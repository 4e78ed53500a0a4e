"""The compiled hot loop: Newmark steps with the fixed-point geometry/contact update.

One call advances many steps. The linear algebra uses the structure of the
problem: the effective matrix is ``A + Σ_m k_m W_m W_mᵀ`` where ``A`` (mass, damping,
gyroscopic, bearings, centrifugal) is fixed for a given speed and step, and each
mesh adds a rank-one term whose vector has six non-zeros. With ``A⁻¹`` prepared by
the caller, a solve is a 2N x 2N capacitance system (Woodbury) instead of a dense
(3N + 9)² factorisation. :mod:`planetary_twin.dynamics.reference` is the plain numpy version
of the same step with the same signature, used as the reference and as the benchmark
baseline.

The interface is named: ``run_steps(nsteps, gear, step, work)`` with

- :class:`Gear`: the constant data of the gear set and geometry mode;
- :class:`Step`: what is fixed over one call (step size, speeds, operator, load,
  tolerances);
- :class:`Work`: the mutable state that persists across calls (DOFs, counters in
  ``state`` indexed by the ``STATE_*`` constants, window statistics ``stats``
  (``STAT_*`` columns), the snapshot ``snap`` (``SNAP_*`` columns), the record buffer
  ``rec`` (``REC_*`` layout) and the frozen Woodbury factors).

Without numba the same functions run as (slow) Python.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from planetary_twin.model import matrices, mesh

try:  # pragma: no cover - exercised when numba is installed
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

    def _no_jit(*args, **kwargs):
        """Stand-in for numba.njit: return the function unchanged."""
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

    njit = _no_jit


__all__ = [
    "run_steps",
    "peak_between",
    "Gear",
    "Step",
    "Work",
    "HAVE_NUMBA",
    "NEWMARK_BETA",
    "NEWMARK_GAMMA",
    "FLAG_VARYING",
    "FLAG_TIME_VARYING_K",
    "OK",
    "FAIL_CONVERGENCE",
    "FAIL_NONFINITE",
]

# No fastmath: with reassociation the compiled code, hence the last bits of the
# results, differed between a fresh compile and the cached one (measured: 1e-10
# relative after 0.9 s of simulation), and replays must give the same output for the
# same input. It was worth about 10 % of the step time.

REFRESH = 64  # steps between refreshes of the frozen Woodbury factors
# iterations of one step after which the mesh stiffness (contact lengths) is frozen at
# its last evaluation for the rest of that step (varying geometry): a spur tooth enters
# the zone with its whole face width, so k jumps with the deflection and the iterate
# can cycle between 'pair in contact' and 'not'. The W_m keep following the iterate.
FREEZE_K_AFTER = 16
ERROR_WARMUP = 16  # steps after a reset without the local error estimate
NEWMARK_BETA = 0.25
NEWMARK_GAMMA = 0.5
FLAG_VARYING = 1  # geometry follows the centres
FLAG_TIME_VARYING_K = 2  # contact-line stiffness (else constant mean stiffness)

# return codes of run_steps
OK = 0
FAIL_CONVERGENCE = 1  # the fixed point did not converge in max_iter iterations
FAIL_NONFINITE = 2  # the state became non-finite

# Work.state: counters and the clock, persisting across calls
STATE_T = 0  # model time [s]
STATE_THETA_SUN = 1  # rigid-body angle of the sun relative to the carrier [rad]
STATE_THETA_RING = 2  # same for the ring
STATE_ITERATIONS = 3  # fixed-point iterations (linear solves)
STATE_STEPS = 4  # time steps
STATE_RECORDS = 5  # rows filled in Work.rec
STATE_HISTORY = 6  # steps in Work.hist (0, 1, 2: the parabolic peak needs 2)
STATE_REFRESHES = 7  # preparations of the Woodbury factors (Z = A⁻¹ W, S = Wᵀ Z)
STATE_PREPARE = 8  # non-zero: prepare the Woodbury factors first (A changed)
STATE_CONTRACTION = 9  # estimated contraction rate of the fixed point
STATE_ERROR = 10  # max estimated local error (mesh force / nominal) since the window reset
STATE_F_INT = 11  # non-zero: Work.f_int holds the mesh force of the current state
STATE_X_HIST = 12  # states in Work.x_hist (generalized-α predictor)
STATE_SIZE = 13

# Work.stats columns, per mesh (row); STAT_COUNT is kept in row 0 only
STAT_MAX_FORCE = 0
STAT_MIN_FORCE = 1
STAT_SUM_FORCE = 2
STAT_SUM_LENGTH = 3  # sum of contact lengths
STAT_LOSS = 4  # steps with force <= 0
STAT_COUNT = 5  # steps in the window
STAT_MAX_DLR = 6  # max of force / nominal force at the step's torque
STAT_MIN_DLR = 7
STAT_SIZE = 8

# Work.snap columns, per mesh: values of the last step
SNAP_FORCE = 0
SNAP_DEFLECTION = 1
SNAP_RATE = 2  # deflection rate
SNAP_LENGTH = 3  # contact length
SNAP_SIZE = 4

# Gear.line_cache columns, per mesh: the constant (errorless, undeformed) line data
LC_PHI = 0  # tangent-point angle of the line of action
LC_LINE = 1  # length of the line of action between the tangent points
LC_S_START = 2  # active zone on the line
LC_S_END = 3
LC_COS_PHI = 4
LC_SIN_PHI = 5
LC_COS_PSI = 6  # position angle of the mesh's planet
LC_SIN_PSI = 7
LC_SIZE = 8

# Work.rec rows: [t, x (ndof), force (2N), contact length (2N)]
REC_T = 0
REC_X = 1


class Gear(NamedTuple):
    """Constant data of a gear set for the kernel (SI; fixed for a Stepper).

    The tooth fields are 0 for a lumped model without teeth (``flags`` has no
    ``FLAG_TIME_VARYING_K`` then). ``tip_*`` is ``sqrt(ra² − rb²)``.
    """

    flags: int
    n_planets: int
    carrier_radius: float  # planet centre radius
    rb_sun: float
    rb_planet: float
    rb_ring: float
    pitch: float  # transverse base pitch
    width: float  # face width
    tan_bb: float
    cos_bb: float
    flank_sun: float  # flank phases ε_S, ε_R
    flank_ring: float
    k0_sun: float  # stiffness per unit contact length
    k0_ring: float
    tip_sun: float
    tip_planet: float
    tip_ring: float
    error_radial: np.ndarray  # (N,) planet centre errors
    error_tangential: np.ndarray  # (N,)
    separation: np.ndarray  # (2N,) initial separations δe
    k_mean: np.ndarray  # (2N,) mean mesh stiffness (lumped: the stiffness)
    w_idx: np.ndarray  # (2N, 6) DOF indices of the structural vectors' non-zeros
    line_cache: np.ndarray  # (2N, LC_SIZE)
    m_diag: np.ndarray  # (ndof,) mass diagonal
    faults: np.ndarray  # (n_faults, len(mesh.FAULT_COLUMNS)) tooth faults (0 rows: none)


class Step(NamedTuple):
    """What is fixed over one call of ``run_steps`` (SI).

    The scheme is generalized-α (Chung & Hulbert 1993): equilibrium at
    ``t_{n+1-α_f}`` with the inertia at ``n+1-α_m`` and Newmark's ``β``, ``γ`` for the
    updates. ``α_m = α_f = 0``, ``β = 1/4``, ``γ = 1/2`` is Newmark's average
    acceleration (then ``k_lin_t`` is not used). ``a_mat`` is then
    ``K_lin + (1 − α_m) / ((1 − α_f) β dt²) M + γ / (β dt) C``: the equation is divided
    by ``1 − α_f`` so that the meshes enter with their own stiffness.
    """

    dt: float  # step size
    beta: float
    gamma: float
    alpha_m: float
    alpha_f: float
    w_sun: float  # sun speed relative to the carrier [rad/s]
    w_ring: float  # ring speed relative to the carrier
    a_mat: np.ndarray  # effective matrix A without the meshes (the dense reference)
    a_inv_t: np.ndarray  # (A⁻¹)ᵀ, C-contiguous (the Woodbury kernel)
    c_tot_t: np.ndarray  # (C + 2 Ω_c D)ᵀ, C-contiguous
    k_lin_t: np.ndarray  # (K_b − Ω_c² L)ᵀ, the linear stiffness (generalized-α only)
    f_ext: np.ndarray  # external load (torque, centrifugal)
    tol_force: float  # fixed-point tolerance on the mesh forces [N]
    relaxation: float  # relaxation factor (halved after 8 iterations)
    max_iter: int
    inv_nominal: float  # 1 / nominal mesh force at this torque, 0 when unloaded
    record_every: int  # keep every n-th step in Work.rec; 0: none


class Work(NamedTuple):
    """The mutable state of the kernel, persisting across calls."""

    state: np.ndarray  # (STATE_SIZE,) clock and counters
    x: np.ndarray  # (ndof,) DOFs
    v: np.ndarray  # (ndof,) their rates
    acc: np.ndarray  # (ndof,) and accelerations
    w_val: np.ndarray  # (2N, 6) structural vectors at the last evaluation
    w_ref: np.ndarray  # (2N, 6) the vectors the Woodbury factors belong to
    z_cols: np.ndarray  # (2N, ndof) Z_m = A⁻¹ W_m
    s_mat: np.ndarray  # (2N, 2N) S_ab = W_a · Z_b
    hist: np.ndarray  # (2N, 2) mesh forces of the last two steps
    stats: np.ndarray  # (2N, STAT_SIZE) window statistics
    snap: np.ndarray  # (2N, SNAP_SIZE) snapshot of the last step
    rec: np.ndarray  # (capacity, 1 + ndof + 4N) record buffer
    f_int: np.ndarray  # (ndof,) mesh part Σ F_m W_m of the last internal force (gen.-α)
    x_hist: np.ndarray  # (2, ndof) the two states before x (generalized-α predictor)


_contact_length = njit(cache=True)(mesh.contact_length)
_faulty_length = njit(cache=True)(mesh.faulty_length)


@njit(cache=True)
def _contact_length_of(s0, pitch, inv_pitch, span, inv_tan, s_start, s_end, width, cos_bb):
    """:func:`planetary_twin.model.mesh.contact_length` with its constants of the gear set
    (``span = width tan βb``, ``inv_pitch = 1 / pitch``, ``inv_tan = 1 / tan βb`` or 0)
    given: the same operations on the same values, so the same float bit for bit
    (test_kernels asserts it), without two divisions per mesh and evaluation."""
    k_lo = math.ceil((s_start - span - s0) * inv_pitch)
    k_hi = math.floor((s_end - s0) * inv_pitch)
    total = 0.0
    if span > 0.0:
        for k in range(k_lo, k_hi + 1):
            s = s0 + k * pitch
            z_lo = max(0.0, (s_start - s) * inv_tan)
            z_hi = min(width, (s_end - s) * inv_tan)
            # + 0.0 where the line is outside (total >= +0.0 stays as it is): no branch
            total += max(z_hi - z_lo, 0.0)
        return total / cos_bb
    for k in range(k_lo, k_hi + 1):
        s = s0 + k * pitch
        if s_start <= s < s_end:
            total += width
    return total


@njit(cache=True)
def _fault_reduction(faults, side, planet, s0, pitch, s_start, s_end, width, tan_bb, cos_bb):
    """:func:`planetary_twin.model.mesh.fault_reduction`, compiled (the same loop)."""
    red = 0.0
    for r in range(faults.shape[0]):
        if faults[r, 0] != side:
            continue
        pl = faults[r, 1]
        if pl >= 0 and pl != planet:
            continue
        red += faults[r, 6] * _faulty_length(
            s0,
            pitch,
            s_start,
            s_end,
            width,
            tan_bb,
            cos_bb,
            int(faults[r, 2]),
            int(faults[r, 3]),
            int(faults[r, 4]),
            int(faults[r, 5]),
            faults[r, 7],
            faults[r, 8],
        )
    return red


_line_position = njit(cache=True)(mesh.line_position)
_mesh_vector_entries = njit(cache=True)(matrices.mesh_vector_entries)


@njit(cache=True)
def _geometry(x, th_s, th_r, g, w_val, kstiff, length):
    """Mesh stiffness, contact length and (varying geometry) structural vectors at x.

    ``g`` is the :class:`Gear`. Its ``line_cache`` holds the constant geometry and the
    planets' cos ψ_j, sin ψ_j. The varying branch is :func:`mesh.line_geometry` with
    the trigonometry done by vector algebra (one sqrt for the distance, one for
    sin α', a series for the small angle).
    """
    rb_s, rb_p, rb_r = g.rb_sun, g.rb_planet, g.rb_ring
    cb = g.cos_bb
    rc = g.carrier_radius
    lc = g.line_cache
    n = g.n_planets
    varying = (g.flags & FLAG_VARYING) != 0
    tvk = (g.flags & FLAG_TIME_VARYING_K) != 0
    pitch = g.pitch
    width = g.width
    span = width * g.tan_bb  # contact_length's constants, as it computes them
    inv_pitch = 1.0 / pitch if tvk else 0.0
    inv_tan = 1.0 / g.tan_bb if span > 0.0 else 0.0
    for j in range(n):
        cps = lc[j, LC_COS_PSI]
        sps = lc[j, LC_SIN_PSI]
        if varying:
            dr = g.error_radial[j] + x[9 + 3 * j]
            dt = g.error_tangential[j] + x[10 + 3 * j]
            px = (rc + dr) * cps - dt * sps
            py = (rc + dr) * sps + dt * cps
        for side in range(2):
            m = j + side * n
            internal = side == 1
            if varying:
                if internal:
                    dx = px - x[3]
                    dy = py - x[4]
                    rsum = rb_r - rb_p
                else:
                    dx = px - x[6]
                    dy = py - x[7]
                    rsum = rb_s + rb_p
                a = math.sqrt(dx * dx + dy * dy)
                inv_a = 1.0 / a
                ux = dx * inv_a
                uy = dy * inv_a
                c = rsum * inv_a
                if c > 1.0:
                    c = 1.0
                sa = math.sqrt(1.0 - c * c)
                line = a * sa
                if internal:  # φ = ψ' + α'
                    cphi = ux * c - uy * sa
                    sphi = uy * c + ux * sa
                    s0 = -g.tip_planet
                    s1 = line - g.tip_ring
                else:  # φ = ψ' − α'
                    cphi = ux * c + uy * sa
                    sphi = uy * c - ux * sa
                    s0 = line - g.tip_planet
                    s1 = g.tip_sun
                # φ = φ_nominal + δ; |δ| is small (errors, deflections: ~1e-3 rad), so
                # atan(tan δ) by its series (error < 5e-16 below 0.05) saves an atan2
                cn = lc[m, LC_COS_PHI]
                sn = lc[m, LC_SIN_PHI]
                sin_d = cn * sphi - sn * cphi
                cos_d = cn * cphi + sn * sphi
                if cos_d > 0.0 and abs(sin_d) < 0.05 * cos_d:
                    t = sin_d / cos_d
                    t2 = t * t
                    phi = lc[m, LC_PHI] + t * (
                        1.0 - t2 * (1.0 / 3.0 - t2 * (0.2 - t2 * (1.0 / 7.0 - t2 / 9.0)))
                    )
                else:
                    phi = lc[m, LC_PHI] + math.atan2(sin_d, cos_d)
                sd = sps * cphi - cps * sphi  # sin(ψ − φ)
                cd = cps * cphi + sps * sphi  # cos(ψ − φ)
                # the rotation entries (base radii) are constant: the nominal rows'
                e = _mesh_vector_entries(sphi, cphi, sd, cd, 0.0, 0.0, cb)
                w_val[m, 0] = e[0]
                w_val[m, 1] = e[1]
                w_val[m, 3] = e[3]
                w_val[m, 4] = e[4]
            else:
                phi = lc[m, LC_PHI]
                line = lc[m, LC_LINE]
                s0 = lc[m, LC_S_START]
                s1 = lc[m, LC_S_END]
            if tvk:
                if internal:
                    pos = _line_position(True, phi, line, rb_r, g.flank_ring, th_r)
                    k0 = g.k0_ring
                else:
                    pos = _line_position(False, phi, line, rb_s, g.flank_sun, th_s)
                    k0 = g.k0_sun
                ln = _contact_length_of(pos, pitch, inv_pitch, span, inv_tan, s0, s1, width, cb)
                length[m] = ln
                if g.faults.shape[0] > 0:
                    ln -= _fault_reduction(
                        g.faults, side, j, pos, g.pitch, s0, s1, g.width, g.tan_bb, cb
                    )
                kstiff[m] = k0 * ln
            else:
                length[m] = 0.0
                kstiff[m] = g.k_mean[m]


@njit(cache=True)
def _prepare(a_inv_t, w_val, w_idx, z_cols, s_mat):
    """Z_m = A⁻¹ W_m (columns) and S_ab = W_a · Z_b for the sparse rows W (6 entries)."""
    ndof = a_inv_t.shape[0]
    nm = w_val.shape[0]
    for m in range(nm):  # row r of A⁻ᵀ is column r of A⁻¹
        for i in range(ndof):
            z_cols[m, i] = 0.0
        for q in range(6):
            wq = w_val[m, q]
            r = w_idx[m, q]
            for i in range(ndof):
                z_cols[m, i] += a_inv_t[r, i] * wq
    for a in range(nm):
        for b in range(nm):
            s = 0.0
            for q in range(6):
                s += w_val[a, q] * z_cols[b, w_idx[a, q]]
            s_mat[a, b] = s


@njit(cache=True)
def _solve(a_inv_t, rhs, kk, w_val, w_idx, z_cols, s_mat, cap, y, out):
    """out = (A + Σ kk_m W_m W_mᵀ)⁻¹ rhs by Woodbury, with Z and S from _prepare.

    The products are written as column updates (contiguous rows of A⁻ᵀ), which vectorise
    without reassociating any sum: each entry is summed in the same order as a dot
    product would.
    """
    ndof = rhs.shape[0]
    nm = kk.shape[0]
    for i in range(ndof):
        y[i] = 0.0
    c = 0
    while c + 4 <= ndof:  # four columns at a time, each entry summed in the order of c
        r0 = rhs[c]
        r1 = rhs[c + 1]
        r2 = rhs[c + 2]
        r3 = rhs[c + 3]
        for i in range(ndof):
            y[i] = (
                ((y[i] + a_inv_t[c, i] * r0) + a_inv_t[c + 1, i] * r1) + a_inv_t[c + 2, i] * r2
            ) + a_inv_t[c + 3, i] * r3
        c += 4
    while c < ndof:
        r0 = rhs[c]
        for i in range(ndof):
            y[i] += a_inv_t[c, i] * r0
        c += 1
    # capacitance system (I + K S) z = K W y
    for a in range(nm):
        wy = 0.0
        for q in range(6):
            wy += w_val[a, q] * y[w_idx[a, q]]
        for b in range(nm):
            cap[a, b] = kk[a] * s_mat[a, b]
        cap[a, a] += 1.0
        cap[a, nm] = kk[a] * wy
    # Gaussian elimination on the (nm x nm+1) augmented system. I + K S is in practice
    # strictly diagonally dominant (the mass term dominates A), and then elimination
    # without pivoting is stable and dominance is kept; otherwise partial pivoting.
    dominant = True
    for a in range(nm):
        off = 0.0
        for b in range(nm):
            if b != a:
                off += abs(cap[a, b])
        if off >= abs(cap[a, a]):
            dominant = False
            break
    # (The entries below the diagonal are not eliminated: nothing reads them again.)
    for c in range(nm):
        p = c
        if not dominant:
            big = abs(cap[c, c])
            for r in range(c + 1, nm):
                if abs(cap[r, c]) > big:
                    big = abs(cap[r, c])
                    p = r
        if p != c:
            for q in range(nm + 1):
                tmp = cap[c, q]
                cap[c, q] = cap[p, q]
                cap[p, q] = tmp
        inv_piv = 1.0 / cap[c, c]
        for r in range(c + 1, nm):
            f = cap[r, c] * inv_piv
            for q in range(c + 1, nm + 1):
                cap[r, q] -= f * cap[c, q]
    for c in range(nm - 1, -1, -1):
        s = cap[c, nm]
        for q in range(c + 1, nm):
            s -= cap[c, q] * cap[q, nm]
        cap[c, nm] = s / cap[c, c]
    for i in range(ndof):
        out[i] = y[i]
    m = 0
    while m + 4 <= nm:  # − Z z, four meshes at a time, each entry in the order of m
        z0 = cap[m, nm]
        z1 = cap[m + 1, nm]
        z2 = cap[m + 2, nm]
        z3 = cap[m + 3, nm]
        for i in range(ndof):
            out[i] = (
                ((out[i] - z_cols[m, i] * z0) - z_cols[m + 1, i] * z1) - z_cols[m + 2, i] * z2
            ) - z_cols[m + 3, i] * z3
        m += 4
    while m < nm:
        z0 = cap[m, nm]
        for i in range(ndof):
            out[i] -= z_cols[m, i] * z0
        m += 1


@njit(cache=True)
def _deflections(x, w_val, w_idx, sep, defl):
    for m in range(defl.shape[0]):
        s = 0.0
        for q in range(6):
            s += w_val[m, q] * x[w_idx[m, q]]
        defl[m] = s - sep[m]


# coefficients of one call of run_steps (Work-independent, computed once per call)
CO_C0 = 0  # 1 / (β dt²)
CO_C1 = 1  # 1 / (β dt)
CO_C2 = 2  # 1 / (2β) − 1
CO_C3 = 3  # γ / (β dt)
CO_C4 = 4  # γ / β − 1
CO_C5 = 5  # dt (γ / (2β) − 1)
CO_CM = 6  # generalized-α, divided by 1 − α_f: (1 − α_m) / (1 − α_f)
CO_AM = 7  # α_m / (1 − α_f)
CO_AF = 8  # α_f / (1 − α_f)
CO_CF = 9  # 1 / (1 − α_f)
CO_ERR = 10  # (β − 1/6) dt²: Zienkiewicz & Xie's local error estimate
CO_SIZE = 11


class Scratch(NamedTuple):
    """Work arrays of one call of ``run_steps`` (nothing in them persists)."""

    co: np.ndarray  # (CO_SIZE,) coefficients of the call
    rhs0: np.ndarray  # (ndof,) effective load from the known state
    rhs: np.ndarray  # (ndof,) the same with the frozen-vector correction of an iterate
    tmp: np.ndarray  # (ndof,)
    xi: np.ndarray  # (ndof,) the iterate
    xg: np.ndarray  # (ndof,) the solution of the linear system at the iterate
    y: np.ndarray  # (ndof,) Woodbury scratch
    da: np.ndarray  # (ndof,) change of the acceleration over the step
    cap: np.ndarray  # (2N, 2N + 1) capacitance system
    kst: np.ndarray  # (2N,) mesh stiffness at the iterate
    length: np.ndarray  # (2N,) contact length at the iterate
    kst_frozen: np.ndarray  # (2N,) what _geometry returns while k is frozen
    len_frozen: np.ndarray  # (2N,)
    kk: np.ndarray  # (2N,) stiffness of the meshes in contact (0: open)
    defl: np.ndarray  # (2N,) deflections of the iterate
    dnew: np.ndarray  # (2N,) deflections of the next iterate
    force: np.ndarray  # (2N,) mesh forces with the operator just used
    force_new: np.ndarray  # (2N,) mesh forces re-evaluated at the new iterate


@njit(cache=True)
def _scratch(p, ndof, nm):
    """The :class:`Scratch` of one call, with the step coefficients of ``p``."""
    co = np.empty(CO_SIZE)
    beta = p.beta
    gamma = p.gamma
    dt = p.dt
    co[CO_C0] = 1.0 / (beta * dt * dt)
    co[CO_C1] = 1.0 / (beta * dt)
    co[CO_C2] = 1.0 / (2.0 * beta) - 1.0
    co[CO_C3] = gamma / (beta * dt)
    co[CO_C4] = gamma / beta - 1.0
    co[CO_C5] = dt * (gamma / (2.0 * beta) - 1.0)
    co[CO_CM] = (1.0 - p.alpha_m) / (1.0 - p.alpha_f)
    co[CO_AM] = p.alpha_m / (1.0 - p.alpha_f)
    co[CO_AF] = p.alpha_f / (1.0 - p.alpha_f)
    co[CO_CF] = 1.0 / (1.0 - p.alpha_f)
    co[CO_ERR] = (beta - 1.0 / 6.0) * dt * dt
    return Scratch(
        co,
        np.empty(ndof),
        np.empty(ndof),
        np.empty(ndof),
        np.empty(ndof),
        np.empty(ndof),
        np.empty(ndof),
        np.empty(ndof),
        np.empty((nm, nm + 1)),
        np.empty(nm),
        np.empty(nm),
        np.empty(nm),
        np.empty(nm),
        np.empty(nm),
        np.empty(nm),
        np.empty(nm),
        np.empty(nm),
        np.empty(nm),
    )


@njit(cache=True)
def _refresh(p, w, w_idx):
    """Take the current structural vectors as those of the Woodbury factors (w_ref)
    and prepare the factors again."""
    w_val = w.w_val
    w_ref = w.w_ref
    for m in range(w_val.shape[0]):
        for q in range(6):
            w_ref[m, q] = w_val[m, q]
    _prepare(p.a_inv_t, w_ref, w_idx, w.z_cols, w.s_mat)
    w.state[STATE_REFRESHES] += 1.0


@njit(cache=True)
def _start(g, p, w, sc, gen_alpha):
    """What a call needs first: the Woodbury factors when A changed (STATE_PREPARE),
    and (generalized-α) the internal force of the start state."""
    state = w.state
    varying = (g.flags & FLAG_VARYING) != 0
    if state[STATE_PREPARE] != 0.0:
        if varying:
            _geometry(
                w.x, state[STATE_THETA_SUN], state[STATE_THETA_RING], g, w.w_val, sc.kst, sc.length
            )
        _refresh(p, w, g.w_idx)
        state[STATE_PREPARE] = 0.0
    if gen_alpha and state[STATE_F_INT] == 0.0:  # the internal force of the start state
        _geometry(
            w.x, state[STATE_THETA_SUN], state[STATE_THETA_RING], g, w.w_val, sc.kst, sc.length
        )
        defl = sc.defl
        kst = sc.kst
        force = sc.force
        _deflections(w.x, w.w_val, g.w_idx, g.separation, defl)
        for m in range(force.shape[0]):
            force[m] = kst[m] * defl[m] if defl[m] > 0.0 else 0.0
        _mesh_force(w.w_val, g.w_idx, force, w.f_int)
        state[STATE_F_INT] = 1.0


# The helpers called at every step or iteration take the arrays they use one by one
# and call nothing: numba counts the references of every array a named tuple holds
# whenever the tuple is passed or bound (with Work and Scratch passed whole the split
# cost 40 % of the step time), and the references of a leaf function's array
# arguments are pruned away (measured in its LLVM code), those of an inlined one or
# of one that calls others are not.


@njit(cache=True)
def _predict_newmark(co, dt, f_ext, c_tot_t, m_diag, x, v, acc, tmp, rhs0, xi):
    """Newmark (average acceleration): the effective load from the known state (rhs0)
    and the Taylor predictor (xi)."""
    c0 = co[CO_C0]
    c1 = co[CO_C1]
    c2 = co[CO_C2]
    c3 = co[CO_C3]
    c4 = co[CO_C4]
    c5 = co[CO_C5]
    ndof = x.shape[0]
    for i in range(ndof):
        tmp[i] = c3 * x[i] + c4 * v[i] + c5 * acc[i]
        rhs0[i] = f_ext[i] + m_diag[i] * (c0 * x[i] + c1 * v[i] + c2 * acc[i])
        xi[i] = x[i] + dt * v[i] + 0.5 * dt * dt * acc[i]
    # + C · tmp, by columns (rows of Cᵀ)
    c = 0
    while c + 4 <= ndof:  # four columns at a time, each entry summed in the order of c
        r0 = tmp[c]
        r1 = tmp[c + 1]
        r2 = tmp[c + 2]
        r3 = tmp[c + 3]
        for i in range(ndof):
            rhs0[i] = (
                ((rhs0[i] + c_tot_t[c, i] * r0) + c_tot_t[c + 1, i] * r1) + c_tot_t[c + 2, i] * r2
            ) + c_tot_t[c + 3, i] * r3
        c += 4
    while c < ndof:
        r0 = tmp[c]
        for i in range(ndof):
            rhs0[i] += c_tot_t[c, i] * r0
        c += 1


@njit(cache=True)
def _predict_generalized_alpha(
    co, dt, extrapolate, f_ext, c_tot_t, k_lin_t, m_diag, x, v, acc, f_int, x_hist, tmp, rhs0, xi
):
    """Generalized-α: the effective load of the scheme divided by 1 − α_f (rhs0) and
    the predictor (xi): with ``extrapolate`` (two earlier states known) the quadratic
    extrapolation of the last three states (large steps: the Taylor predictor carries
    the damped high-frequency part of v and a, and costs iterations), else Taylor's."""
    c0 = co[CO_C0]
    c1 = co[CO_C1]
    c2 = co[CO_C2]
    c3 = co[CO_C3]
    c4 = co[CO_C4]
    c5 = co[CO_C5]
    cm = co[CO_CM]
    am = co[CO_AM]
    af = co[CO_AF]
    cf = co[CO_CF]
    ndof = x.shape[0]
    for i in range(ndof):
        tmp[i] = c3 * x[i] + c4 * v[i] + c5 * acc[i] - af * v[i]
        rhs0[i] = (
            cf * f_ext[i]
            + m_diag[i] * (cm * (c0 * x[i] + c1 * v[i] + c2 * acc[i]) - am * acc[i])
            - af * f_int[i]
        )
        if extrapolate:
            xi[i] = 3.0 * (x[i] - x_hist[0, i]) + x_hist[1, i]
        else:
            xi[i] = x[i] + dt * v[i] + 0.5 * dt * dt * acc[i]
    # + C · tmp − af K_lin x, by columns (rows of Cᵀ, K_linᵀ), four at a time: each
    # entry gets (C_ic tmp_c − K_ic af x_c) added in the order of c, as one by one
    c = 0
    while c + 4 <= ndof:
        u0 = tmp[c]
        u1 = tmp[c + 1]
        u2 = tmp[c + 2]
        u3 = tmp[c + 3]
        z0 = af * x[c]
        z1 = af * x[c + 1]
        z2 = af * x[c + 2]
        z3 = af * x[c + 3]
        for i in range(ndof):
            rhs0[i] = (
                (
                    (rhs0[i] + (c_tot_t[c, i] * u0 - k_lin_t[c, i] * z0))
                    + (c_tot_t[c + 1, i] * u1 - k_lin_t[c + 1, i] * z1)
                )
                + (c_tot_t[c + 2, i] * u2 - k_lin_t[c + 2, i] * z2)
            ) + (c_tot_t[c + 3, i] * u3 - k_lin_t[c + 3, i] * z3)
        c += 4
    while c < ndof:
        u = tmp[c]
        z = af * x[c]
        for i in range(ndof):
            rhs0[i] += c_tot_t[c, i] * u - k_lin_t[c, i] * z
        c += 1


@njit(cache=True)
def _drift(w_val, w_ref):
    """Varying geometry: the largest change of a structural-vector entry since w_ref
    (the rotation entries, base radii, do not change)."""
    drift = 0.0
    for m in range(w_val.shape[0]):
        for q in (0, 1, 3, 4):
            d = abs(w_val[m, q] - w_ref[m, q])
            if d > drift:
                drift = d
    return drift


@njit(cache=True)
def _assemble(varying, w_idx, sep, w_val, w_ref, kst, defl, xi, rhs0, kk, force, rhs):
    """Contact state of the iterate (kk, force) and the right-hand side rhs:
    rhs0 + (W̃ W̃ᵀ − W Wᵀ) x_i for the meshes in contact, zero with constant geometry."""
    nm = kk.shape[0]
    for m in range(nm):
        kk[m] = kst[m] if defl[m] > 0.0 else 0.0
        force[m] = kk[m] * defl[m]
    for i in range(rhs.shape[0]):
        rhs[i] = rhs0[i]
    for m in range(nm):
        if kk[m] != 0.0:
            wx = defl[m] + sep[m]  # W·x_i = δ + δe
            rx = wx
            if varying:
                rx = 0.0
                for q in range(6):
                    rx += w_ref[m, q] * xi[w_idx[m, q]]
            for q in range(6):
                rhs[w_idx[m, q]] += kk[m] * ((sep[m] - wx) * w_val[m, q] + rx * w_ref[m, q])


@njit(cache=True)
def _correct(omega, w_idx, sep, w_val, kst, kk, defl, xg, xi, dnew, force):
    """Move the iterate xi towards the solution xg by ``omega``; returns the force size
    of the correction and whether the contact state it leads to differs (flip). Sets
    the deflections (dnew) and forces (force, with the operator just used) of the new
    iterate."""
    corr = 0.0
    flip = False
    for m in range(kk.shape[0]):
        s = defl[m] + sep[m]  # W·x_i (defl is always that of x_i)
        d = 0.0
        for q in range(6):
            d += w_val[m, q] * xg[w_idx[m, q]]
        dm = s + omega * (d - s) - sep[m]  # deflection at the new iterate
        dnew[m] = dm
        force[m] = kk[m] * dm
        if (dm > 0.0) != (kk[m] != 0.0):
            flip = True
        c = kst[m] * abs(d - s)
        if c > corr:
            corr = c
    for i in range(xi.shape[0]):
        xi[i] = xi[i] + omega * (xg[i] - xi[i])
    return corr, flip


@njit(cache=True)
def _residual(kst, defl, force, force_new):
    """The mesh forces at the re-evaluated operator (force_new) and their largest
    change against those of the operator just used (force)."""
    res = 0.0
    for m in range(defl.shape[0]):
        fm = kst[m] * defl[m] if defl[m] > 0.0 else 0.0
        force_new[m] = fm
        r = abs(fm - force[m])
        if r > res:
            res = r
    return res


@njit(cache=True)
def _newmark_update(co, dt, gamma, x, v, acc, xi, da):
    """Accept the iterate xi: the Newmark update of x, v, a (da: the change of a)."""
    c0 = co[CO_C0]
    c1 = co[CO_C1]
    c2 = co[CO_C2]
    for i in range(x.shape[0]):
        a_new = c0 * (xi[i] - x[i]) - c1 * v[i] - c2 * acc[i]
        v[i] = v[i] + dt * ((1.0 - gamma) * acc[i] + gamma * a_new)
        da[i] = a_new - acc[i]
        acc[i] = a_new
        x[i] = xi[i]


@njit(cache=True)
def _shift_history(x, x_hist):
    """Generalized-α: the two states before x, for the predictor."""
    for i in range(x.shape[0]):
        x_hist[1, i] = x_hist[0, i]
        x_hist[0, i] = x[i]


@njit(cache=True)
def _local_error(err_coef, w_idx, w_val, kst, force, da):
    """Largest local error estimate (β − 1/6) dt² (a_{n+1} − a_n) of the step, taken
    through each loaded mesh as a force, ``err_coef`` = (β − 1/6) dt²."""
    err = 0.0
    for m in range(force.shape[0]):
        if force[m] > 0.0:
            e = 0.0
            for q in range(6):
                e += w_val[m, q] * da[w_idx[m, q]]
            e = abs(kst[m] * err_coef * e)
            if e > err:
                err = e
    return err


@njit(cache=True)
def _window_stats(inv_nominal, ready, stats, hist, force, length):
    """Add a step to the window statistics (Work.stats, STAT_*).

    The extremes are the samples, and (``ready``: two earlier steps in ``hist``) the
    vertex of the parabola through the last three samples when the middle one is a
    local extremum of a mesh in contact (a peak between two steps is otherwise cut
    off).
    """
    for m in range(force.shape[0]):
        fm = force[m]
        hi = fm
        lo = fm
        if ready:
            ext = peak_between(hist[m, 0], hist[m, 1], fm)
            if ext > hi:
                hi = ext
            if ext < lo:
                lo = ext
        hist[m, 0] = hist[m, 1]
        hist[m, 1] = fm
        if hi > stats[m, STAT_MAX_FORCE]:
            stats[m, STAT_MAX_FORCE] = hi
        if lo < stats[m, STAT_MIN_FORCE]:
            stats[m, STAT_MIN_FORCE] = lo
        stats[m, STAT_SUM_FORCE] += fm
        stats[m, STAT_SUM_LENGTH] += length[m]
        if inv_nominal > 0.0:  # dynamic load ratio against the current torque
            if hi * inv_nominal > stats[m, STAT_MAX_DLR]:
                stats[m, STAT_MAX_DLR] = hi * inv_nominal
            if lo * inv_nominal < stats[m, STAT_MIN_DLR]:
                stats[m, STAT_MIN_DLR] = lo * inv_nominal
        if fm <= 0.0:
            stats[m, STAT_LOSS] += 1.0
    stats[0, STAT_COUNT] += 1.0


@njit(cache=True)
def _record(rec, row, t, x, force, length):
    """Row ``row`` of the record buffer: ``[t, x, force, length]`` (REC_* layout)."""
    ndof = x.shape[0]
    nm = force.shape[0]
    rec[row, REC_T] = t
    for i in range(ndof):
        rec[row, REC_X + i] = x[i]
    for m in range(nm):
        rec[row, REC_X + ndof + m] = force[m]
        rec[row, REC_X + ndof + nm + m] = length[m]


@njit(cache=True)
def _snapshot(g, w, sc):
    """Work.snap: force, deflection, its rate and the contact length of the last step."""
    snap = w.snap
    w_val = w.w_val
    w_idx = g.w_idx
    v = w.v
    force_new = sc.force_new
    defl = sc.defl
    length = sc.length
    for m in range(snap.shape[0]):
        rate = 0.0
        for q in range(6):
            rate += w_val[m, q] * v[w_idx[m, q]]
        snap[m, SNAP_FORCE] = force_new[m]
        snap[m, SNAP_DEFLECTION] = defl[m]
        snap[m, SNAP_RATE] = rate
        snap[m, SNAP_LENGTH] = length[m]


@njit(cache=True)
def run_steps(nsteps, g, p, w):
    """Advance ``nsteps`` Newmark steps of size ``p.dt``; returns OK or a failure code.

    Each step: prediction (:func:`_predict_newmark`, :func:`_predict_generalized_alpha`),
    the fixed-point iteration on the geometry and contact (:func:`_assemble`,
    :func:`_solve`, :func:`_correct`, :func:`_geometry`, :func:`_residual`), the Newmark
    update
    (:func:`_newmark_update`) and local error estimate (:func:`_local_error`), then the
    window statistics (:func:`_window_stats`) and the record (:func:`_record`).

    Parameters
    ----------
    nsteps : int
    g : Gear
        Constant data of the gear set.
    p : Step
        Step size, speeds, operator and load, tolerances, held over the call.
    w : Work
        The state, advanced in place: DOFs, the clock and counters (``STATE_*``), the
        window statistics (``STAT_*``: max, min and sum of the force, sum of the
        contact length, contact-loss count, step count in row 0, max and min of
        force * inv_nominal, the dynamic load ratio at the current torque), the
        snapshot of the last step (``SNAP_*``), the record buffer and the Woodbury
        factors, prepared again first when ``state[STATE_PREPARE]`` is non-zero.

    Returns
    -------
    int
        ``OK``, ``FAIL_CONVERGENCE`` or ``FAIL_NONFINITE``.
    """
    # The Woodbury factors (z_cols, s_mat) belong to the structural vectors w_ref: the
    # actual ones with constant geometry; with varying geometry those of a recent state
    # (refreshed every REFRESH steps of the global step count, when they have drifted
    # past 1e-3, or when A changed: STATE_PREPARE set by the caller), the difference
    # being carried on the right-hand side, (K̃ − K(x)) x, so that the fixed point is
    # exactly that of the actual operator. They persist across calls, so that how an
    # interval is cut into calls does not change the result.
    state = w.state
    # generalized-α, divided by 1 − α_f: cm M a_{n+1} + am M a_n + C v_{n+1} + af C v_n
    # + f_int(x_{n+1}) + af f_int(x_n) = cf F; Newmark when α_m = α_f = 0
    gen_alpha = p.alpha_m != 0.0 or p.alpha_f != 0.0
    varying = (g.flags & FLAG_VARYING) != 0
    sc = _scratch(p, w.x.shape[0], 2 * g.n_planets)
    _start(g, p, w, sc, gen_alpha)
    dt = p.dt
    gamma = p.gamma
    w_sun = p.w_sun
    w_ring = p.w_ring
    inv_nominal = p.inv_nominal
    rec_stride = p.record_every
    co = sc.co
    err_coef = co[CO_ERR]
    m_diag = g.m_diag
    w_idx = g.w_idx
    sep = g.separation
    x = w.x
    v = w.v
    acc = w.acc
    f_int = w.f_int
    x_hist = w.x_hist
    w_val = w.w_val
    w_ref = w.w_ref
    stats = w.stats
    hist = w.hist
    rec = w.rec
    tmp = sc.tmp
    rhs0 = sc.rhs0
    xi = sc.xi
    da = sc.da
    kst = sc.kst
    length = sc.length
    defl = sc.defl
    force_new = sc.force_new
    relax = p.relaxation
    tol_force = p.tol_force
    max_iter = p.max_iter
    a_inv_t = p.a_inv_t
    f_ext = p.f_ext
    c_tot_t = p.c_tot_t
    k_lin_t = p.k_lin_t
    z_cols = w.z_cols
    s_mat = w.s_mat
    rhs = sc.rhs
    kk = sc.kk
    kst_frozen = sc.kst_frozen
    len_frozen = sc.len_frozen
    cap = sc.cap
    y = sc.y
    xg = sc.xg
    dnew = sc.dnew
    force = sc.force
    cb = g.cos_bb
    nm = defl.shape[0]
    ndof = xi.shape[0]
    for _step in range(nsteps):
        th_s = state[STATE_THETA_SUN] + w_sun * dt
        th_r = state[STATE_THETA_RING] + w_ring * dt
        if gen_alpha:
            extrapolate = state[STATE_X_HIST] >= 2.0
            _predict_generalized_alpha(
                co,
                dt,
                extrapolate,
                f_ext,
                c_tot_t,
                k_lin_t,
                m_diag,
                x,
                v,
                acc,
                f_int,
                x_hist,
                tmp,
                rhs0,
                xi,
            )
        else:
            _predict_newmark(co, dt, f_ext, c_tot_t, m_diag, x, v, acc, tmp, rhs0, xi)
        _geometry(xi, th_s, th_r, g, w_val, kst, length)
        _deflections(xi, w_val, w_idx, sep, defl)
        steps = int(state[STATE_STEPS])
        drift = 0.0
        if varying:
            drift = _drift(w_val, w_ref)
            if steps % REFRESH == 0 or drift > 1e-3:
                _refresh(p, w, w_idx)
                drift = 0.0
        # the fixed-point iteration from the predicted xi (its geometry and deflections
        # evaluated): on convergence xi is the new state, force_new its mesh forces and
        # defl its deflections
        converged = False
        it = 0
        omega = relax
        while it < max_iter:
            it += 1
            _assemble(varying, w_idx, sep, w_val, w_ref, kst, defl, xi, rhs0, kk, force, rhs)
            _solve(a_inv_t, rhs, kk, w_ref, w_idx, z_cols, s_mat, cap, y, xg)
            if it > 8:
                omega = 0.5 * relax  # contact chatter: under-relax
            corr, flip = _correct(omega, w_idx, sep, w_val, kst, kk, defl, xg, xi, dnew, force)
            # the iterate solves the system of the frozen vectors w_ref: what that leaves of
            # the actual one, (K(x) − K̃)(x_new − x_i), is at most about 2 · correction ·
            # drift (drift relative to entries of size cos βb)
            mism = 2.0 * corr * drift / cb
            # Constant geometry: k depends on time only and W not at all, so the iteration
            # has converged once the contact state is consistent. Varying: the residual is
            # the change of the mesh forces when the operator is re-evaluated at the new
            # iterate. Its evaluation is skipped when the contraction rate of earlier steps
            # (refreshed every 32 steps) predicts it below the tolerance (Hairer & Wanner's
            # stopping test).
            if not varying or (
                it == 1
                and not flip
                and omega == 1.0
                and state[STATE_CONTRACTION] * corr + mism <= 0.5 * tol_force
                and steps % 32 != 0
            ):
                if not flip:
                    for m in range(nm):
                        force_new[m] = force[m]
                        defl[m] = dnew[m]
                    converged = True
                    break
                _deflections(xi, w_val, w_idx, sep, defl)
                continue
            # re-evaluate the operator at the new iterate; after FREEZE_K_AFTER iterations
            # the structural vectors only: k and the lengths stay as they are
            if it < FREEZE_K_AFTER:
                _geometry(xi, th_s, th_r, g, w_val, kst, length)
            else:
                _geometry(xi, th_s, th_r, g, w_val, kst_frozen, len_frozen)
            _deflections(xi, w_val, w_idx, sep, defl)
            res = _residual(kst, defl, force, force_new)
            if it == 1 and corr > 0.0:
                state[STATE_CONTRACTION] = max(res / corr, 0.5 * state[STATE_CONTRACTION])
            dx = 0.0  # non-zero only when under-relaxed
            for i in range(ndof):
                dx = max(dx, abs(xg[i] - xi[i]))
            if res + mism <= tol_force and dx <= 1e-15 + 1e-9 * _absmax(xi):
                converged = True
                break
        if not converged:
            state[STATE_ITERATIONS] += it
            return FAIL_CONVERGENCE
        if gen_alpha:
            _shift_history(x, x_hist)
            if state[STATE_X_HIST] < 2.0:
                state[STATE_X_HIST] += 1.0
        _newmark_update(co, dt, gamma, x, v, acc, xi, da)
        if not math.isfinite(_absmax(x)):  # NaN or inf anywhere
            return FAIL_NONFINITE
        if gen_alpha:
            _mesh_force(w_val, w_idx, force_new, f_int)
        # the local error estimate, as mesh force over the nominal one; not over the
        # first steps from the (mean-stiffness) static start, which is not on the
        # discrete trajectory
        if inv_nominal > 0.0 and state[STATE_STEPS] > ERROR_WARMUP:
            err = _local_error(err_coef, w_idx, w_val, kst, force_new, da) * inv_nominal
            if err > state[STATE_ERROR]:
                state[STATE_ERROR] = err
        state[STATE_T] += dt
        state[STATE_THETA_SUN] = th_s
        state[STATE_THETA_RING] = th_r
        state[STATE_ITERATIONS] += it
        state[STATE_STEPS] += 1
        ready = state[STATE_HISTORY] >= 2.0
        if not ready:
            state[STATE_HISTORY] += 1.0
        _window_stats(inv_nominal, ready, stats, hist, force_new, length)
        if rec_stride > 0 and int(state[STATE_STEPS]) % rec_stride == 0:
            row = int(state[STATE_RECORDS])
            if row < rec.shape[0]:
                _record(rec, row, state[STATE_T], x, force_new, length)
                state[STATE_RECORDS] += 1
    if nsteps > 0:
        _snapshot(g, w, sc)
    return OK


@njit(cache=True)
def _mesh_force(w_val, w_idx, force, f_int):
    """f_int = Σ_m force_m W_m: the meshes' part of the internal force (the linear part
    K_lin x is added where it is used, fused with the damping product)."""
    for i in range(f_int.shape[0]):
        f_int[i] = 0.0
    for m in range(force.shape[0]):
        fm = force[m]
        if fm != 0.0:
            for q in range(6):
                f_int[w_idx[m, q]] += fm * w_val[m, q]


def compiled_entry(dispatcher, args):
    """The compiled function of a numba dispatcher for these arguments' types, or None.

    Calling it skips the dispatcher's type resolution, which for named tuples walks
    every field in Python (about 7 µs per call of run_steps on a quiet machine, against
    2 µs of unboxing: 10 % of a 10 ms chunk at 300 rpm). The argument types of a Stepper
    never change, so it looks the overload up once.
    """
    try:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
        return dispatcher.overloads[sig].entry_point
    except (AttributeError, KeyError, TypeError):  # no numba, or not compiled for these
        return None


@njit(cache=True)
def peak_between(f0, f1, f2):
    """Extremum of the parabola through three equally spaced samples, or f1.

    Used when f1 is a strict local maximum or minimum and all three are positive
    (the mesh is in contact: no kink from a loss of contact in between).
    """
    if f0 <= 0.0 or f1 <= 0.0 or f2 <= 0.0:
        return f1
    curv = f0 - 2.0 * f1 + f2
    if (f1 > f0 and f1 > f2) or (f1 < f0 and f1 < f2):
        return f1 - 0.125 * (f2 - f0) * (f2 - f0) / curv
    return f1


@njit(cache=True)
def _absmax(x):
    s = 0.0
    for i in range(x.shape[0]):
        if abs(x[i]) > s:
            s = abs(x[i])
    return s
