"""The vibration study on the real twin: the cyclic-symmetry selection rule, the fault
frequencies of the kinematics, the --json layout, and the compare path."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from planetary_twin.base.jsonable import dumps_strict
from planetary_twin.model import build_model, load_config
from planetary_twin.model.config import (
    bundled_config_path,
    parse_config,
    read_yaml,
    with_planet_errors,
)
from planetary_twin.model.kinematics import input_to_sun
from planetary_twin.vibration.faults import fault_frequencies
from planetary_twin.vibration.indicators import INDICATOR_KEYS
from planetary_twin.vibration.measured import read_record, write_record_csv
from planetary_twin.vibration.orders import order_spectrum
from planetary_twin.vibration.sensor import settings_from_config
from planetary_twin.vibration.study import compare_study, predict, vibration_study


def _cfg(name: str, **changes):
    data = read_yaml(bundled_config_path(name))
    data.update(changes)
    return parse_config(data)


def test_selection_rule_of_equally_spaced_planets():
    # Identical, equally spaced planets without errors (case 2: N = 4, Z_s = 72, Z_r = 124):
    # planet j's force is planet 1's shifted by ψ_j = 2πj/N of carrier angle, so
    # - the transfer path Σ_j g(θ + ψ_j) has the orders with Σ_j exp(i k ψ_j) ≠ 0: k ≡ 0
    #   (mod 4) (McFadden & Smith 1985);
    # - the ring's translation rotates with the pattern, p(θ + 2π/N) = Rot(2π/N) p(θ):
    #   only k ≡ ±1 (mod 4), and only from mesh harmonics l with l Z_s ≡ ±1 (mod 4)
    #   (Parker & Lin 2004) - never for Z_s = 72 (in-phase planets);
    # so every order k ≢ 0 (mod 4) is empty, k ≡ 2 (mod 4) in any case. A -200 µm
    # tangential error on planet 1 (the default gearbox) breaks the symmetry.
    out = {}
    for name in ("case2", "default"):
        cfg = _cfg(name, vibration={"highpass_hz": 5.0})
        model = build_model(cfg)
        ws, ts = input_to_sun(model, 1000 * math.pi / 30, 500.0)
        pred = predict(model, ws, ts, settings_from_config(cfg), revolutions=1)
        k, a = order_spectrum(pred.average[0])
        top = 4 * 124
        out[name] = {r: a[: top + 1][k[: top + 1] % 4 == r] for r in range(4)}
    sym = out["case2"]
    big = sym[0].max()
    assert big > 0.1  # m/s²: the mesh harmonics (orders 124, 248, ...) are there
    assert sym[2].max() < 1e-3 * big
    assert max(sym[1].max(), sym[3].max()) < 1e-3 * big
    err = out["default"]
    assert err[2].max() > 0.2 * err[0].max()  # order 122 = Z - 2 carries energy


def test_fault_frequencies_of_the_kinematics():
    # default (fixed ring, sun input) at 1000 rpm: f_S = 16.667 Hz, f_C = f_S 72/196;
    # sun tooth N (f_S - f_C), planet tooth f_m / Z_p (f_m = Z_s (f_S - f_C)), ring N f_C
    model = build_model(load_config("default"))
    f_s = 1000 / 60
    f_c = f_s * 72 / 196
    f = fault_frequencies(model, 2 * math.pi * f_s)
    assert f["sun"] == pytest.approx(4 * (f_s - f_c), rel=1e-12)
    assert f["planet"] == pytest.approx(72 * (f_s - f_c) / 26, rel=1e-12)
    assert f["ring"] == pytest.approx(4 * f_c, rel=1e-12)
    # fixed carrier: the ring turns at f_S Z_s / Z_r; sun N f_S, ring N f_R
    star = build_model(_cfg("case2", reaction_member="carrier"))
    f = fault_frequencies(star, 2 * math.pi * f_s)
    assert f["sun"] == pytest.approx(4 * f_s, rel=1e-12)
    assert f["ring"] == pytest.approx(4 * f_s * 72 / 124, rel=1e-12)
    assert f["planet"] == pytest.approx(72 * f_s / 26, rel=1e-12)
    # NREL 5 MW stage 1: carrier input at 12.1 rpm, ring fixed: ring tooth N f_C
    nrel = build_model(load_config(str(bundled_config_path("nrel5mw_stage1"))))
    ws, _ = input_to_sun(nrel, 12.1 * math.pi / 30, 1.0)
    f = fault_frequencies(nrel, ws)
    assert f["ring"] == pytest.approx(nrel.n_planets * 12.1 / 60, rel=1e-12)


def test_study_document_layout():
    cfg = load_config("default")
    doc, pred = vibration_study(cfg, 200 * math.pi / 30, 500.0, [0.0, 90.0], revolutions=2)
    text = dumps_strict(doc)
    back = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON: {c}"))
    for key in (
        "config",
        "rpm",
        "torque_nm",
        "carrier_hz",
        "mesh_hz",
        "mesh_order",
        "sample_rate_hz",
        "revolutions",
        "fault",
        "fault_frequencies_hz",
        "sensors",
    ):
        assert key in back
    assert back["fault"] is None and back["revolutions"] == 2
    assert back["mesh_order"] == 124.0
    assert back["mesh_hz"] == pytest.approx(124 * back["carrier_hz"], rel=1e-12)
    assert set(back["fault_frequencies_hz"]) == {"sun", "planet", "ring"}
    assert [s["angle_deg"] for s in back["sensors"]] == [0.0, 90.0]
    for s in back["sensors"]:
        orders = [o["order"] for o in s["orders"]]
        assert orders == list(range(len(orders))) and orders[-1] >= 3 * 124
        amps = [p["amplitude_m_s2"] for p in s["peaks"]]
        assert 0 < len(amps) <= 50 and amps == sorted(amps, reverse=True)
        assert set(s["indicators"]) >= set(INDICATOR_KEYS)
        assert all(s["indicators"][k] is not None for k in INDICATOR_KEYS)


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    """'Measured' records from the twin at 200 rpm, 500 N·m, with 5 % noise: the
    configured default gearbox, and one whose planet 1 sits at -100 µm instead of -200."""
    tmp = tmp_path_factory.mktemp("records")
    rng = np.random.default_rng(0)
    cfg = load_config("default")
    out = {}
    for name, c in (
        ("healthy", cfg),
        ("error", with_planet_errors(cfg, {1: {"tangential_um": -100.0}})),
    ):
        _, pred = vibration_study(c, 200 * math.pi / 30, 500.0, revolutions=5)
        x = pred.samples[0]
        x = x + rng.normal(0.0, 0.05 * np.sqrt(np.mean(x * x)), x.size)
        out[name] = write_record_csv(tmp / f"{name}.csv", x, pred.sample_rate, 200.0, 500.0)
    return out


def test_compare_flags_a_different_planet_error_not_the_healthy_record(records):
    cfg = load_config("default")
    docs = {}
    for name, path in records.items():
        rec = read_record(path)
        assert rec.sample_rate == pytest.approx(25600.0)
        docs[name], _, _ = compare_study(cfg, rec, revolutions=3)
    healthy, error = docs["healthy"], docs["error"]
    assert not healthy["flagged"], healthy["summary"]
    mesh = [f for f in healthy["families"] if f["kind"] == "orders" and f["harmonic"]]
    assert all(abs(f["residual_db"]) < 1.0 for f in mesh)  # noise only
    assert error["flagged"]
    first = next(f for f in error["families"] if f["family"] == "mesh 1")
    assert first["flagged"] and first["residual_db"] > 6.0
    # the indicators of the healthy record agree with the prediction (noise: 5 % RMS)
    m, p = healthy["measured"]["indicators"], healthy["predicted"]["indicators"]
    assert m["rms_m_s2"] == pytest.approx(p["rms_m_s2"], rel=0.01)


def test_fixed_carrier_and_carrier_input_arrangements():
    # fixed carrier (star): the planets stand still under the sensor, the ring turns at
    # f_S Z_s / Z_r and is the order base; the healthy set repeats every mesh period,
    # 1/Z_r of a ring revolution, so only the multiples of Z_r carry energy
    star = _cfg("case2", reaction_member="carrier")
    doc, _ = vibration_study(star, 1000 * math.pi / 30, 500.0, revolutions=2)
    assert doc["order_base"] == "ring" and doc["carrier_hz"] == 0.0
    assert doc["order_base_hz"] == pytest.approx(1000 / 60 * 72 / 124, rel=1e-12)
    assert doc["mesh_hz"] == pytest.approx(72 * 1000 / 60, rel=1e-12)
    amps = np.array([o["amplitude_m_s2"] for o in doc["sensors"][0]["orders"]])
    mesh = amps[124::124]
    assert mesh.max() > 0.5
    others = np.delete(amps[1:], np.arange(123, amps.size - 1, 124))
    assert others.max() < 5e-3 * mesh.max()
    # NREL 5 MW stage 1: carrier input at the rated 12.1 rpm, fixed ring, 3 planets
    nrel = load_config(str(bundled_config_path("nrel5mw_stage1")))
    doc, pred = vibration_study(nrel, nrel.rated_speed, nrel.rated_torque, revolutions=1)
    assert doc["order_base"] == "carrier" and doc["input_member"] == "carrier"
    assert doc["carrier_hz"] == pytest.approx(12.1 / 60, rel=1e-9)
    assert doc["mesh_hz"] == pytest.approx(nrel.gears.teeth_ring * 12.1 / 60, rel=1e-9)
    assert np.isfinite(pred.samples).all() and pred.samples.std() > 0


def test_position_error_energy_is_the_phasing_sum_of_the_planets():
    # With a position error the planets differ: s(θ) = Σ_j g_j(θ), g_j(θ) =
    # (c / m) w(θ + ψ_j − θ_s) F̃_j(θ), and the order-k line is S_k = Σ_j G_{j,k}; for
    # identical planets G_{j,k} = e^{i k ψ_j} G_k and the orders k ≢ 0 (mod N) cancel.
    # Computed here by a direct DFT of the recorded ring-mesh forces over the carrier
    # revolution the tracker averaged, F̃ being the sensor's documented first-order
    # high-pass (backward Euler, corner 1 Hz, y_i = a (y_{i-1} + F_i − F_{i-1}),
    # a = τ / (τ + dt), from rest at the first step), it must give the streaming sensor's
    # path term (total minus the ring-body term) at the orders the symmetry forbids
    # (122, 126 = Z ∓ 2; 246, 250 = 2Z ∓ 2) and at the mesh order. (With the mean over the
    # revolution in place of the high-pass the second family reads 1 % lower on this
    # still-settling start.)
    from dataclasses import replace as dc_replace

    from planetary_twin.dynamics.kernels import REC_X
    from planetary_twin.dynamics.stepper import Recording, Stepper
    from planetary_twin.vibration.orders import OrderTracker
    from planetary_twin.vibration.sensor import SensorModel, window

    cfg = load_config("default")
    model = build_model(cfg)
    ws, ts = input_to_sun(model, 1000 * math.pi / 30, 500.0)
    wc = model.speeds(ws)[0]
    t_rev = 2 * math.pi / wc
    st = Stepper(model, recording=Recording(every=1, capacity=65536))
    settings = settings_from_config(cfg)
    total = SensorModel(model, settings)
    body = SensorModel(model, dc_replace(settings, transfer_mass=1e30))
    trs = {
        k: OrderTracker(124, revolutions=1, points_per_revolution=8192) for k in ("total", "body")
    }
    kept = []
    while st.t < 3.2 * t_rev:
        st.advance(t_rev / 16, ws, ts)
        rows = st.record_rows().copy()
        kept.append(rows)
        for key, sm in (("total", total), ("body", body)):
            trs[key].push(sm.feed(rows, ws), sm.sample_angles)
    assert trs["total"].completed == 2  # revolutions 1 and 2 (0 lacks its start)
    rows = np.concatenate(kept)
    theta = wc * rows[:, 0]
    sel = (theta >= 4 * math.pi) & (theta < 6 * math.pi)  # revolution 2
    th = theta[sel]
    n, nd = model.n_planets, model.ndof
    raw = rows[:, REC_X + nd + n : REC_X + nd + 2 * n]
    tau = 1.0 / (2 * math.pi * settings.highpass)
    a = tau / (tau + float(np.diff(rows[:, 0]).mean()))
    hp = np.zeros_like(raw)
    for i in range(1, raw.shape[0]):
        hp[i] = a * (hp[i - 1] + raw[i] - raw[i - 1])
    force = hp[sel]
    c = model.cos_beta_b * math.sin(model.alpha_ring)
    g = np.zeros(th.size)
    for j in range(n):
        psi = model.psi[j] + model.error_tangential[j] / model.base_radius["carrier"]
        g += c / total.transfer_mass * window(th + psi, "hann", math.pi) * force[:, j]
    orders = np.array([122, 124, 126, 246, 250])
    direct = np.abs(np.exp(-1j * np.outer(orders, th)) @ (g * np.gradient(th))) / math.pi
    tot = np.fft.rfft(trs["total"].last_revolution()[0])
    bod = np.fft.rfft(trs["body"].last_revolution()[0])
    path = 2 * np.abs(tot - bod) / trs["total"].points
    # (the linear interpolation between the 13.7 µs steps takes 0.14 % off at 2Z)
    np.testing.assert_allclose(path[orders], direct, rtol=0.003)
    assert direct[0] > 0.4 * direct[1]  # order 122 carries half the mesh line


def test_compare_follows_a_record_whose_speed_varies(tmp_path, monkeypatch):
    # a run-up from 185 to 215 rpm (±7.5 % about 200 rpm) in 10 ms steps, as a node's
    # 100 Hz inputs, measured with 5 % noise on a healthy twin: the compare follows the
    # record's speed and its mesh families agree to noise (measured: 0.01-0.04 dB); a
    # prediction at the mean speed misses the response's change over the run-up (the
    # order tracking keeps the lines in place either way; measured: 0.58 dB on mesh 1)
    cfg = load_config("default")
    model = build_model(cfg)
    piece, seconds = 0.01, 11.0
    rpm = np.linspace(185.0, 215.0, int(seconds / piece))
    suns = np.array([input_to_sun(model, r * math.pi / 30, 500.0) for r in rpm])
    settings = settings_from_config(cfg)
    profile = (np.full(rpm.size, piece), suns[:, 0], suns[:, 1])
    pred = predict(model, suns[0, 0], suns[0, 1], settings, revolutions=3, profile=profile)
    x = pred.samples[0]
    assert x.size / pred.sample_rate == pytest.approx(seconds, abs=0.01)  # the whole profile
    noisy = x + np.random.default_rng(1).normal(0.0, 0.05 * np.sqrt(np.mean(x * x)), x.size)
    at_sample = rpm[
        np.minimum((np.arange(x.size) / pred.sample_rate / piece).astype(int), rpm.size - 1)
    ]
    path = write_record_csv(tmp_path / "runup.csv", noisy, pred.sample_rate, at_sample, 500.0)
    followed, _, _ = compare_study(cfg, read_record(path), revolutions=3)
    assert followed["prediction_inputs"] == "record"
    assert followed["speed_spread_rpm"] == pytest.approx(30.0, abs=0.2)
    assert not followed["flagged"], followed["summary"]
    mesh = {f["family"]: f["residual_db"] for f in followed["families"] if f["harmonic"]}
    assert all(abs(r) < 0.2 for r in mesh.values()), mesh
    # the same record against a prediction at its mean speed: further off
    monkeypatch.setattr("planetary_twin.vibration.study.STATIONARY_SPREAD", math.inf)
    mean, _, _ = compare_study(cfg, read_record(path), revolutions=3)
    assert mean["prediction_inputs"] == "mean"
    off = {f["family"]: f["residual_db"] for f in mean["families"] if f["harmonic"]}
    assert abs(off["mesh 1"]) > 0.3 and abs(off["mesh 1"]) > 5 * abs(mesh["mesh 1"]), off
