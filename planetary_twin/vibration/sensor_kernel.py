"""The compiled per-step loop of the sensor model (:mod:`planetary_twin.vibration.sensor`).

One pass over the recorded rows of an advance: carrier angle, high-pass of each
ring-mesh force, windowed transfer path, the ring's displacement along each sensor
axis in the fixed frame and its second difference, and the box averages of the
resulting piecewise-linear step signal on the fine grid. Its state lives in ``st``
(``ST_*``) and small arrays, so that an advance fed in pieces gives the same values.
Without numba the same function runs as (slow) Python.
"""

from __future__ import annotations

import math

import numpy as np

try:  # pragma: no cover - exercised when numba is installed
    from numba import njit
except ImportError:  # pragma: no cover

    def _no_jit(*args, **kwargs):
        """Stand-in for numba.njit: return the function unchanged."""
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

    njit = _no_jit


__all__ = [
    "rows_to_fine",
    "fir_decimate",
    "pick_columns_into",
    "SHAPES",
    "ST_SIZE",
]

SHAPES = {"hann": 0, "triangular": 1, "rectangular": 2}

# st: scalar state
ST_STARTED = 0  # rows seen (0 / 1)
ST_T_LAST = 1  # time of the last row
ST_THETA = 2  # carrier angle at the last row
ST_ROWS = 3  # rows kept in the history (0, 1, 2)
ST_SIG_STARTED = 4  # step signal started (0 / 1)
ST_SIG_T = 5  # time of the last step-signal point
ST_K_EDGE = 6  # next fine box edge e_k = (k - 1/2) d
ST_PRIMED = 7  # 1: hp_x holds the static forces; the high-pass starts at f - hp_x
ST_COUNT = 8  # rows processed (the recurrences' anchors fall on its multiples)
ST_COS = 9  # cos, sin of the carrier angle at the last row
ST_SIN = 10
ST_H = 11  # the step of the rotation increments below (NaN: none yet)
ST_DCOS = 12  # cos, sin of omega_c h
ST_DSIN = 13
ST_KCOS = 14  # cos, sin of kappa omega_c h (the Hann window's phase step)
ST_KSIN = 15
ST_SIZE = 16
#: Rows between exact evaluations of the rotations (cos, sin of the carrier angle and of
#: the Hann windows' phases); in between each row turns the last values by the step's
#: increment (two products and a sum instead of a cosine: 30 ns a row each). The
#: rotation's rounding grows by ~1e-16 per row: ~1e-14 at the anchor (test_sensor.py).
ANCHOR = 64
TWO_PI = 2.0 * math.pi
INV_TWO_PI = 1.0 / TWO_PI


@njit(cache=True)
def _window(delta, shape, half):
    d = abs(delta - TWO_PI * math.floor(delta * INV_TWO_PI + 0.5))
    if d >= half:
        if shape == 2 and d == half:
            return 0.5
        return 0.0
    if shape == 0:
        return 0.5 * (1.0 + math.cos(math.pi * d / half))
    if shape == 1:
        return 1.0 - d / half
    return 1.0


