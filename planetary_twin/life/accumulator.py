"""Damage accumulator: mesh forces in, load spectra, Miner damage and remaining life out.

Each tooth engagement is one load cycle (0 -> peak -> 0, what rainflow counting finds
in a tooth's own stress history). :class:`LifeAccumulator` integrates the mesh phase
from the sun speed, takes the peak normal force of every mesh over each mesh period
(one engagement of one tooth of each gear of that mesh), converts it into the tooth
stresses of :mod:`planetary_twin.life.stress`, and adds per gear and failure mode:

- sun tooth: one cycle per planet and per revolution relative to the carrier, so the
  sun's spectrum is the union of its N meshes' and each mesh period counts 1/Z_s of a
  cycle for every sun tooth (likewise the ring with 1/Z_r);
- planet tooth: one engagement with the sun (one flank) and one with the ring (the
  other flank) per planet revolution, 1/Z_p cycles each. Pitting is counted per flank
  (the item is the worse flank). Its root sees reversed bending: the equivalent
  pulsating stress is ``hi / (1 - (1 - Y_M) lo / hi)`` (hi, lo the larger and smaller
  root stress of the two engagements), which is hi / Y_M for fully reversed bending
  (ISO 6336-3:2006 idler treatment, Y_M = 0.7) and hi when one flank is unloaded.

The damage itself is exact per cycle (not from the bins); the load-duration
distribution (ISO 6336-6: cycles per stress bin) is kept beside it (the planet root in
equivalent pulsating stress, its maximum in root stress). The state is plain
arrays (:meth:`LifeAccumulator.to_state`, JSON-ready) and the result does not depend on
how the time is cut into calls.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from planetary_twin.dynamics.kernels import njit
from planetary_twin.life.fatigue import SNCurve, sn_curve
from planetary_twin.life.stress import StressModel, stress_model
from planetary_twin.model.config import FatigueData, GearboxConfig
from planetary_twin.model.lumped import Model

__all__ = ["LifeAccumulator", "LifeItem", "config_hash", "STATE_VERSION"]

STATE_VERSION = 1
N_BINS = 64
PENDING_ROWS = 4096  # mesh periods held back before counting


@njit(cache=True)
def _close_periods(phase, force, base, open_peak, out, weight):  # pragma: no cover (numba)
    """Peak force of every mesh over each mesh period (one engagement per mesh).

    ``phase`` are the mesh cycles at the steps; the period ``floor(phase)`` open before
    the call (offset 0 from ``base``) continues with ``open_peak`` (updated in place).
    Closed periods go to ``out`` / ``weight`` (a step over several periods repeats the
    peak: weight > 1); returns their number.
    """
    cur = 0.0
    nc = 0
    m = force.shape[1]
    for i in range(phase.size):
        k = math.floor(phase[i]) - base
        if k != cur:
            for j in range(m):
                out[nc, j] = open_peak[j]
                open_peak[j] = force[i, j]
            weight[nc] = k - cur
            nc += 1
            cur = k
        else:
            for j in range(m):
                if force[i, j] > open_peak[j]:
                    open_peak[j] = force[i, j]
    return nc


@njit(cache=True)
def _close_periods_linear(  # noqa: PLR0913 - a numba kernel: raw arrays in
    t, t_prev, phase0, c, force, base, open_peak, out, weight
):  # pragma: no cover (numba)
    """:func:`_close_periods` with the phase ``phase0 + c (t - t_prev)`` of a constant
    speed computed on the way; returns -1 when the times go backwards."""
    cur = 0.0
    nc = 0
    m = force.shape[1]
    prev = t_prev
    for i in range(t.size):
        if t[i] < prev:
            return -1
        prev = t[i]
        k = math.floor(phase0 + c * (t[i] - t_prev)) - base
        if k != cur:
            for j in range(m):
                out[nc, j] = open_peak[j]
                open_peak[j] = force[i, j]
            weight[nc] = k - cur
            nc += 1
            cur = k
        else:
            for j in range(m):
                if force[i, j] > open_peak[j]:
                    open_peak[j] = force[i, j]
    return nc


@njit(cache=True)
def _equal_share_rows(peaks, weight, n, pbuf, pw, start):  # pragma: no cover (numba)
    """Rows ``start..`` of ``pbuf`` / ``pw``: each row of ``peaks`` with its first and its
    last ``n`` values replaced by their mean, and its weight.

    The mean is numpy's ``np.add.reduce(row[:n]) / n``: the values added in column
    order, then one division (test_life_monitor checks the bits against numpy)."""
    for i in range(peaks.shape[0]):
        for lo in (0, n):
            s = peaks[i, lo]
            for j in range(lo + 1, lo + n):
                s += peaks[i, j]
            q = s / n
            for j in range(lo, lo + n):
                pbuf[start + i, j] = q
        pw[start + i] = weight[i]


#: Planets up to which :meth:`LifeAccumulator.add_equal_share` computes the means in
#: its kernel: numpy adds so few values in column order (pairwise summation starts at 8).
EQUAL_SHARE_KERNEL_MAX_N = 7


@njit(cache=True)
def _count_kernel(  # noqa: PLR0913 - a numba kernel: raw arrays in
    p, w, coef, col_channel, col_weight, curve, y_m, damage, cycles, stress_max, spectrum
):  # pragma: no cover (numba)
    """Stresses, Miner damage, cycles, maxima and spectra of mesh periods, one pass.

    The column layout is that of ``LifeAccumulator._col_channel``: central-gear contact
    (2N meshes), central-gear bending (2N), planet contact (2N: sun flank, ring flank),
    planet bending (N, the rated stress of the two flanks: ``hi / (1 - (1 - y_m) lo /
    hi)``, i.e. ``hi`` for the ISO idler rule, y_m = 1). The S-N curve per channel is
    ``curve[channel] = (sigma_lim, knee, k, k2 or -1, static, bin)`` (each gear's
    material; the planet root's limit is Y_M sigma_FE under the idler rule):
    the same curve as :class:`planetary_twin.life.fatigue.SNCurve` (fatpack's arithmetic;
    a test checks both give the same Miner sums).
    """
    nrow, nm = p.shape
    n = nm // 2
    nb = spectrum.shape[1]
    for i in range(nrow):
        for col in range(7 * n):
            if col < 2 * n:
                m = col
                f = max(p[i, m], 0.0)
                s = coef[0, m] * math.sqrt(f)
                peak = s
            elif col < 4 * n:
                m = col - 2 * n
                s = coef[1, m] * max(p[i, m], 0.0)
                peak = s
            elif col < 6 * n:
                m = col - 4 * n
                s = coef[2, m] * math.sqrt(max(p[i, m], 0.0))
                peak = s
            else:
                j = col - 6 * n
                a = coef[3, j] * max(p[i, j], 0.0)
                b = coef[3, n + j] * max(p[i, n + j], 0.0)
                hi = max(a, b)
                lo = min(a, b)
                s = hi / (1.0 - (1.0 - y_m) * lo / hi) if hi > 0 else 0.0
                peak = hi
            ch = col_channel[col]
            c = w[i] * col_weight[col]
            cycles[ch] += c
            if peak > stress_max[ch]:
                stress_max[ch] = peak
            lim, knee, k, k2, static, width = (
                curve[ch, 0],
                curve[ch, 1],
                curve[ch, 2],
                curve[ch, 3],
                curve[ch, 4],
                curve[ch, 5],
            )
            idx = int(s / width)
            if idx > nb - 1:
                idx = nb - 1
            spectrum[ch, idx] += c
            se = min(s, static)
            if se <= 0.0:
                continue
            if se > lim:
                damage[ch] += c / (knee * (lim / se) ** k)
            elif k2 > 0.0:
                damage[ch] += c / (knee * (lim / se) ** k2)


#: Physical range of each quantity of a saved state (what a state outside it cannot be:
#: a Miner sum of a million lives, a century of operation, ...). Inclusive bounds.
STATE_BOUNDS: dict[str, tuple[float, float]] = {
    "damage": (0.0, 1e6),  # Miner sums: 1 is the end of life
    "mark_damage": (0.0, 1e6),
    "cycles": (0.0, 1e16),  # load cycles (1e14 in a century at 30 kHz)
    "stress_max": (0.0, 1e11),  # Pa
    "rate": (0.0, 1e9),  # damage per hour
    "force": (0.0, 1e10),  # N, a mesh period's running peak
    "phase": (0.0, 1e16),  # mesh cycles since the start
    "t_last": (-1e12, 1e12),  # s, model time of the last step fed
    "hours": (0.0, 1e6),  # h (114 years)
    "speed": (0.0, 1e5),  # rad/s
}


def _state_number(state: dict, key: str, bounds: tuple[float, float], nullable: bool = False):
    """A finite number of a saved state within ``bounds``; ValueError names the key."""
    value = state.get(key)
    if value is None and nullable:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{key}: expected a number, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and bounds[0] <= value <= bounds[1]):
        raise ValueError(f"{key}: {value!r} is outside [{bounds[0]:g}, {bounds[1]:g}]")
    return value


def _state_array(
    state: dict, key: str, shape: tuple[int, ...], bounds: tuple[float, float], nullable=False
) -> np.ndarray:
    """An array of a saved state: its shape, finite values within ``bounds`` (None -> NaN
    where ``nullable``); ValueError names the key, the index and the value."""
    raw = state.get(key)
    try:
        arr = np.array(
            raw if not nullable else _nulls_to_nan(raw), dtype=float, ndmin=1, copy=True
        )
    except (TypeError, ValueError):
        raise ValueError(f"{key}: expected numbers, got {str(raw)[:60]}") from None
    if arr.shape != shape:
        raise ValueError(f"{key}: expected shape {shape}, got {arr.shape}")
    check = arr[~np.isnan(arr)] if nullable else arr
    bad = ~(np.isfinite(check) & (check >= bounds[0]) & (check <= bounds[1]))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{key}: {check[k]!r} is outside [{bounds[0]:g}, {bounds[1]:g}] (value {k})"
        )
    return arr


def _nulls_to_nan(raw: Any) -> Any:
    return [math.nan if v is None else v for v in raw] if isinstance(raw, list) else raw


def config_hash(cfg: GearboxConfig) -> str:
    """SHA-256 of everything in a config that defines the gearbox (not its source path)."""
    d = dataclasses.asdict(cfg)
    d.pop("source", None)
    text = json.dumps(d, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class LifeItem:
    """Accumulated life of one gear in one failure mode."""

    gear: str  # "sun", "planet_1", ..., "ring"
    mode: str  # "contact" or "bending"
    damage: float  # Miner sum of the worst tooth (flank) so far
    damage_per_hour: float  # over the last window (the current duty); NaN if no time
    mean_damage_per_hour: float  # over all accumulated hours
    remaining_life_h: float  # (1 - damage) / damage_per_hour; inf if no damage
    design_life_per_hour: float  # damage_per_hour * design_life_h (1: on design)
    stress_max_mpa: float
    cycles: float  # tooth cycles counted
    cycles_per_hour: float  # from the kinematics at the last speed
    sn: dict
    flank: str | None = None  # planets' contact: "sun side" or "ring side"

    def to_dict(self) -> dict:
        """JSON-ready (inf / NaN as None)."""
        out = dataclasses.asdict(self)
        for k, v in out.items():
            if isinstance(v, float) and not math.isfinite(v):
                out[k] = None
        return out


class LifeAccumulator:
    """Load spectra and Miner damage per gear and mode from per-step mesh forces.

    Parameters
    ----------
    model : Model
        The gear set (needs tooth geometry).
    design_life_h : float
        Design life [h]: the damage rate 1 / design_life_h consumes it exactly.
    fatigue : FatigueData, optional
        Default ``model.config.fatigue``.
    """

    def __init__(
        self, model: Model, design_life_h: float = 20000.0, fatigue: FatigueData | None = None
    ):
        if not (math.isfinite(design_life_h) and design_life_h > 0):
            raise ValueError(
                f"design_life_h must be a positive number of hours, got {design_life_h!r}"
            )
        self.model = model
        self.design_life_h = float(design_life_h)
        self.fatigue = fatigue if fatigue is not None else model.config.fatigue
        self.stress: StressModel = stress_model(model, self.fatigue)
        self.config_hash = config_hash(model.config)
        n = self.n = model.n_planets
        t = model.teeth
        if t is None:
            raise ValueError("the fatigue life needs tooth geometry (gears: in the config)")
        self.z = {"sun": t["sun"], "planet": t["planet"], "ring": t["ring"]}
        self.curves: dict[str, SNCurve] = {
            "contact": sn_curve(self.fatigue, "contact"),
            "bending": sn_curve(self.fatigue, "bending"),
            "bending_reversed": sn_curve(self.fatigue, "bending", reversed_bending=True),
        }
        # planet root: ISO 6336-3's idler rule (the higher flank's stress against
        # Y_M sigma_FE; y_m = 1 in the kernel) or the interpolated equivalent stress
        # hi / (1 - (1 - Y_M) lo / hi) against sigma_FE (rating.planet_bending)
        self.planet_bending = self.fatigue.planet_bending
        idler = self.planet_bending == "iso_idler"
        self.y_m = 1.0 if idler else self.fatigue["reversed_bending_factor"]
        # channels: sun c/b, ring c/b, then per planet: contact sun flank, contact ring
        # flank, bending (equivalent pulsating stress)
        self.channels = ["sun/contact", "sun/bending", "ring/contact", "ring/bending"]
        for j in range(n):
            p = f"planet_{j + 1}"
            self.channels += [f"{p}/contact/sun", f"{p}/contact/ring", f"{p}/bending"]
        self._mode = np.array([c.split("/")[1] for c in self.channels])
        # Column layout of the stress matrix of count(): sun contact (N meshes), ring
        # contact (N), sun bending (N), ring bending (N) -- from the central-gear
        # constants over all 2N meshes --, planet contact sun flank (N), ring flank (N),
        # planet bending (N, equivalent pulsating stress).
        ch = {c: i for i, c in enumerate(self.channels)}
        pl = [f"planet_{j + 1}" for j in range(n)]
        names = (
            ["sun/contact"] * n
            + ["ring/contact"] * n
            + ["sun/bending"] * n
            + ["ring/bending"] * n
            + [f"{q}/contact/sun" for q in pl]
            + [f"{q}/contact/ring" for q in pl]
            + [f"{q}/bending" for q in pl]
        )
        self._col_channel = np.array([ch[c] for c in names])
        self._col_mode = np.array([c.split("/")[1] for c in names])
        zs, zp, zr = t["sun"], t["planet"], t["ring"]
        self._col_weight = np.array(
            [1 / zs] * n + [1 / zr] * n + [1 / zs] * n + [1 / zr] * n + [1 / zp] * (3 * n)
        )
        # per mode (0 contact, 1 bending): sigma_lim, knee, k, k beyond the knee (< 0:
        # endurance limit), static stress, bin width of the spectrum
        # the S-N curve of each channel: its gear's material
        self.channel_curves: list[SNCurve] = []
        for c in self.channels:
            gear, mode = c.split("/")[:2]
            fg = self.fatigue.for_gear(gear)
            planet_root = gear.startswith("planet") and mode == "bending"
            self.channel_curves.append(sn_curve(fg, mode, reversed_bending=planet_root and idler))
        self._curve_params = np.array(
            [
                [
                    c.sigma_lim,
                    c.knee_cycles,
                    c.exponent,
                    -1.0 if c.exponent_beyond_knee is None else c.exponent_beyond_knee,
                    c.static_stress,
                    c.static_stress / N_BINS,
                ]
                for c in self.channel_curves
            ]
        )
        sm = self.stress
        self._coef = np.ascontiguousarray(
            np.vstack(
                [
                    sm.c_contact_central,
                    sm.c_bending_central,
                    sm.c_contact_planet,
                    sm.c_bending_planet,
                ]
            )
        )
        self.edges = {
            m: np.linspace(0.0, self.curves[m].static_stress, N_BINS + 1)
            for m in ("contact", "bending")
        }
        self.channel_edges = [
            np.linspace(0.0, c.static_stress, N_BINS + 1) for c in self.channel_curves
        ]
        self._f_per_speed = abs(
            model.toothed_mesh_frequency(1.0)
        )  # mesh frequency per rad/s of the sun
        # called with (peak forces, periods) of the mesh periods each feed closes
        self.on_closed: Callable[[np.ndarray, np.ndarray], None] | None = None
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget everything accumulated (a new gearbox)."""
        nc = len(self.channels)
        self.phase = 0.0  # mesh cycles since the start (integrated)
        self.t_last: float | None = None
        self.open_peak = np.zeros(2 * self.n)  # running max of the open mesh period
        self.damage = np.zeros(nc)
        self.cycles = np.zeros(nc)
        self.stress_max = np.zeros(nc)
        self.spectrum = np.zeros((nc, N_BINS))
        self.hours = 0.0
        self.mark_damage = np.zeros(nc)  # at the start of the current window
        self.mark_hours = 0.0
        self.rate = np.full(nc, np.nan)  # damage per hour over the last closed window
        self.last_speed = 0.0
        self._pbuf = np.zeros((PENDING_ROWS + 8192, 2 * self.n))  # held mesh periods
        self._pw = np.zeros(PENDING_ROWS + 8192)
        self._np = 0

    def restart_stream(self) -> None:
        """The forces stop being continuous (the stepper was reset, a new process):
        the partial mesh period in progress is dropped and the phase starts again."""
        self.phase = 0.0
        self.t_last = None
        self.open_peak = np.zeros(2 * self.n)

    def to_state(self) -> dict[str, Any]:
        """Everything accumulated, JSON-ready (lists and floats)."""
        self.flush()
        return {
            "version": STATE_VERSION,
            "config_hash": self.config_hash,
            "channels": list(self.channels),
            "design_life_h": self.design_life_h,
            "phase": self.phase,
            "t_last": self.t_last,
            "open_peak": self.open_peak.tolist(),
            "damage": self.damage.tolist(),
            "cycles": self.cycles.tolist(),
            "stress_max": self.stress_max.tolist(),
            "spectrum": self.spectrum.tolist(),
            "hours": self.hours,
            "mark_damage": self.mark_damage.tolist(),
            "mark_hours": self.mark_hours,
            "rate": [None if not math.isfinite(r) else r for r in self.rate],
            "last_speed": self.last_speed,
        }

    def load_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`to_state`; refuses a state of another gearbox or layout.

        Raises
        ------
        ValueError
            Another config (hash), another version or another set of channels.
        """
        if state.get("version") != STATE_VERSION:
            raise ValueError(
                f"life state version {state.get('version')!r}, expected {STATE_VERSION}"
            )
        if state.get("config_hash") != self.config_hash:
            raise ValueError(
                "the life state belongs to another gearbox config (config hash "
                f"{str(state.get('config_hash'))[:12]}..., this config "
                f"{self.config_hash[:12]}...); "
                "use the state file of this gearbox or reset it"
            )
        if state.get("channels") != self.channels:
            raise ValueError("the life state has other channels than this gearbox")
        nc, nm = len(self.channels), 2 * self.n
        arrays = {
            key: _state_array(state, key, (nc,), STATE_BOUNDS[key])
            for key in ("damage", "cycles", "stress_max", "mark_damage")
        }
        spectrum = _state_array(state, "spectrum", (nc, N_BINS), STATE_BOUNDS["cycles"])
        open_peak = _state_array(state, "open_peak", (nm,), STATE_BOUNDS["force"])
        rate = _state_array(state, "rate", (nc,), STATE_BOUNDS["rate"], nullable=True)
        phase = _state_number(state, "phase", STATE_BOUNDS["phase"])
        t_last = _state_number(state, "t_last", STATE_BOUNDS["t_last"], nullable=True)
        hours = _state_number(state, "hours", STATE_BOUNDS["hours"])
        mark_hours = _state_number(state, "mark_hours", STATE_BOUNDS["hours"])
        last_speed = _state_number(state, "last_speed", STATE_BOUNDS["speed"])
        if mark_hours > hours:
            raise ValueError(f"mark_hours {mark_hours!r} is after hours {hours!r}")
        bad = np.flatnonzero(arrays["mark_damage"] > arrays["damage"])
        if bad.size:
            k = int(bad[0])
            raise ValueError(
                f"mark_damage[{k}] ({arrays['mark_damage'][k]!r}) exceeds damage[{k}] "
                f"({arrays['damage'][k]!r}): damage never decreases"
            )
        self._np = 0
        self.phase = phase
        self.t_last = t_last
        self.open_peak = open_peak
        for key, value in arrays.items():
            setattr(self, key, value)
        self.spectrum = spectrum
        self.hours = hours
        self.mark_hours = mark_hours
        self.rate = rate
        self.last_speed = last_speed

    # -------------------------------------------------------------- feeding
    def feed(self, t: np.ndarray, force: np.ndarray, sun_speed: float | np.ndarray) -> int:
        """Add consecutive steps of the stepper.

        Parameters
        ----------
        t : ndarray (k,)
            Model times of the steps [s], increasing, continuing the previous call.
        force : ndarray (k, 2N)
            Normal mesh forces [N] at those times (every step: ``Recording(every=1)``).
        sun_speed : float or ndarray (k,)
            Absolute sun speed over each step [rad/s].

        Returns
        -------
        int
            Mesh periods closed (engagements counted per mesh).
        """
        t = np.asarray(t, dtype=float)
        if t.size == 0:
            return 0
        force = np.asarray(force, dtype=float)
        if force.shape != (t.size, 2 * self.n):
            force = force.reshape(t.size, 2 * self.n)
        t_prev = float(t[0]) if self.t_last is None else self.t_last
        self._reserve(t.size + 1)
        start = self._np
        out, weight = self._pbuf[start:], self._pw[start:]
        base = float(math.floor(self.phase))
        if isinstance(sun_speed, float) or np.ndim(sun_speed) == 0:  # one speed (common)
            self.last_speed = float(sun_speed)
            c = abs(self.last_speed) * self._f_per_speed
            nc = _close_periods_linear(
                t, t_prev, self.phase, c, force, base, self.open_peak, out, weight
            )
            if nc < 0:
                raise ValueError("times must increase and continue the previous call")
            phase_end = self.phase + c * (float(t[-1]) - t_prev)
        else:
            if t[0] < t_prev or (t.size > 1 and (t[1:] < t[:-1]).any()):
                raise ValueError("times must increase and continue the previous call")
            speed = np.broadcast_to(np.asarray(sun_speed, dtype=float), t.shape)
            self.last_speed = float(speed[-1])
            dt = np.diff(t, prepend=t_prev)
            phase = self.phase + np.cumsum(np.abs(speed) * self._f_per_speed * dt)
            nc = _close_periods(phase, force, base, self.open_peak, out, weight)
            phase_end = float(phase[-1])
        self.phase = phase_end
        self.t_last = float(t[-1])
        self.hours += (self.t_last - t_prev) / 3600.0
        if nc == 0:
            return 0
        # The stresses, S-N and spectra of the closed periods are computed in batches
        # (count is additive): the per-call cost stays that of the peak extraction.
        self._np += nc
        if self.on_closed is not None:
            self.on_closed(out[:nc], weight[:nc])
        closed = int(weight[:nc].sum())
        if self._np >= PENDING_ROWS:
            self.flush()
        return closed

    def _reserve(self, rows: int) -> None:
        """Room for ``rows`` more pending mesh periods (counting what is held first)."""
        if self._np + rows <= self._pbuf.shape[0]:
            return
        self.flush()
        if rows > self._pbuf.shape[0]:
            self._pbuf = np.zeros((rows, 2 * self.n))
            self._pw = np.zeros(rows)

    def add_pending(self, peaks: np.ndarray, weight: np.ndarray) -> None:
        """Hold mesh periods (peak forces, periods) for the next :meth:`flush`."""
        k = weight.size
        self._reserve(k)
        self._pbuf[self._np : self._np + k] = peaks
        self._pw[self._np : self._np + k] = weight
        self._np += k
        if self._np >= PENDING_ROWS:
            self.flush()

    def add_equal_share(self, peaks: np.ndarray, weight: np.ndarray) -> None:
        """Hold mesh periods at the equal share for the next :meth:`flush`: each row's
        sun meshes (its first N values) and ring meshes (its last N) replaced by their
        mean (what :class:`~planetary_twin.life.monitor.LifeMonitor` counts in its
        reference), without a Python-level numpy call per half."""
        n = self.n
        if n > EQUAL_SHARE_KERNEL_MAX_N or peaks.shape[1] != 2 * n:
            q = np.empty_like(peaks)
            np.divide(np.add.reduce(peaks[:, :n], axis=1, keepdims=True), n, out=q[:, :n])
            np.divide(np.add.reduce(peaks[:, n:], axis=1, keepdims=True), n, out=q[:, n:])
            self.add_pending(q, weight)
            return
        k = weight.size
        self._reserve(k)
        _equal_share_rows(peaks, weight, n, self._pbuf, self._pw, self._np)
        self._np += k
        if self._np >= PENDING_ROWS:
            self.flush()

    def flush(self) -> None:
        """Count the mesh periods held back by :meth:`feed` (every output method calls it)."""
        if self._np == 0:
            return
        k, self._np = self._np, 0
        self.count(self._pbuf[:k], self._pw[:k])

    def count(self, peak_force: np.ndarray, periods: np.ndarray | float) -> None:
        """Add mesh periods of given peak forces (the quasi-static path calls this directly).

        Parameters
        ----------
        peak_force : ndarray (c, 2N)
            Peak normal force of each mesh in each period [N].
        periods : ndarray (c,) or float
            Number of mesh periods each row stands for.
        """
        p = np.ascontiguousarray(np.atleast_2d(np.asarray(peak_force, dtype=float)))
        w = np.ascontiguousarray(np.broadcast_to(np.asarray(periods, dtype=float), (p.shape[0],)))
        if p.shape[0] == 0:
            return
        _count_kernel(
            p,
            w,
            self._coef,
            self._col_channel,
            self._col_weight,
            self._curve_params,
            self.y_m,
            self.damage,
            self.cycles,
            self.stress_max,
            self.spectrum,
        )

    def add_hours(self, hours: float, sun_speed: float) -> None:
        """Account time spent outside :meth:`feed` (the quasi-static path) [h]."""
        self.hours += float(hours)
        self.last_speed = float(sun_speed)

    # -------------------------------------------------------------- outputs
    def mark_window(self) -> np.ndarray:
        """Close the current window: its damage rate becomes the current duty's.

        Returns
        -------
        ndarray
            Damage per hour of each channel over the window (NaN if no time passed).
        """
        self.flush()
        dh = self.hours - self.mark_hours
        if dh > 0:
            self.rate = (self.damage - self.mark_damage) / dh
        self.mark_damage = self.damage.copy()
        self.mark_hours = self.hours
        return self.rate

    def cycles_per_hour(self, sun_speed: float) -> dict[str, float]:
        """Tooth load cycles per hour from the kinematics at a sun speed [rad/s].

        A sun tooth meets N planets per revolution relative to the carrier
        (N f_m / Z_s), a ring tooth likewise (N f_m / Z_r), a planet tooth has one sun
        and one ring engagement per revolution (f_m / Z_p each); f_m the mesh frequency.
        """
        fm = abs(sun_speed) * self._f_per_speed * 3600.0
        return {
            "sun": self.n * fm / self.z["sun"],
            "ring": self.n * fm / self.z["ring"],
            "planet": fm / self.z["planet"],
        }

    def items(self, rate: np.ndarray | None = None) -> list[LifeItem]:
        """Life per gear and mode (sun, planet_1..N, ring; contact, bending).

        Parameters
        ----------
        rate : ndarray, optional
            Damage per hour per channel; default the last window's (:meth:`mark_window`).
        """
        self.flush()
        rate = self.rate if rate is None else rate
        mean = self.damage / self.hours if self.hours > 0 else np.full(len(self.channels), np.nan)
        cph = self.cycles_per_hour(self.last_speed)
        idx = {c: i for i, c in enumerate(self.channels)}
        out = []
        gears = ["sun"] + [f"planet_{j + 1}" for j in range(self.n)] + ["ring"]
        for g in gears:
            for mode in ("contact", "bending"):
                flank = None
                if g.startswith("planet") and mode == "contact":
                    a, b = idx[f"{g}/contact/sun"], idx[f"{g}/contact/ring"]
                    i = a if self.damage[a] >= self.damage[b] else b
                    flank = "sun side" if i == a else "ring side"
                else:
                    i = idx[f"{g}/{mode}"]
                curve = self.channel_curves[i]
                stress_max = self.stress_max[i]
                r = float(rate[i])
                remaining = (1.0 - self.damage[i]) / r if r > 0 else math.inf
                out.append(
                    LifeItem(
                        gear=g,
                        mode=mode,
                        damage=float(self.damage[i]),
                        damage_per_hour=r,
                        mean_damage_per_hour=float(mean[i]),
                        remaining_life_h=max(remaining, 0.0),
                        design_life_per_hour=r * self.design_life_h,
                        stress_max_mpa=stress_max * 1e-6,
                        cycles=float(self.cycles[i]),
                        cycles_per_hour=cph["planet" if g.startswith("planet") else g],
                        sn=curve.to_dict(),
                        flank=flank,
                    )
                )
        return out
