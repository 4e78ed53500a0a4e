"""Order analysis: angle-domain resampling, synchronous averages, order and frequency spectra.

The order base is the rotation of the ring relative to the carrier (the carrier for a
fixed ring, whatever the input; the ring for a fixed carrier): the mesh order is then
Z_ring, and the healthy, errorless signal at a sensor fixed to the reaction member
repeats every base revolution (docs/vibration.md, "Order bases").

:class:`OrderTracker` resamples a uniformly sampled signal at ``P`` equally spaced
angles per base revolution (a Kaiser-windowed sinc interpolator, low-passed to the
angle grid's Nyquist order when the grid is coarser than the samples), keeps whole
revolutions only, and averages them (synchronous average, McFadden 1987): whatever
is not synchronous with the base (noise, the non-integer orders of tooth faults) falls
as 1/sqrt(revolutions). :func:`amplitude_spectrum` is the plain spectrum of a whole
record, where the fault frequencies show.
"""

from __future__ import annotations

import functools
import math
from collections import deque

import numpy as np
from scipy import signal, special

from planetary_twin.vibration.sensor_kernel import njit

__all__ = [
    "OrderTracker",
    "order_spectrum",
    "amplitude_spectrum",
    "spectrum_peaks",
    "sideband_families",
    "default_points_per_revolution",
    "SIDEBANDS",
]

#: Sidebands on each side of a mesh harmonic in a family (Hanna et al. 2011's SER).
SIDEBANDS = 6
KAISER_BETA = 10.0
HALF_TAPS = 24  # interpolator half-width in samples at full band
#: Interpolator cut-off as a fraction of the sample rate's Nyquist frequency (0.45 fs:
#: above the sensor model's usable band, 0.31 fs); lower when the angle grid is coarser.
#: With β = 10 and 48 taps the pass band is flat to 1e-5 (test/vibration/test_orders.py).
CUTOFF = 0.9
#: Fractional positions of the polyphase table (weights linearly interpolated between
#: them: error below 1e-7 of the line at 0.4 fs).
PHASES = 256
#: Half-band stages that may halve the rate before the interpolator (each one when the
#: band the grid keeps is within HALFBAND_BAND of its input's Nyquist frequency), and the
#: stages' filter: 2 HALFBAND_CENTRE + 1 taps, 13 of them not zero (6 symmetric pairs and
#: the centre).
HALFBAND_STAGES = 4
HALFBAND_BAND = 0.25
HALFBAND_CENTRE = 11
#: Samples collected before :meth:`OrderTracker.push` resamples them (at 25.6 kHz, 1.6
#: times a second: the Python around each resampling, about 60 µs, then costs 0.1 ms per
#: model second instead of 0.4 with 4 096).
BATCH = 16384


def default_points_per_revolution(mesh_order: float, samples_per_revolution: float = 0.0) -> int:
    """Angle points per base revolution: a power of two with the Nyquist order at least
    four times three mesh orders (12 Z), and at least the samples per revolution (the
    grid then only interpolates, it never decimates)."""
    need = max(12.0 * mesh_order, samples_per_revolution, 256.0)
    return 1 << math.ceil(math.log2(need))


def order_spectrum(
    average: np.ndarray, rfft: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Orders 0..P/2 and their amplitudes (peak, in the signal's unit) of one revolution.

    Parameters
    ----------
    average : ndarray, (P,)
        One base revolution at equally spaced angles (a synchronous average).
    rfft : ndarray, optional
        ``np.fft.rfft(average)`` when the caller has it already.
    """
    x = np.asarray(average, dtype=float)
    p = x.size
    spec = (np.fft.rfft(x) if rfft is None else rfft) / p
    amp = 2.0 * np.abs(spec)
    amp[0] = abs(spec[0])
    if p % 2 == 0:
        amp[-1] = abs(spec[-1])
    return np.arange(amp.size), amp


def amplitude_spectrum(x: np.ndarray, sample_rate: float) -> tuple[np.ndarray, np.ndarray]:
    """Amplitude spectrum of a whole record (Hann window, amplitude-corrected: a sine
    of amplitude A on a bin shows A; between bins down to 0.85 A).

    Returns
    -------
    frequency_hz, amplitude : ndarray
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    if n < 2:
        return np.zeros(0), np.zeros(0)
    w = np.hanning(n)
    spec = np.fft.rfft((x - x.mean()) * w)
    amp = 2.0 * np.abs(spec) / w.sum()
    return np.fft.rfftfreq(n, 1.0 / sample_rate), amp


def spectrum_peaks(freq: np.ndarray, amp: np.ndarray, count: int = 50) -> list[dict]:
    """The ``count`` largest local maxima of a spectrum, largest first.

    A local maximum is larger than its left neighbour and not smaller than its right
    one (DC excluded).
    """
    if amp.size < 3:
        return []
    a = amp
    i = 1 + np.nonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:]))[0]
    top = i[np.argsort(a[i])[::-1][:count]]
    return [{"frequency_hz": float(freq[k]), "amplitude_m_s2": float(a[k])} for k in top]