@njit(cache=True)
def rows_to_fine(
    rows,
    col_ring,
    col_force,
    omega_c,
    rotating,
    psi,
    theta_s,
    axis,
    r_rot,
    coef,
    gain,
    tau,
    shape,
    half,
    dfine,
    st,
    hp_x,
    hp_y,
    u_hist,
    t_hist,
    path_prev,
    sig_prev,
    integ,
    wst,
    anchor,
    fine,
    at,
):
    """Advance the sensor state over ``rows``; returns (fine values written, first k).

    ``fine[:, at:]`` (n_sensors, capacity) receives the box averages of the step signal
    over ``[e_{k-1}, e_k]`` for the edges passed, the first of them centred at ``k0 d``
    (returned as the second value, -1 when none). ``wst`` (n_sensors, n_planets, 3):
    cos, sin of the Hann window's phase and the wrap index it was computed for (NaN:
    none) of every sensor-planet pair. ``anchor``: rows between exact evaluations of
    the rotations (:data:`ANCHOR`; 1: every row exact). The state is per row, so rows
    fed in any pieces give the same values to the bit.
    """
    # the scalar state in locals (the compiler keeps them in registers; stored back at
    # the end)
    started = st[ST_STARTED]
    t_last = st[ST_T_LAST]
    theta_last = st[ST_THETA]
    nrows = st[ST_ROWS]
    sig_started = st[ST_SIG_STARTED]
    sig_t = st[ST_SIG_T]
    k_edge = st[ST_K_EDGE]
    primed = st[ST_PRIMED]
    h_last = st[ST_H]
    dcos = st[ST_DCOS]
    dsin = st[ST_DSIN]
    kcos = st[ST_KCOS]
    ksin = st[ST_KSIN]
    cos_last = st[ST_COS]
    sin_last = st[ST_SIN]
    count = int(st[ST_COUNT])
    phase = count % anchor
    n_rows = rows.shape[0]
    n_pl = psi.shape[0]
    n_s = theta_s.shape[0]
    nf = at  # the next index written in fine (the count is nf - at)
    k_first = -1
    u_now = np.empty(n_s)
    path_now = np.empty(n_s)
    sig_new = np.empty(n_s)
    slope_now = np.empty(n_s)
    v_now = np.empty(n_s)
    inv_dfine = 1.0 / dfine
    kappa = math.pi / half
    hann = shape == 0
    for i in range(n_rows):
        t = rows[i, 0]
        if started == 0.0:
            theta = omega_c * t
            h = 0.0
        else:
            h = t - t_last
            if h <= 0.0:
                continue  # a repeated row
            theta = theta_last + omega_c * h
        # exact rotations at the anchors and where the step changes, else the increment
        exact = started == 0.0 or phase == 0 or h != h_last
        if h != h_last and h > 0.0:
            h_last = h
            dcos = math.cos(omega_c * h)
            dsin = math.sin(omega_c * h)
            kcos = math.cos(kappa * omega_c * h)
            ksin = math.sin(kappa * omega_c * h)
        phase += 1
        if phase == anchor:
            phase = 0
        count += 1
        # high-pass of the ring-mesh forces (backward Euler of an RC stage)
        a = tau / (tau + h) if h > 0.0 else 1.0
        for j in range(n_pl):
            f = rows[i, col_force + j]
            if started == 0.0:
                hp_y[j] = f - hp_x[j] if primed != 0.0 else 0.0
                hp_x[j] = f
            else:
                hp_y[j] = a * (hp_y[j] + f - hp_x[j])
                hp_x[j] = f
        started = 1.0
        t_last = t
        theta_last = theta
        xr = rows[i, col_ring]
        yr = rows[i, col_ring + 1]
        if rotating:
            if exact:
                c = math.cos(theta)
                s = math.sin(theta)
            else:
                c0 = cos_last
                s0 = sin_last
                c = c0 * dcos - s0 * dsin
                s = s0 * dcos + c0 * dsin
            cos_last = c
            sin_last = s
            px = c * xr - s * yr
            py = s * xr + c * yr
        else:
            px = xr
            py = yr
        th_r = rows[i, col_ring + 2]
        for q in range(n_s):
            acc_path = 0.0
            for j in range(n_pl):
                x = theta + psi[j] - theta_s[q]
                if hann:
                    m = math.floor(x * INV_TWO_PI + 0.5)
                    d = x - TWO_PI * m
                    if abs(d) < half:
                        if exact or wst[q, j, 2] != m:
                            ck = math.cos(kappa * d)
                            sk = math.sin(kappa * d)
                        else:
                            c0 = wst[q, j, 0]
                            s0 = wst[q, j, 1]
                            ck = c0 * kcos - s0 * ksin
                            sk = s0 * kcos + c0 * ksin
                        wst[q, j, 0] = ck
                        wst[q, j, 1] = sk
                        wst[q, j, 2] = m
                        acc_path += 0.5 * (1.0 + ck) * hp_y[j]
                    else:
                        wst[q, j, 2] = math.nan  # outside: exact again at the entry
                else:
                    w = _window(x, shape, half)
                    if w != 0.0:
                        acc_path += w * hp_y[j]
            path_now[q] = gain * coef[q] * acc_path
            u_now[q] = axis[q, 0] * px + axis[q, 1] * py + r_rot[q] * th_r
        nr = int(nrows)
        if nr == 2:
            # the step signal at the middle row t_hist[1]: second difference + path
            h0 = t_hist[1] - t_hist[0]
            h1 = t - t_hist[1]
            ts = t_hist[1]
            for q in range(n_s):
                acc = (
                    2.0
                    * ((u_now[q] - u_hist[q, 1]) / h1 - (u_hist[q, 1] - u_hist[q, 0]) / h0)
                    / (h0 + h1)
                )
                sig_new[q] = acc + path_prev[q]
            if sig_started == 0.0:
                # start: the signal held at its first value back to the edge before it
                k0 = math.floor(ts / dfine + 0.5)
                k_edge = k0 + 1.0
                sig_t = (k0 - 0.5) * dfine
                sig_started = 1.0
                for q in range(n_s):
                    sig_prev[q] = sig_new[q]
                    integ[q] = 0.0
            # box averages over the segment [sig_t, ts], linear from sig_prev to sig_new
            ta = sig_t
            hseg = ts - ta
            if hseg > 0.0:
                k = k_edge
                x0 = ta
                for q in range(n_s):  # the segment's slope, once (not per box)
                    slope_now[q] = (sig_new[q] - sig_prev[q]) / hseg
                    v_now[q] = sig_prev[q] + slope_now[q] * (x0 - ta)
                # the edges e = (k - 1/2) d in the segment: the last k with e <= ts, from
                # the closed form checked against the same product (monotone in k)
                k_end = math.floor(ts * inv_dfine + 0.5)
                while (k_end + 0.5) * dfine <= ts:
                    k_end += 1.0
                while k_end >= k and (k_end - 0.5) * dfine > ts:
                    k_end -= 1.0
                nb = int(k_end - k + 1.0) if k_end >= k else 0
                k += nb
                if nf + nb > fine.shape[1]:
                    # the caller's buffer is too small (it sizes it for every feed: a bug,
                    # which it raises; the state is left where it was)
                    return -1, k_first
                if nb > 0 and k_first < 0:
                    k_first = int(k_edge) - 1
                if nb > 0:
                    k0 = k_edge
                    e0 = (k0 - 0.5) * dfine
                    e_last = (k0 + (nb - 1) - 0.5) * dfine
                    for q in range(n_s):
                        sp = sig_prev[q]
                        sl = slope_now[q]
                        fq = fine[q]
                        # the first box: what the earlier segments left plus [x0, e0]
                        v1 = sp + sl * (e0 - ta)
                        fq[nf] = (integ[q] + 0.5 * (v_now[q] + v1) * (e0 - x0)) * inv_dfine
                        # the boxes wholly inside the segment: the linear signal's mean
                        # over a box is its value at the box's centre (k0 + b - 1) d (a
                        # loop without a carried state, which the compiler vectorises)
                        for b in range(1, nb):
                            fq[nf + b] = sp + sl * ((k0 + (b - 1.0)) * dfine - ta)
                        v_now[q] = sp + sl * (e_last - ta)
                        integ[q] = 0.0
                if nb > 0:
                    x0 = (k - 1.0 - 0.5) * dfine
                nf += nb
                for q in range(n_s):
                    integ[q] += 0.5 * (v_now[q] + sig_new[q]) * (ts - x0)
                k_edge = k
                sig_t = ts
                for q in range(n_s):
                    sig_prev[q] = sig_new[q]
            t_hist[0] = t_hist[1]
            t_hist[1] = t
            for q in range(n_s):
                u_hist[q, 0] = u_hist[q, 1]
                u_hist[q, 1] = u_now[q]
        else:
            t_hist[nr] = t
            for q in range(n_s):
                u_hist[q, nr] = u_now[q]
            nrows = nr + 1.0
        for q in range(n_s):
            path_prev[q] = path_now[q]
    st[ST_STARTED] = started
    st[ST_T_LAST] = t_last
    st[ST_THETA] = theta_last
    st[ST_ROWS] = nrows
    st[ST_SIG_STARTED] = sig_started
    st[ST_SIG_T] = sig_t
    st[ST_K_EDGE] = k_edge
    st[ST_PRIMED] = primed
    st[ST_H] = h_last
    st[ST_DCOS] = dcos
    st[ST_DSIN] = dsin
    st[ST_KCOS] = kcos
    st[ST_KSIN] = ksin
    st[ST_COS] = cos_last
    st[ST_SIN] = sin_last
    st[ST_COUNT] = float(count)
    return nf - at, k_first


