"""Condition indicators of gear vibration, with their published definitions.

Sources (docs/vibration.md, "Indicators"): Lebold, McClintic, Campbell, Byington &
Maynard (2000), "Review of vibration analysis methods for gearbox diagnostics and
prognostics", Proc. 54th MFPT; Samuel & Pines (2005), J. Sound Vib. 282, 475-508;
Stewart (1977) for FM0 and FM4; Zakrajsek, Townsend & Decker (1993), NASA TM-105950,
for NA4; Hanna, Hatch, Kalb, Weiss & Luo (2011), GE Bently Nevada, Orbit 31(1), for the
sideband energy ratio.

On the record ``x`` (time samples): RMS ``sqrt(mean x²)``, peak ``max |x|``, crest
factor peak / RMS, kurtosis ``m4 / m2²`` about the mean (1.5 for a sine, 3 for
Gaussian noise). On the synchronous average ``s`` of one base revolution (P points,
orders k with amplitudes A_k; Z the mesh order):

- FM0 = (max s − min s) / Σ_h A_{hZ} (all mesh harmonics below P/2);
- FM4 = kurtosis of the difference signal ``d``: ``s`` without its regular components,
  i.e. order 0, the base orders 1 and 2, the mesh harmonics and their first-order
  sidebands hZ ± 1 (Lebold et al. 2000, Sec. 4.1.3);
- NA4 = ``m4(r) / (mean over the run of m2(r_j))²`` of the residual signal ``r``: ``s``
  without order 0, orders 1 and 2 and the mesh harmonics (the sidebands stay); the run's
  mean variance is that of ``variance_history`` (this record alone when not given);
- SER = Σ_{h=1..H} Σ_{i=1..6} (A_{hZ−i} + A_{hZ+i}) / Σ_{h=1..H} A_{hZ}, H = 3 (the first
  mesh harmonics; Hanna et al. use one harmonic, ``ser_by_harmonic`` gives each).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planetary_twin.vibration.orders import SIDEBANDS, order_spectrum
from planetary_twin.vibration.sensor_kernel import njit

__all__ = [
    "INDICATOR_KEYS",
    "indicators",
    "window_analysis",
    "WindowAnalysis",
    "kurtosis",
    "difference_signal",
    "residual_signal",
    "ser_by_harmonic",
    "SER_HARMONICS",
]

INDICATOR_KEYS = (
    "rms_m_s2",
    "peak_m_s2",
    "crest_factor",
    "kurtosis",
    "fm0",
    "fm4",
    "na4",
    "ser",
)
SER_HARMONICS = 3
SHAFT_ORDERS = (1, 2)  # the base orders removed with the mesh components
#: An amplitude below this fraction of the largest line is rounding, not a line (a
#: ratio with it in the denominator is undefined: NaN).
ZERO_AMPLITUDE = 1e-9


@njit(cache=True, fastmath={"reassoc"})
def _moments(x):
    """(mean of x², max |x|, m2, m4) of ``x`` about its mean, in two passes and no
    temporaries (numpy's eight passes and five temporaries of a 25 600-sample window cost
    0.1 ms hot and up to 1 ms in the live twin's cold caches; this 15 µs hot). The sums
    may be reassociated (vectorised): they differ from numpy's pairwise ones in the
    last digits. NaN everywhere when a value is not finite."""
    n = x.shape[0]
    s = 0.0
    ss = 0.0
    peak = 0.0
    for i in range(n):
        v = x[i]
        s += v
        ss += v * v
        a = abs(v)
        if a > peak:
            peak = a
    if not (math.isfinite(s) and math.isfinite(ss)):
        return math.nan, math.nan, math.nan, math.nan
    mean = s / n
    m2 = 0.0
    m4 = 0.0
    for i in range(n):
        d = x[i] - mean
        d2 = d * d
        m2 += d2
        m4 += d2 * d2
    return ss / n, peak, m2 / n, m4 / n


def _record_moments(x: np.ndarray) -> tuple[float, float, float, float]:
    if x.size == 0:
        return math.nan, math.nan, math.nan, math.nan
    return _moments(np.ascontiguousarray(x, dtype=float))


def kurtosis(x: np.ndarray) -> float:
    """Fourth standardised moment about the mean, ``m4 / m2²`` (NaN for a constant)."""
    _, _, m2, m4 = _record_moments(np.asarray(x, dtype=float))
    if not m2 > 0:
        return math.nan
    return float(m4 / (m2 * m2))


def _remove_orders(s: np.ndarray, orders: set[int]) -> np.ndarray:
    """``s`` without the given orders."""
    spec = np.fft.rfft(np.asarray(s, dtype=float))
    keep = np.ones(spec.size, bool)
    for k in orders:
        if 0 <= k < spec.size:
            keep[k] = False
    return np.fft.irfft(np.where(keep, spec, 0.0), n=len(s))


def _mesh_harmonics(p: int, mesh_order: float) -> list[int]:
    z = int(round(mesh_order))
    return [h * z for h in range(1, p // 2 // max(z, 1) + 1) if h * z <= p // 2]


def _difference_orders(p: int, mesh_order: float) -> set[int]:
    regular = {0, *SHAFT_ORDERS}
    for c in _mesh_harmonics(p, mesh_order):
        regular |= {c - 1, c, c + 1}
    return regular


def _residual_orders(p: int, mesh_order: float) -> set[int]:
    return {0, *SHAFT_ORDERS, *_mesh_harmonics(p, mesh_order)}


def difference_signal(average: np.ndarray, mesh_order: float) -> np.ndarray:
    """The synchronous average without order 0, orders 1-2, mesh harmonics and hZ ± 1."""
    return _remove_orders(average, _difference_orders(len(average), mesh_order))


def residual_signal(average: np.ndarray, mesh_order: float) -> np.ndarray:
    """The synchronous average without order 0, orders 1-2 and the mesh harmonics."""
    return _remove_orders(average, _residual_orders(len(average), mesh_order))


def ser_by_harmonic(
    orders: np.ndarray, amps: np.ndarray, mesh_order: float, harmonics: int = SER_HARMONICS
) -> list[float]:
    """Sideband energy ratio of each of the first mesh harmonics (Hanna et al. 2011)."""
    z = int(round(mesh_order))
    top = int(orders[-1])
    floor = ZERO_AMPLITUDE * float(np.max(amps)) if len(amps) else 0.0
    out = []
    for h in range(1, harmonics + 1):
        c = h * z
        if c + SIDEBANDS > top:
            break
        side = sum(amps[c - i] + amps[c + i] for i in range(1, SIDEBANDS + 1) if c - i > 0)
        out.append(float(side / amps[c]) if amps[c] > floor else math.nan)
    return out


def indicators(
    signal: np.ndarray,
    averaged: np.ndarray | None = None,
    mesh_order: float = 0.0,
    variance_history: Sequence[float] | np.ndarray | None = None,
) -> dict[str, float]:
    """The condition indicators of a record and of its synchronous average.

    Parameters
    ----------
    signal : ndarray
        The record (time samples) [m/s²].
    averaged : ndarray, optional
        Its synchronous average over whole base revolutions (P points); without it
        FM0, FM4, NA4 and SER are NaN.
    mesh_order : float
        The mesh order Z (Z_ring).
    variance_history : sequence of float or ndarray, optional
        Variances of the residual signal of earlier records of the run (NA4's
        normalisation; this record's is added).

    Returns
    -------
    dict
        Exactly :data:`INDICATOR_KEYS`; NaN where undefined (the caller maps NaN to
        ``null`` with a reason).
    """
    return window_analysis(signal, averaged, mesh_order, variance_history).indicators


@dataclass(frozen=True)
class WindowAnalysis:
    """What :func:`window_analysis` finds in a record and its synchronous average.

    Attributes
    ----------
    indicators : dict
        Exactly :data:`INDICATOR_KEYS` (as :func:`indicators`).
    orders, amplitudes : ndarray or None
        The average's order spectrum (as :func:`~planetary_twin.vibration.orders.
        order_spectrum`); ``None`` without an average.
    residual_variance : float
        Variance of the average's residual signal (NA4's run entry); NaN without one.
    """

    indicators: dict[str, float]
    orders: np.ndarray | None
    amplitudes: np.ndarray | None
    residual_variance: float


def window_analysis(
    signal: np.ndarray,
    averaged: np.ndarray | None = None,
    mesh_order: float = 0.0,
    variance_history: Sequence[float] | np.ndarray | None = None,
) -> WindowAnalysis:
    """:func:`indicators`, the average's order spectrum and its residual variance, from
    one FFT of the average and the order sets of :func:`_order_sets` (the live twin's
    window: one forward FFT instead of five and two inverse ones instead of three, 190
    against 410 µs hot)."""
    x = np.asarray(signal, dtype=float)
    nan = math.nan
    mean_square, peak, m2, m4 = _record_moments(x)
    rms = math.sqrt(mean_square) if mean_square >= 0 else nan
    out = {
        "rms_m_s2": rms,
        "peak_m_s2": peak,
        "crest_factor": peak / rms if rms > 0 else nan,
        "kurtosis": float(m4 / (m2 * m2)) if m2 > 0 else nan,
        "fm0": nan,
        "fm4": nan,
        "na4": nan,
        "ser": nan,
    }
    if averaged is None or not np.all(np.isfinite(averaged)) or mesh_order <= 0:
        return WindowAnalysis(out, None, None, nan)
    s = np.asarray(averaged, dtype=float)
    p = len(s)
    spec = np.fft.rfft(s)
    orders, amps = order_spectrum(s, spec)
    sets = _order_sets(p, float(mesh_order), orders.size)
    largest = float(np.max(amps))
    total = float(np.sum(amps[sets.mesh]))
    out["fm0"] = float((s.max() - s.min()) / total) if total > ZERO_AMPLITUDE * largest else nan
    out["fm4"] = kurtosis(np.fft.irfft(np.where(sets.keep_difference, spec, 0.0), n=p))
    r = np.fft.irfft(np.where(sets.keep_residual, spec, 0.0), n=p)
    _, _, m2, m4 = _moments(np.ascontiguousarray(r))
    # the run's variances and this one, in order (an array or a list: the same sum)
    prior = np.asarray([] if variance_history is None else variance_history, dtype=float)
    mean_var = float(np.mean(np.append(prior, m2)))
    out["na4"] = float(m4 / mean_var**2) if mean_var > 0 else nan
    num = float(np.sum(amps[sets.ser_sidebands]))
    den = float(np.sum(amps[sets.ser_mesh]))
    fits = sets.ser_mesh.size > 0
    out["ser"] = float(num / den) if fits and den > ZERO_AMPLITUDE * largest else nan
    return WindowAnalysis(out, orders, amps, float(m2))


@dataclass(frozen=True)
class _OrderSets:
    mesh: np.ndarray  # the mesh harmonics below P/2
    keep_difference: np.ndarray  # bins kept in the difference signal (FM4)
    keep_residual: np.ndarray  # bins kept in the residual signal (NA4)
    ser_mesh: np.ndarray  # the SER's mesh harmonics (those whose ±6 sidebands fit)
    ser_sidebands: np.ndarray  # and their sidebands


@functools.lru_cache(maxsize=32)
def _order_sets(p: int, mesh_order: float, bins: int) -> _OrderSets:
    """The orders each indicator takes or removes, for an average of ``p`` points (built
    once per grid and mesh order: the live twin's windows all have the same)."""

    def keep(removed: set[int]) -> np.ndarray:
        k = np.ones(bins, bool)
        k[[o for o in removed if 0 <= o < bins]] = False
        k.setflags(write=False)
        return k

    z = int(round(mesh_order))
    ser_mesh = [h * z for h in range(1, SER_HARMONICS + 1) if h * z + SIDEBANDS <= bins - 1]
    pairs = [(c - i, c + i) for c in ser_mesh for i in range(1, SIDEBANDS + 1) if c - i > 0]
    return _OrderSets(
        mesh=np.array(_mesh_harmonics(p, mesh_order), dtype=np.intp),
        keep_difference=keep(_difference_orders(p, mesh_order)),
        keep_residual=keep(_residual_orders(p, mesh_order)),
        ser_mesh=np.array(ser_mesh, dtype=np.intp),
        ser_sidebands=np.array([o for pair in pairs for o in pair], dtype=np.intp),
    )
