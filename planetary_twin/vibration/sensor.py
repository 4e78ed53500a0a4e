"""The predicted acceleration at accelerometers fixed on the ring / housing.

For sensor ``s`` at the fixed-frame angle ``θ_s`` with the unit direction ``d_s``
(radial outward or tangential counter-clockwise) the predicted acceleration is

``a_s(t) = d_s · p̈_R(t) [+ R_b,R θ̈_R(t) when tangential]
           + (1 / m_eff) Σ_j w(θ_j(t) − θ_s) c_s F̃_j(t)``

- ``p_R``: the ring centre's translation in the fixed frame (the model's ``x_R, y_R``
  live in the carrier frame, rotated by the carrier angle when the ring is fixed);
  its second derivative is the central second difference of the recorded steps
  (Newmark: ``x[n+1] − 2x[n] + x[n−1] = dt²/4 (a[n+1] + 2a[n] + a[n−1])``);
- the transfer path of McFadden & Smith (1985): the ring-mesh force of planet j,
  ``F̃_j`` (its static part removed by a first-order high-pass of corner
  ``highpass_hz``: a constant load produces no acceleration), projected on the local
  direction of the ring at the planet (``c = cos βb sin α_r`` radially outward,
  ``−cos βb cos α_r`` tangentially), weighted by a window ``w`` of the planet's
  angular distance to the sensor (``θ_j = θ_C + ψ_j + e_yj / R_C``), divided by an
  effective mass ``m_eff`` (default: the ring mass times the window's mean over the
  circle, i.e. the ring's share under one planet; docs/vibration.md).

The step-rate signal (piecewise linear between the integration steps) is averaged
over boxes of ``1 / (L fs)`` (integrate and dump, exact for the piecewise-linear
signal, whatever the step), low-passed by a linear-phase FIR (with the
box droop compensated: within 0.002 dB to 0.31 fs, −0.7 dB at 0.4 fs, −6 dB at 0.5 fs,
below −78 dB from 0.69 fs, so nothing aliases below 0.31 fs) and decimated to ``fs``:
the usable band is 0 to 0.31 fs (8 kHz at 25.6 kHz), as that of an acquisition system.
The samples fall on the multiples of ``1 / fs`` of model time; the output lags the last
fed step by the FIR's half length (about 1 ms at 25.6 kHz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal as sps

from planetary_twin.dynamics.kernels import REC_T, REC_X
from planetary_twin.model.config import GearboxConfig
from planetary_twin.model.lumped import Model, body_index
from planetary_twin.vibration import sensor_kernel

__all__ = ["SensorSettings", "SensorModel", "settings_from_config", "window", "OVERSAMPLING"]

#: Fine grid per output sample of the anti-aliasing stage.
OVERSAMPLING = 4
#: FIR taps per output sample (97 taps at L = 4, Kaiser β = 8; response in the module doc).
TAPS_PER_SAMPLE = 24
PASS_EDGE = 0.4  # of fs: flat (box droop compensated) up to here
STOP_EDGE = 0.6  # of fs: the design's stop edge (measured: -23 dB here, -78 dB from 0.69)


@dataclass(frozen=True)
class SensorSettings:
    """What the sensor model needs (SI), from :func:`settings_from_config`.

    Attributes
    ----------
    sample_rate : float
        Output sample rate [Hz].
    angles : tuple of float
        Sensor angles in the fixed frame [rad], counter-clockwise from planet 1 at t = 0.
    directions : tuple of str
        ``"radial"`` or ``"tangential"`` per sensor.
    window_shape : str
        ``"hann"``, ``"rectangular"`` or ``"triangular"``.
    window_width : float
        Full width of the window [rad] (support of the non-zero part).
    transfer_mass : float or None
        Effective mass of the transfer path [kg]; ``None``: the ring mass times the
        window's mean over the circle.
    highpass : float
        Corner of the high-pass on the mesh forces [Hz].
    """

    sample_rate: float = 25600.0
    angles: tuple[float, ...] = (0.0,)
    directions: tuple[str, ...] = ("radial",)
    window_shape: str = "hann"
    window_width: float = math.pi
    transfer_mass: float | None = None
    highpass: float = 1.0


def settings_from_config(
    cfg: GearboxConfig, angles_deg: list[float] | None = None
) -> SensorSettings:
    """The sensor settings of a config's ``vibration:`` section (defaults when absent).

    Parameters
    ----------
    cfg : GearboxConfig
    angles_deg : list of float, optional
        Sensor angles [deg] replacing the configured sensors (all radial unless the
        configured sensor at the same index says otherwise).
    """
    v = cfg.vibration
    angles = tuple(s.angle for s in v.sensors)
    directions = tuple(s.direction for s in v.sensors)
    if angles_deg:
        angles = tuple(math.radians(a) for a in angles_deg)
        directions = tuple(
            v.sensors[i].direction if i < len(v.sensors) else "radial" for i in range(len(angles))
        )
    width = v.window_width
    if width is None:
        width = min(4 * math.pi / cfg.n_planets, 2 * math.pi)
    return SensorSettings(
        sample_rate=v.sample_rate,
        angles=angles,
        directions=directions,
        window_shape=v.window_shape,
        window_width=width,
        transfer_mass=v.transfer_mass,
        highpass=v.highpass,
    )


def window(delta: np.ndarray, shape: str, width: float) -> np.ndarray:
    """The transfer-path window at angular distances ``delta`` [rad] (any real values).

    ``delta`` is wrapped to [−π, π); the window is 1 at 0 and 0 beyond ``width / 2``:
    ``hann``: ``(1 + cos(2π δ / W)) / 2``; ``triangular``: ``1 − 2|δ| / W``;
    ``rectangular``: 1 (½ at the edges).
    """
    d = np.abs((np.asarray(delta, dtype=float) + math.pi) % (2 * math.pi) - math.pi)
    half = 0.5 * width
    if shape == "hann":
        return np.where(d < half, 0.5 * (1.0 + np.cos(math.pi * d / half)), 0.0)
    if shape == "triangular":
        return np.clip(1.0 - d / half, 0.0, None)
    if shape == "rectangular":
        return np.where(d < half, 1.0, np.where(d == half, 0.5, 0.0))
    raise ValueError(f"unknown window shape {shape!r}")


def window_mean(shape: str, width: float) -> float:
    """Mean of :func:`window` over the circle (its integral over 2π)."""
    fraction = min(width, 2 * math.pi) / (2 * math.pi)
    return fraction * {"hann": 0.5, "triangular": 0.5, "rectangular": 1.0}[shape]


def _fir(sample_rate: float, L: int) -> np.ndarray:
    """The linear-phase anti-aliasing FIR at the fine rate ``L fs`` (odd length)."""
    ntaps = TAPS_PER_SAMPLE * L + 1
    fine = L * sample_rate
    f_pass = np.linspace(0.0, PASS_EDGE * sample_rate, 41)
    gain_pass = 1.0 / np.sinc(f_pass / fine)  # the box average's droop
    freq = np.concatenate([f_pass, [STOP_EDGE * sample_rate, 0.5 * fine]])
    gain = np.concatenate([gain_pass, [0.0, 0.0]])
    h = sps.firwin2(ntaps, freq, gain, window=("kaiser", 8.0), fs=fine)
    return np.asarray(h / h.sum(), dtype=float)


class SensorModel:
    """Streaming predicted accelerometer signal from the stepper's recorded rows.

    Parameters
    ----------
    model : Model
    settings : SensorSettings
        From :func:`settings_from_config`.

    Notes
    -----
    :meth:`feed` takes the rows of one advance (every step recorded,
    ``Stepper.record_rows()`` layout) with the sun speed held over them, and returns
    the new samples; feeding the same rows in any number of pieces gives the same
    samples. ``sample_angles`` holds the order-base angle (carrier, or ring for a fixed
    carrier; see :func:`order_base_speed`) of the samples the last :meth:`feed` returned.
    """

    def __init__(self, model: Model, settings: SensorSettings):
        self.model = model
        self.settings = settings
        n = model.n_planets
        self._n = n
        nd = model.ndof
        self.n_sensors = len(settings.angles)
        if self.n_sensors == 0 or len(settings.directions) != self.n_sensors:
            raise ValueError("give one direction per sensor, at least one sensor")
        ring = body_index("ring")
        self._col_ring = REC_X + ring  # x_R, y_R, θ_R
        self._col_force = REC_X + nd + n  # ring meshes N..2N-1
        #: The record columns the model reads (t, the ring's x, y, θ, the N ring-mesh
        #: forces): :meth:`compact` keeps only these, ``feed(..., compact=True)`` takes them.
        self.columns = np.array(
            [REC_T, *range(self._col_ring, self._col_ring + 3)]
            + list(range(self._col_force, self._col_force + n)),
            dtype=np.intp,
        )
        self.rotating_frame = model.reaction_member == "ring"
        rc = model.base_radius["carrier"]
        self.planet_angles = np.asarray(model.psi, dtype=float) + np.asarray(
            model.error_tangential, dtype=float
        ) / (rc + np.asarray(model.error_radial, dtype=float))
        cb = model.cos_beta_b
        a_r = model.alpha_ring
        self.theta_s = np.asarray(settings.angles, dtype=float)
        radial = np.array([d == "radial" for d in settings.directions])
        self._radial = radial
        self._coef = np.ascontiguousarray(
            np.where(radial, cb * math.sin(a_r), -cb * math.cos(a_r)), dtype=float
        )
        # sensor axes in the fixed frame
        self._axis = np.stack(
            [
                np.where(radial, np.cos(self.theta_s), -np.sin(self.theta_s)),
                np.where(radial, np.sin(self.theta_s), np.cos(self.theta_s)),
            ],
            axis=1,
        )
        self._r_rot = np.ascontiguousarray(np.where(radial, 0.0, model.base_radius["ring"]))
        m_eff = settings.transfer_mass
        if m_eff is None:
            m_eff = model.mass["ring"] * window_mean(settings.window_shape, settings.window_width)
        self.transfer_mass = float(m_eff)
        self._gain = 1.0 / self.transfer_mass
        self._tau = 1.0 / (2 * math.pi * settings.highpass)
        self.sample_rate = float(settings.sample_rate)
        self._L = OVERSAMPLING
        self._dfine = 1.0 / (self._L * self.sample_rate)
        self._h = _fir(self.sample_rate, self._L)
        self._h_rev = np.ascontiguousarray(self._h[::-1])
        self._half = (len(self._h) - 1) // 2
        #: Rows between exact evaluations of the rotations (sensor_kernel.ANCHOR; 1:
        #: every row exact, the reference of test_sensor.py).
        self.anchor = sensor_kernel.ANCHOR
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget everything (after a twin reset): the next rows start a new signal."""
        ns, n = self.n_sensors, self._n
        self._st = np.zeros(sensor_kernel.ST_SIZE)
        self._st[sensor_kernel.ST_H] = math.nan
        self._wst = np.full((ns, n, 3), math.nan)
        self._hp_x = np.zeros(n)
        self._hp_y = np.zeros(n)
        self._u_hist = np.zeros((ns, 2))
        self._t_hist = np.zeros(2)
        self._path_prev = np.zeros(ns)
        self._sig_prev = np.zeros(ns)
        self._integ = np.zeros(ns)
        # the fine boxes not yet decimated: _buf[:, :_len], the global fine index of
        # _buf[:, 0] being _fine_k0; the kernel appends in place (no copy per feed)
        self._buf = np.zeros((ns, 0))
        self._len = 0
        self._fine_k0 = 0
        self._fine_started = False
        self._n_next = 0  # next output sample index (t = n / fs)
        self._angle_t = np.zeros(0)  # (t, order-base angle) breakpoints for the samples
        self._angle_v = np.zeros(0)
        self._angles_of: tuple | None = None  # the last feed's samples, angles not yet
        self._sample_angles = np.zeros(0)
        self.samples_out = 0

    def prime(self, static_force: np.ndarray) -> None:
        """Start the high-pass in its steady state: before the first :meth:`feed`, give
        the static ring-mesh forces [N] (N,) (e.g. the mean over whole mesh periods of a
        warm-up); the first row's fluctuation is then its force minus these, instead of
        zero (which would leave a transient of time constant 1 / (2π highpass_hz))."""
        if self._st[sensor_kernel.ST_STARTED]:
            raise RuntimeError("prime() before the first feed (or after reset())")
        self._hp_x[:] = np.asarray(static_force, dtype=float)
        self._st[sensor_kernel.ST_PRIMED] = 1.0

    @property
    def next_sample_t(self) -> float:
        """Model time of the next sample :meth:`feed` will return [s]."""
        return self._n_next / self.sample_rate

    @property
    def t0_ns(self) -> int:
        """:attr:`next_sample_t` in integer nanoseconds."""
        return int(round(self._n_next * 1e9 / self.sample_rate))

    # ------------------------------------------------------------------ feed
    def compact(self, rows: np.ndarray) -> np.ndarray:
        """A copy of the columns of recorded ``rows`` that :meth:`feed` reads
        (:attr:`columns`; 4 + N of the 1 + ndof + 4N: a fifth of the copy to keep)."""
        rows = np.asarray(rows, dtype=float)
        out = np.empty((rows.shape[0], self.columns.size))
        sensor_kernel.pick_columns_into(rows, self.columns, out, 0)
        return out

    def feed(self, rows: np.ndarray, sun_speed: float, compact: bool = False) -> np.ndarray:
        """Predicted acceleration samples [m/s²] of the new rows, ``(n_sensors, n_new)``.

        Parameters
        ----------
        rows : ndarray, (n_rows, 1 + ndof + 4N), or (n_rows, 4 + N) when ``compact``
            The recorded rows of one advance (every step), increasing in time; or
            their :meth:`compact` columns.
        sun_speed : float
            Absolute sun speed held over these rows [rad/s].
        compact : bool
            ``rows`` are :meth:`compact` rows.

        Notes
        -----
        :attr:`sample_angles` is then the order-base angle of each returned sample.
        """
        rows = np.ascontiguousarray(rows, dtype=float)
        if rows.ndim != 2 or rows.shape[0] == 0:
            self._set_angles(None)
            return np.zeros((self.n_sensors, 0))
        t = rows[:, REC_T]
        w_base = order_base_speed(self.model, sun_speed)
        omega_c = float(self.model.speeds(sun_speed)[0])
        # the order-base angle is linear in t over one feed: two breakpoints
        if self._angle_t.size == 0:
            b0 = w_base * t[0]
        else:
            b0 = self._angle_v[-1] + w_base * (t[0] - self._angle_t[-1])
        b1 = b0 + w_base * (t[-1] - t[0])
        self._angle_t = np.concatenate([self._angle_t, [t[0], t[-1]]])
        self._angle_v = np.concatenate([self._angle_v, [b0, b1]])
        # box edges passed by this feed: from the last signal point (up to two rows
        # before these, or the start pad) to the second last of these rows
        st = self._st
        lo = t[0]
        if st[sensor_kernel.ST_SIG_STARTED]:
            lo = min(lo, st[sensor_kernel.ST_SIG_T])
        if st[sensor_kernel.ST_ROWS] >= 1:
            lo = min(lo, self._t_hist[0])
        cap = int((t[-1] - lo) / self._dfine) + 16
        # where the new boxes go: after the ones kept (after the start pad at the start)
        at = self._len if self._fine_started else self._half
        if self._buf.shape[1] < at + cap:
            grown = np.zeros((self.n_sensors, max(at + cap, 2 * self._buf.shape[1])))
            grown[:, : self._len] = self._buf[:, : self._len]
            self._buf = grown
        nf, k_first = sensor_kernel.rows_to_fine(
            rows,
            1 if compact else self._col_ring,
            4 if compact else self._col_force,
            omega_c,
            self.rotating_frame,
            self.planet_angles,
            self.theta_s,
            self._axis,
            self._r_rot,
            self._coef,
            self._gain,
            self._tau,
            sensor_kernel.SHAPES[self.settings.window_shape],
            0.5 * self.settings.window_width,
            self._dfine,
            self._st,
            self._hp_x,
            self._hp_y,
            self._u_hist,
            self._t_hist,
            self._path_prev,
            self._sig_prev,
            self._integ,
            self._wst,
            self.anchor,
            self._buf,
            at,
        )
        if nf < 0:  # pragma: no cover - the capacity above bounds every feed
            raise RuntimeError("sensor model: fine buffer too small (a bug)")
        if nf > 0:
            if not self._fine_started:  # the first box held back over the FIR's half
                self._fine_started = True
                self._buf[:, : self._half] = self._buf[:, self._half : self._half + 1]
                self._fine_k0 = k_first - self._half
                self._n_next = -(-k_first // self._L)  # ceil
            self._len = at + nf
        return self._decimate()

    @property
    def sample_angles(self) -> np.ndarray:
        """The order-base angle [rad, unwrapped] of each sample the last :meth:`feed`
        returned (``(n_new,)``; to pass to ``OrderTracker.push``)."""
        if self._angles_of is not None:
            n0, count, angle_t, angle_v = self._angles_of
            times = (n0 + np.arange(count)) / self.sample_rate
            self._sample_angles = np.interp(times, angle_t, angle_v)
            self._angles_of = None
        return self._sample_angles

    def _set_angles(self, pending: tuple | None) -> None:
        self._angles_of = pending
        if pending is None:
            self._sample_angles = np.zeros(0)

    def _decimate(self) -> np.ndarray:
        L, half = self._L, self._half
        empty = np.zeros((self.n_sensors, 0))
        self._set_angles(None)
        if self._len == 0:
            return empty
        last_k = self._fine_k0 + self._len - 1
        n_last = (last_k - half) // L  # last output whose taps are all there
        count = n_last - self._n_next + 1
        if count <= 0:
            return empty
        start = self._n_next * L - half - self._fine_k0
        out = np.empty((self.n_sensors, count))
        sensor_kernel.fir_decimate(self._buf, self._len, self._h_rev, start, L, count, out)
        # the samples' angles are interpolated when read (the live hook integrates its
        # own angle and never reads them: 2 560 interpolations a block saved)
        self._set_angles((self._n_next, count, self._angle_t, self._angle_v))
        self._n_next += count
        self.samples_out += count
        # drop what no later output needs
        drop = self._n_next * L - half - self._fine_k0
        if drop > 0:
            rest = self._len - drop  # the boxes a later output still needs (< 100)
            self._buf[:, :rest] = self._buf[:, drop : self._len].copy()
            self._len = rest
            self._fine_k0 += drop
        j = int(np.searchsorted(self._angle_t, self.next_sample_t)) - 2
        if j > 0:
            self._angle_t = self._angle_t[j:]
            self._angle_v = self._angle_v[j:]
        return np.ascontiguousarray(out)


def order_base_speed(model: Model, sun_speed: float) -> float:
    """Speed of the order base [rad/s]: the ring relative to the carrier, |Ω_R − Ω_C|.

    Fixed ring (sun or carrier input): the carrier speed; fixed carrier: the ring speed.
    The mesh order is then Z_ring in every arrangement (docs/vibration.md).
    """
    return abs(model.speeds(sun_speed)[2])