@njit(cache=True, fastmath={"reassoc"})
def fir_decimate(fine, n, h, start, step, count, out):
    """out[:, i] = Σ_m fine[:, start + i step + m] h[m] (h reversed by the caller; values
    at or past column ``n`` of ``fine`` count as 0).

    One dot product of the taps with a contiguous run of ``fine`` per output, its sum
    reassociated so that the compiler vectorises it over the taps (measured: 0.10 ms per
    6 400 outputs of 97 taps, against 0.18 ms for the polyphase form that adds each tap
    to every output and 0.45 ms for the direct sum in order; the three agree to 1e-14).
    """
    ntap = h.shape[0]
    for q in range(fine.shape[0]):
        fq = fine[q]
        o = out[q]
        for i in range(count):
            j0 = start + i * step
            acc = 0.0
            if j0 + ntap <= n:
                seg = fq[j0 : j0 + ntap]
                for m in range(ntap):
                    acc += seg[m] * h[m]
            else:
                for m in range(ntap):
                    if j0 + m < n:
                        acc += fq[j0 + m] * h[m]
            o[i] = acc


@njit(cache=True)
def pick_columns_into(rows, columns, out, at):
    """out[at + i, j] = rows[i, columns[j]]; returns at + len(rows) (the caller's buffer
    holds the rows; one compiled call per step feed, no array made; numpy's fancy
    indexing costs 6 µs for the 50 rows of a 10 ms advance at 300 rpm, this 2 µs)."""
    for i in range(rows.shape[0]):
        for j in range(columns.shape[0]):
            out[at + i, j] = rows[i, columns[j]]
    return at + rows.shape[0]
