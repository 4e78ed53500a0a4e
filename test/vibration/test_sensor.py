"""The sensor model against closed forms: phasing sums, the ring's fixed-frame motion,
anti-aliasing, streaming, and the quasi-static limit of the real twin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planetary_twin.dynamics.kernels import REC_X
from planetary_twin.dynamics.stepper import Recording, Stepper
from planetary_twin.model import build_model, load_config
from planetary_twin.model.config import bundled_config_path, parse_config, read_yaml
from planetary_twin.model.lumped import body_index
from planetary_twin.model.matrices import bearing_stiffness, mesh_vectors, torque_vector
from planetary_twin.vibration.orders import OrderTracker, amplitude_spectrum
from planetary_twin.vibration.sensor import (
    SensorModel,
    SensorSettings,
    settings_from_config,
    window,
)

FS = 25600.0


def _model(name: str, vibration: dict | None = None, errors: list | None = None):
    data = read_yaml(bundled_config_path(name))
    if vibration is not None:
        data["vibration"] = vibration
    if errors is not None:
        data["planets"]["errors"] = errors
    cfg = parse_config(data)
    return cfg, build_model(cfg)


def _rows(model, t, x=None, force=None):
    """Recorded rows ``[t, x, force, contact length]`` of a synthetic run."""
    n, nd = model.n_planets, model.ndof
    rows = np.zeros((t.size, 1 + nd + 4 * n))
    rows[:, 0] = t
    if x is not None:
        rows[:, REC_X : REC_X + nd] = x
    if force is not None:
        rows[:, REC_X + nd : REC_X + nd + 2 * n] = force
    return rows


def test_default_windows_add_to_one():
    # Hann windows of full width 2·(2π/N) centred on equally spaced planets are a
    # partition of unity: cos² + sin² over each half-spacing; the default width is 4π/N
    cfg, _ = _model("case2")
    s = settings_from_config(cfg)
    assert s.window_width == pytest.approx(math.pi)  # N = 4: 180°
    phi = np.linspace(-7, 7, 1001)
    total = sum(window(phi + 2 * math.pi * j / 4, "hann", s.window_width) for j in range(4))
    np.testing.assert_allclose(total, 1.0, atol=1e-12)
    assert window(np.array([0.0, math.pi / 2, 2 * math.pi]), "hann", math.pi).tolist() == [
        1.0,
        0.0,
        1.0,
    ]


def test_transfer_path_follows_the_phasing_sum():
    # McFadden & Smith (1985): identical planets at angles ψ_j whose ring-mesh force
    # F_j = F0 + A cos(Z (θ_C + ψ_j)) reach the sensor through w(θ_C + ψ_j − θ_s):
    # s(θ_C) = Σ_j g(θ_C + ψ_j), g(φ) = (c / m) A w(φ − θ_s) cos(Z φ), so the order-k
    # amplitude is |g_k| |Σ_j exp(i k ψ_j)|. Case 1's planets are unequally spaced
    # (0, 89.09, 180, 269.09°), so the orders that equal spacing cancels (k ≢ 0 mod 4)
    # carry exactly |Σ_j exp(i k ψ_j)| / N of what a single planet would give.
    cfg, model = _model("case1", {"sensors": [{"angle_deg": 30.0}], "highpass_hz": 0.5})
    z = model.teeth["ring"]
    sm = SensorModel(model, settings_from_config(cfg))
    fc = 50.0  # carrier revolutions per second (synthetic: only the rows matter)
    sun_speed = 2 * math.pi * fc / model.speed_ratio
    assert model.speeds(sun_speed)[0] == pytest.approx(2 * math.pi * fc)
    h = 4e-6
    t = np.arange(1, int(0.1 / h)) * h  # 5 revolutions
    th = 2 * math.pi * fc * t
    ramp = np.clip(t / 0.03, 0, 1) ** 2 * (3 - 2 * np.clip(t / 0.03, 0, 1))  # smoothstep
    a, f0 = 40.0, 1500.0
    n = model.n_planets
    force = np.full((t.size, 2 * n), f0)
    for j in range(n):
        force[:, n + j] = f0 + a * ramp * np.cos(z * (th + model.psi[j]))
    tr = OrderTracker(z, revolutions=2)
    for lo in range(0, t.size, 2500):
        y = sm.feed(_rows(model, t[lo : lo + 2500], force=force[lo : lo + 2500]), sun_speed)
        tr.push(y, sm.sample_angles)
    assert tr.completed >= 3  # revolutions 2 and 3 (after the ramp) in the average
    orders, amp = tr.spectrum()
    # prediction, written out: g on a fine grid of φ, its Fourier coefficients, the sum
    c = model.cos_beta_b * math.sin(model.alpha_ring)
    m_eff = model.mass["ring"] * 0.5 * math.pi / (2 * math.pi)  # Hann of 180°: mean 1/4
    assert sm.transfer_mass == pytest.approx(m_eff)
    phi = 2 * math.pi * np.arange(8192) / 8192
    g = c / m_eff * a * window(phi - math.radians(30.0), "hann", math.pi) * np.cos(z * phi)
    gk = np.fft.rfft(g) / phi.size
    k = np.arange(3 * z + 1)
    phasing = np.abs(np.exp(1j * np.outer(k, model.psi)).sum(axis=1))
    expect = 2 * np.abs(gk[k]) * phasing
    expect[0] /= 2
    # the signal is linear between the steps h: its spectrum is that of the step
    # sequence times sinc²(f h) (-0.2 % at order 125 = 6.25 kHz with h = 4 µs)
    expect *= np.sinc(k * fc * h) ** 2
    scale = expect.max()
    np.testing.assert_allclose(amp[k], expect, rtol=0, atol=2e-4 * scale)
    # with equal spacing the phasing sum is 0 at k = Z + 1 = 126 ≡ 2 (mod 4); with case
    # 1's angles (multiples of 2π/198: 0, 49, 99, 148) it is
    # |2 + 2 exp(2πi 126·49/198)| = 4 cos(π·0.1818) = 3.37 (odd orders cancel: planets
    # 1, 3 and 2, 4 are diametrically opposite)
    assert phasing[z + 1] > 3 and amp[z + 1] > 50 * 2e-4 * scale


def test_ring_motion_in_the_fixed_frame_and_anti_aliasing():
    # Fixed ring, carrier at ω_c: a ring displacement X cos(ω t) along the carrier frame's
    # x is X cos(ω t) cos(ω_c t) along the fixed x axis = X/2 [cos((ω+ω_c)t) +
    # cos((ω−ω_c)t)]; a radial sensor at 0° reads its second derivative
    # −X/2 [(ω+ω_c)² cos((ω+ω_c)t) + (ω−ω_c)² cos((ω−ω_c)t)]. At 20 kHz (above
    # 0.6 fs = 15.4 kHz) the anti-aliasing filter leaves less than 1e-4 of it, where
    # point sampling would alias it to 5.6 kHz at full amplitude.
    cfg, model = _model("case2")
    sun_speed = 2 * math.pi * 30.0 / model.speed_ratio  # carrier at 30 rev/s
    wc = model.speeds(sun_speed)[0]
    h = 1e-6
    t = np.arange(1, 40001) * h
    r = body_index("ring")
    out = {}
    for f in (3000.0, 20000.0):
        w = 2 * math.pi * f
        x = np.zeros((t.size, model.ndof))
        x[:, r] = 1e-6 * np.cos(w * t)
        sm = SensorModel(model, settings_from_config(cfg))
        y = np.concatenate(
            [
                sm.feed(_rows(model, t[lo : lo + 7000], x=x[lo : lo + 7000]), sun_speed)[0]
                for lo in range(0, t.size, 7000)
            ]
        )
        ts = np.arange(sm.samples_out) / FS + (sm.next_sample_t - sm.samples_out / FS)
        expect = -0.5e-6 * (
            (w + wc) ** 2 * np.cos((w + wc) * ts) + (w - wc) ** 2 * np.cos((w - wc) * ts)
        )
        out[f] = (y, expect, ts)
    y, expect, ts = out[3000.0]
    late = ts > 0.003  # after the filter's start (it holds the first value before t0)
    peak = np.abs(expect).max()
    assert np.abs(y[late] - expect[late]).max() < 2e-3 * peak
    y, expect, ts = out[20000.0]
    late = ts > 0.003
    assert np.abs(y[late]).max() < 1e-4 * np.abs(expect).max()


def test_pieces_give_the_same_samples():
    cfg, model = _model("default")
    st = Stepper(model, recording=Recording(every=1, capacity=6000))
    ws = 1000 * math.pi / 30
    st.advance(0.04, ws, 500.0)
    rows = st.record_rows().copy()
    a = SensorModel(model, settings_from_config(cfg, [0.0, 135.0]))
    ya = a.feed(rows, ws)
    b = SensorModel(model, settings_from_config(cfg, [0.0, 135.0]))
    rng = np.random.default_rng(7)
    cuts = np.sort(rng.choice(np.arange(1, rows.shape[0]), 30, replace=False))
    parts = [
        b.feed(rows[lo:hi], ws)
        for lo, hi in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [rows.shape[0]]]))
    ]
    yb = np.concatenate(parts, axis=1)
    assert ya.shape == yb.shape == (2, a.samples_out)
    assert a.next_sample_t == b.next_sample_t
    np.testing.assert_allclose(ya, yb, rtol=0, atol=1e-9 * np.abs(ya).max())
    # the rotations by increments between exact anchors (every 64 rows) against the
    # exact evaluation at every row: the second difference of the ring's displacement
    # amplifies the rounding (1e-15 m on 1e-6 m over h² = 4e-10 s²), to ~1e-13 here
    exact = SensorModel(model, settings_from_config(cfg, [0.0, 135.0]))
    exact.anchor = 1
    np.testing.assert_allclose(exact.feed(rows, ws), ya, rtol=0, atol=1e-11 * np.abs(ya).max())
    # the compact columns the live hook keeps give the same samples to the bit
    c = SensorModel(model, settings_from_config(cfg, [0.0, 135.0]))
    np.testing.assert_array_equal(c.feed(c.compact(rows), ws, compact=True), ya)
    a.reset()
    assert a.samples_out == 0 and a.feed(rows[:1], ws).shape == (2, 0)


def test_low_speed_equals_the_quasi_static_signal():
    # At 10 rpm (mesh 7.7 Hz, harmonics 1-4 well below the lowest natural frequency,
    # the floating sun's ~100 Hz: at 30 rpm the third harmonic is amplified twice) the
    # dynamic forces and displacements are the static equilibrium at the instantaneous
    # stiffness k_m(t) = k0_m L_m(t): K(t) x = F0 + Σ k_m δe_m W_m with
    # K(t) = K_b + Σ k_m W_m W_mᵀ (constant geometry, every mesh in contact). The sensor
    # signal of the quasi-static rows must equal that of the stepper's rows at the mesh
    # harmonics. Case 1 (planets out of phase, unequally spaced): the load sharing
    # follows the stiffness variation without any error. (What the stepper adds is the
    # free vibration that the contact-line kinks excite above 100 Hz, and its step-rate
    # residue, 1e-4 of the force.)
    cfg, model = _model("case1", {"highpass_hz": 0.5})
    st = Stepper(model, geometry="constant", recording=Recording(every=1, capacity=20000))
    ws = 10 * math.pi / 30
    torque = 1000.0
    st.advance(0.4, ws, torque)  # let the start transient decay
    st.record_rows()
    st.advance(3.0, ws, torque)
    rows = st.record_rows().copy()
    n, nd = model.n_planets, model.ndof
    w = mesh_vectors(model)
    kb = bearing_stiffness(model)
    f0 = torque_vector(model, torque)
    lengths = rows[:, REC_X + nd + 2 * n :]
    k0 = np.array([st.params.k0[0]] * n + [st.params.k0[1]] * n)  # per contact length
    qs = rows.copy()
    sep = model.separation
    for i in range(rows.shape[0]):
        k = k0 * lengths[i]
        kmat = kb + (w.T * k) @ w
        x = np.linalg.solve(kmat, f0 + w.T @ (k * sep))
        qs[i, REC_X : REC_X + nd] = x
        qs[i, REC_X + nd : REC_X + nd + 2 * n] = k * (w @ x - sep)
    assert (qs[:, REC_X + nd : REC_X + nd + 2 * n] > 0).all()  # every mesh in contact
    dyn = SensorModel(model, settings_from_config(cfg)).feed(rows, ws)[0]
    ref = SensorModel(model, settings_from_config(cfg)).feed(qs, ws)[0]
    late = slice(dyn.size // 4, None)  # past the high-pass start
    fm = model.toothed_mesh_frequency(ws)
    f, a_dyn = amplitude_spectrum(dyn[late], FS)
    _, a_ref = amplitude_spectrum(ref[late], FS)
    lines = [int(np.argmin(np.abs(f - h * fm))) for h in (1, 2, 3, 4)]
    big = a_ref[lines].max()
    assert big > 0.03  # m/s²: the load-sharing modulation is there
    np.testing.assert_allclose(a_dyn[lines], a_ref[lines], rtol=0, atol=0.05 * big)
    rms = [float(np.sqrt(np.mean(x[late] ** 2))) for x in (dyn, ref)]
    assert rms[0] == pytest.approx(rms[1], rel=0.02)


def test_sensor_settings_from_config():
    cfg = load_config("default")
    s = settings_from_config(cfg)
    assert s == SensorSettings(window_width=math.pi)  # the documented defaults
    s2 = settings_from_config(cfg, [90.0, -45.0])
    assert s2.angles == pytest.approx((math.pi / 2, -math.pi / 4))
    assert s2.directions == ("radial", "radial")


def test_fir_decimation_is_the_direct_sum():
    # every step-th output of the convolution with the taps, values past the end of the
    # fine grid counting as 0 (the last outputs of a block): the plain sum in numpy
    from planetary_twin.vibration.sensor_kernel import fir_decimate

    rng = np.random.default_rng(11)
    fine, h = rng.normal(size=(2, 1000)), rng.normal(size=97)
    start, step, count = 5, 4, 240  # the last outputs reach past the 1000 values
    out = np.empty((2, count))
    buffer = np.concatenate([fine, rng.normal(size=(2, 50))], axis=1)  # beyond n: unread
    fir_decimate(buffer, 1000, h, start, step, count, out)
    padded = np.concatenate([fine, np.zeros((2, 200))], axis=1)
    for i in (0, 1, 117, count - 1):
        j = start + i * step
        assert out[:, i] == pytest.approx(padded[:, j : j + 97] @ h, rel=1e-13, abs=1e-12)