def sideband_families(
    orders: np.ndarray,
    amps: np.ndarray,
    mesh_order: float,
    n_planets: int,
    sidebands: int = SIDEBANDS,
    harmonics: int | None = None,
) -> list[dict]:
    """Energy per sideband family of an order spectrum.

    Family ``h`` (h = 1, 2, ...) is the mesh harmonic ``h Z`` and its sidebands
    ``h Z ± m``, m = 1..``sidebands``; family 0 is orders 1..``sidebands`` (the carrier
    and planet-pass lines). Energies are mean squares (A²/2 per line) [m²/s⁴].

    Parameters
    ----------
    orders, amps : ndarray
        From :func:`order_spectrum` (``orders[k] == k``).
    mesh_order : float
        Z_ring (an integer for every arrangement).
    n_planets : int
        The number of planets; lines at multiples of it are the planet-pass orders
        (``planet_pass_energy``).
    sidebands : int
        Lines on each side.
    harmonics : int, optional
        Mesh harmonics to include (default: all whose family fits the spectrum).

    Returns
    -------
    list of dict
        ``{"harmonic", "order", "mesh_energy_m2_s4", "sideband_energy_m2_s4",
        "planet_pass_energy_m2_s4", "sidebands": [{"order", "amplitude_m_s2"}]}``.
    """
    a = np.asarray(amps, dtype=float)
    top = int(orders[-1]) if len(orders) else 0
    z = int(round(mesh_order))
    if harmonics is None:
        harmonics = max((top - sidebands) // max(z, 1), 0)
    out = []
    for h in range(0, harmonics + 1):
        c = h * z
        if c + sidebands > top:
            break
        side = [c + m for m in range(-sidebands, sidebands + 1) if m != 0 and c + m > 0]
        e_side = float(np.sum(a[side] ** 2) / 2.0)
        e_pp = float(np.sum([a[k] ** 2 / 2.0 for k in side if (k - c) % n_planets == 0]))
        out.append(
            {
                "harmonic": h,
                "order": c,
                "mesh_energy_m2_s4": float(a[c] ** 2 / 2.0) if h else 0.0,
                "sideband_energy_m2_s4": e_side,
                "planet_pass_energy_m2_s4": e_pp,
                "sidebands": [{"order": k, "amplitude_m_s2": float(a[k])} for k in side],
            }
        )
    return out


@njit(cache=True, fastmath={"reassoc"})
def _interpolate(x, pos, table, k, out):
    """out[c, g] = Σ_i x[c, b + i] w_i(pos[g] - b), b = floor(pos[g]), i = -k+1..k, with
    the weights linearly interpolated between two rows of the polyphase ``table``
    (indices clipped).

    As two dot products with the table's neighbouring rows, mixed once per point:
    ``(1 - r) Σ x t0 + r Σ x t1`` is the same sum as ``Σ x ((1 - r) t0 + r t1)`` (the
    reference, :func:`_interpolate_direct`, within 1e-15 of the values), two fused
    products a tap instead of four operations, and the sums may be reassociated, which
    lets the compiler vectorise them (measured: 256 -> 145 ns per point of 512 taps).
    """
    n = x.shape[1]
    m = pos.shape[0]
    taps = 2 * k
    phases = table.shape[0] - 1
    for c in range(x.shape[0]):
        xc = x[c]
        for g in range(m):
            b = int(math.floor(pos[g]))
            ph = (pos[g] - b) * phases
            p0 = int(ph)
            if p0 >= phases:
                p0 = phases - 1
            r = ph - p0
            t0 = table[p0]
            t1 = table[p0 + 1]
            j0 = b - k + 1
            a0 = 0.0
            a1 = 0.0
            if j0 >= 0 and j0 + taps <= n:
                xs = xc[j0 : j0 + taps]
                for i in range(taps):
                    a0 += xs[i] * t0[i]
                    a1 += xs[i] * t1[i]
            else:
                for i in range(taps):
                    v = xc[_clip(j0 + i, n)]
                    a0 += v * t0[i]
                    a1 += v * t1[i]
            out[c, g] = a0 * (1.0 - r) + a1 * r


@njit(cache=True)
def _halfband_stage(u, p0, taps, out):
    """One half-band stage: out[:, j] = u[:, p] / 2 + Σ_q taps[q] (u[:, p - d_q] +
    u[:, p + d_q]), d_q = 2 q + 1, p = p0 + 2 j (``p0``: the column of ``u`` under the
    first output, with all its taps in ``u``)."""
    for c in range(u.shape[0]):
        uc = u[c]
        for j in range(out.shape[1]):
            p = p0 + 2 * j
            acc = 0.5 * uc[p]
            for q in range(taps.shape[0]):
                d = 2 * q + 1
                acc += taps[q] * (uc[p - d] + uc[p + d])
            out[c, j] = acc


def _halve(x: np.ndarray, x0: int, stages: int) -> tuple[np.ndarray, int]:
    """``x`` (raw global index ``x0`` at column 0) through ``stages`` half-band stages:
    the decimated samples and the global index (in their own rate) of the first."""
    taps = _halfband_taps()
    c = HALFBAND_CENTRE
    u, s_u = x, x0
    for _ in range(stages):
        j0 = (s_u + c + 1) // 2  # the first output (global index) with all its taps
        j1 = (s_u + u.shape[1] - 1 - c) // 2  # and the last
        out = np.empty((u.shape[0], max(j1 - j0 + 1, 0)))
        _halfband_stage(u, 2 * j0 - s_u, taps, out)
        u, s_u = out, j0
    return u, s_u


@functools.lru_cache(maxsize=1)
def _halfband_taps() -> np.ndarray:
    """The odd-offset taps (offsets 1, 3, ..., HALFBAND_CENTRE) of the equiripple
    half-band filter of HALFBAND_CENTRE * 2 + 1 taps, pass band to 1/4 of the Nyquist
    frequency, stop band from 3/4 (measured: 5.9e-6 of ripple, -105 dB); the centre tap
    is 1/2 and the other even offsets are 0 (a half-band filter's)."""
    n = 2 * HALFBAND_CENTRE + 1
    h = signal.remez(n, [0.0, 0.125, 0.375, 0.5], [1.0, 0.0], fs=1.0, maxiter=200)
    taps = np.array([h[HALFBAND_CENTRE + d] for d in range(1, HALFBAND_CENTRE + 1, 2)])
    taps *= 0.25 / taps.sum()  # with the centre's 1/2, unit gain at order 0
    taps.setflags(write=False)
    return taps


@njit(cache=True)
def _grid_positions(a, g0, dg, out):
    """out[i] = the fractional sample index at which the angle ``a`` (non-decreasing)
    reaches the grid angle (g0 + i) dg; returns out[-1].

    ``np.interp((g0 + arange(m)) * dg, a, arange(n))`` to the bit (the same search and
    formula, clamped at both ends), in one walk along both sorted sequences and without
    the two index arrays of the buffer's length (25 600 samples at 300 rpm) numpy needs.
    """
    n = a.shape[0]
    j = 0
    for i in range(out.shape[0]):
        x = float(g0 + i) * dg
        while j + 1 < n and a[j + 1] <= x:
            j += 1
        if x < a[0]:
            out[i] = 0.0
        elif j + 1 >= n:
            out[i] = float(n - 1)
        else:
            slope = (float(j + 1) - float(j)) / (a[j + 1] - a[j])
            out[i] = slope * (x - a[j]) + float(j)
    return out[out.shape[0] - 1]


@njit(cache=True)
def _clip(j, n):
    """``j`` clipped to the indices 0..n-1."""
    if j < 0:
        return 0
    if j > n - 1:
        return n - 1
    return j


@njit(cache=True)
def _interpolate_direct(x, pos, table, k, out):
    """One grid point at a time (the reference of :func:`_interpolate`, for the tests)."""
    n = x.shape[1]
    phases = table.shape[0] - 1
    for g in range(pos.shape[0]):
        b = int(math.floor(pos[g]))
        ph = (pos[g] - b) * phases
        p0 = int(ph)
        if p0 >= phases:
            p0 = phases - 1
        r = ph - p0
        for c in range(x.shape[0]):
            acc = 0.0
            for i in range(2 * k):
                j = b - k + 1 + i
                if j < 0:
                    j = 0
                elif j > n - 1:
                    j = n - 1
                w = table[p0, i] * (1.0 - r) + table[p0 + 1, i] * r
                acc += x[c, j] * w
            out[c, g] = acc


@functools.lru_cache(maxsize=16)
def _polyphase_table(f: float, k: int) -> np.ndarray:
    """The interpolator's weights (read-only; shared by every tracker of the process, as
    the predicted and measured ones and the twins of a fleet: 5 ms to build at 300 rpm)."""
    u = np.arange(-k + 1, k + 1)[None, :] - np.linspace(0.0, 1.0, PHASES + 1)[:, None]
    w = f * np.sinc(f * u) * _kaiser(u / (k + 1))
    table = w / w.sum(axis=1, keepdims=True)
    table.setflags(write=False)
    return table


def _kaiser(u: np.ndarray) -> np.ndarray:
    inside = np.clip(1.0 - u * u, 0.0, None)
    return special.i0(KAISER_BETA * np.sqrt(inside)) / special.i0(KAISER_BETA)


class OrderTracker:
    """Streaming angle-domain resampling and synchronous average over whole revolutions.

    Parameters
    ----------
    mesh_order : float
        Z_ring (for the default grid and the families).
    revolutions : int
        Revolutions in the average (the last ones); ``ready()`` once that many are in.
    points_per_revolution : int, optional
        Angle grid; default :func:`default_points_per_revolution` of ``mesh_order``.
    channels : int
        Number of signals pushed together (sensors).

    Notes
    -----
    :meth:`push` takes uniformly sampled values and the (unwrapped, non-decreasing)
    base angle of every sample; the grid angles ``2π g / P`` are absolute, so the
    revolutions start at the multiples of 2π of the angle given. Pushing a record in
    pieces gives the same average as pushing it at once.
    """

    def __init__(
        self,
        mesh_order: float,
        revolutions: int = 8,
        points_per_revolution: int | None = None,
        channels: int = 1,
    ):
        if not (isinstance(revolutions, int) and revolutions >= 1):
            raise ValueError(f"revolutions must be an integer >= 1, got {revolutions!r}")
        self.mesh_order = float(mesh_order)
        self.revolutions = revolutions
        self.points = int(points_per_revolution or default_points_per_revolution(mesh_order))
        if self.points < 8:
            raise ValueError(f"points_per_revolution must be >= 8, got {self.points}")
        self.channels = int(channels)
        self.reset()

    def reset(self) -> None:
        """Forget all samples and revolutions."""
        self._x = np.zeros((self.channels, 0))
        self._a = np.zeros(0)
        self._x0 = 0  # global index of _x[:, 0]
        self._g: int | None = None  # next grid point
        self._current = np.zeros((self.channels, self.points))
        self._revs: deque = deque(maxlen=self.revolutions)
        self._rev_now: int | None = None  # the revolution being filled
        self._tables: dict = {}
        self._pending: list[tuple[np.ndarray, np.ndarray]] = []
        self._pending_n = 0
        self._completed = 0  # whole revolutions since the reset

    @property
    def completed(self) -> int:
        """Whole revolutions since the reset (processes what is pending)."""
        self.flush()
        return self._completed

    def ready(self) -> bool:
        """True once ``revolutions`` whole revolutions are in the average."""
        self.flush()
        return len(self._revs) >= self.revolutions

    def push(self, samples: np.ndarray, angle: np.ndarray) -> int:
        """Add samples and their base angles [rad]; returns the revolutions completed.

        Samples are processed in batches of at least :data:`BATCH` (the per-call cost
        of the resampling is then negligible at any push size); every reader
        (``completed``, ``ready``, ``average``, ...) processes what is pending first,
        so batching changes no result.

        Parameters
        ----------
        samples : ndarray, (n,) or (channels, n)
        angle : ndarray, (n,)
            Unwrapped base angle of every sample, non-decreasing.
        """
        x = np.atleast_2d(np.asarray(samples, dtype=float))
        a = np.asarray(angle, dtype=float)
        if x.shape[0] != self.channels or x.shape[1] != a.size:
            raise ValueError(
                f"expected ({self.channels}, n) samples with n angles, got {x.shape} and {a.shape}"
            )
        if a.size == 0:
            return 0
        self._pending.append((x, a))
        self._pending_n += a.size
        if self._pending_n < BATCH:
            return 0
        return self.flush()

    def flush(self) -> int:
        """Process the pending samples; returns the revolutions they completed."""
        if not self._pending:
            return 0
        self._x = np.concatenate([self._x] + [p[0] for p in self._pending], axis=1)
        self._a = np.concatenate([self._a] + [p[1] for p in self._pending])
        self._pending = []
        self._pending_n = 0
        n = self._a.size
        if n < 2 or self._a[-1] <= self._a[0]:
            return 0
        spr = 2 * math.pi * (n - 1) / (self._a[-1] - self._a[0])  # samples per revolution
        # far more samples than grid points: halve the rate first (each half-band stage
        # passes the band the grid keeps, at most HALFBAND_BAND of its input's Nyquist
        # frequency, and stops what would fold into it), so that the interpolator's taps
        # (about 48 per sample at its input rate) run at a fraction of the rate
        m = 0
        while m < HALFBAND_STAGES and self.points / spr * 2**m <= HALFBAND_BAND:
            m += 1
        step = 2**m
        spr_in = spr / step
        # the cut-off, rounded down to 1/64 of the Nyquist frequency: the samples per
        # revolution estimated from the buffer vary in their last digits from push to
        # push, and a table per value would be rebuilt at nearly every push
        frac = max(math.floor(min(CUTOFF, self.points / spr_in) * 64.0) / 64.0, 1.0 / 64.0)
        k = int(math.ceil(HALF_TAPS / frac))
        # raw samples a grid point needs on each side: the kernel's, the stages' own and
        # the rounding of each stage's first output to an even input (k without stages)
        reach = step * k + (HALFBAND_CENTRE + 1) * (step - 1)
        if n < 2 * reach + 2:
            return 0
        dg = 2 * math.pi / self.points
        if self._g is None:  # the first grid point with its reach of samples before it
            self._g = int(math.ceil(self._a[reach] / dg))
        g_end = int(math.floor(self._a[n - 1 - reach] / dg))  # and after it
        done = 0
        if g_end >= self._g:
            pos = np.empty(g_end + 1 - self._g)
            _grid_positions(self._a, self._g, dg, pos)
            x = np.ascontiguousarray(self._x)
            if m:
                x, first = _halve(x, self._x0, m)  # x[:, i] at raw index step (first + i)
                pos = (pos + self._x0) / step - first
            table = self._table(frac, k)
            vals = np.empty((self.channels, pos.size))
            _interpolate(x, pos, table, k, vals)
            done = self._store(self._g, vals)
            self._g = g_end + 1
            # keep what the next grid point needs
            next_pos = _grid_positions(self._a, self._g, dg, np.empty(1))
            drop = max(int(next_pos) - reach - 1, 0)
            self._x = self._x[:, drop:]
            self._a = self._a[drop:]
            self._x0 += drop
        return done

    def _table(self, frac: float, k: int) -> np.ndarray:
        """Interpolator weights at PHASES + 1 fractional positions (polyphase table)."""
        key = (round(frac, 4), k)
        if key not in self._tables:
            if len(self._tables) >= 8:  # a speed that wanders: keep the last few
                self._tables.pop(next(iter(self._tables)))
            self._tables[key] = _polyphase_table(*key)
        return self._tables[key]

    def _store(self, g0: int, vals: np.ndarray) -> int:
        """Put the values of the consecutive grid points ``g0, g0 + 1, ...`` into their
        revolutions; returns the revolutions completed (only whole ones count: those
        filled from their point 0, without a non-finite value)."""
        p = self.points
        done = 0
        m = vals.shape[1]
        i = 0
        g = int(g0)
        while i < m:
            r, col = divmod(g, p)
            take = min(p - col, m - i)
            if self._rev_now != r:  # a revolution starts (whole if at its point 0)
                self._rev_now = r
                self._current = np.full((self.channels, p), np.nan)
            self._current[:, col : col + take] = vals[:, i : i + take]
            i += take
            g += take
            if col + take == p:
                if not np.isnan(self._current).any():
                    self._revs.append(self._current)
                    self._completed += 1
                    done += 1
                self._rev_now = None
        return done

    def average(self) -> np.ndarray:
        """The synchronous average of the kept revolutions, ``(channels, P)`` (NaN if none)."""
        self.flush()
        if not self._revs:
            return np.full((self.channels, self.points), np.nan)
        return np.mean(np.stack(self._revs), axis=0)

    def last_revolution(self) -> np.ndarray:
        """The most recent whole revolution, ``(channels, P)`` (NaN if none)."""
        self.flush()
        if not self._revs:
            return np.full((self.channels, self.points), np.nan)
        return self._revs[-1].copy()

    def spectrum(self, channel: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Orders 0..P/2 (integers) and their amplitudes in the average [signal unit]."""
        return order_spectrum(self.average()[channel])
