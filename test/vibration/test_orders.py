"""Angle-domain resampling, synchronous averages and spectra against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from planetary_twin.vibration.orders import (
    OrderTracker,
    _interpolate,
    _interpolate_direct,
    _polyphase_table,
    amplitude_spectrum,
    sideband_families,
    spectrum_peaks,
)

FS = 25600.0
FC = 6.1224  # base revolutions per second (the default gearbox at 1000 rpm)


def _record(seconds: float, lines: dict[float, float], speed_wobble: float = 0.0):
    """Samples at FS of Σ A cos(k θ) with θ the base angle (optionally a varying speed)."""
    t = np.arange(int(seconds * FS)) / FS
    w = 2 * np.pi * FC * (1 + speed_wobble * np.sin(2 * np.pi * 0.7 * t))
    theta = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) / FS)])
    x = sum(a * np.cos(k * theta) for k, a in lines.items())
    return x, theta


@pytest.mark.parametrize("points", [8192, 2048])
def test_order_amplitudes_exact(points):
    # 8192 points per revolution interpolate (4181 samples per revolution); 2048
    # decimate, and order 1489 (above the grid's Nyquist order 1024) must not alias to
    # 2048 - 1489 = 559. A ±5 % speed wobble: the angle grid follows the angle.
    lines = {124.0: 1.0, 869.0: 0.5, 3.0: 0.1, 1489.0: 0.2}
    x, theta = _record(1.8, lines, speed_wobble=0.05)
    tr = OrderTracker(124, revolutions=8, points_per_revolution=points)
    for i in range(0, x.size, 997):
        tr.push(x[i : i + 997], theta[i : i + 997])
    assert tr.ready()
    orders, amp = tr.spectrum()
    for k, a in lines.items():
        if k < points / 2:
            assert amp[int(k)] == pytest.approx(a, abs=2e-4)
    others = np.delete(amp, [int(k) for k in lines if k < points / 2])
    assert others.max() < 2e-4
    if points == 2048:
        assert amp[559] < 2e-4


def test_order_amplitudes_exact_far_below_the_sample_rate():
    # 300 rpm on the default gearbox: 0.78 base revolutions a second, 32 700 samples per
    # revolution for 2048 grid points; a ±3 % speed swing. Three half-band stages take
    # the rate down before the interpolator; lines above the grid's Nyquist order must
    # not fold into it, wherever they would fold at each stage (1489 -> 559 at the
    # grid, 3500 -> 588 after the third stage, 7700 and 15 900 after the second and the
    # first), and order 869 must keep its amplitude (a single interpolator whose cut-off
    # moved in steps of 1/64 of the Nyquist frequency, a quarter of itself here, read it
    # as 0.355 before 2026-12-21)
    fc, fs = 0.7826, FS
    t = np.arange(int(11.0 * fs)) / fs
    w = 2 * np.pi * fc * (1 + 0.03 * np.sin(2 * np.pi * 0.07 * t))
    theta = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) / fs)])
    lines = {124.0: 1.0, 869.0: 0.5, 3.0: 0.1, 1489.0: 0.2, 3500.0: 0.2, 7700.0: 0.2}
    lines[15900.0] = 0.2
    x = sum(a * np.cos(k * theta) for k, a in lines.items())
    tr = OrderTracker(124, revolutions=6, points_per_revolution=2048)
    for i in range(0, x.size, 6400):
        tr.push(x[i : i + 6400], theta[i : i + 6400])
    assert tr.ready()
    _, amp = tr.spectrum()
    for k in (124, 869, 3):
        assert amp[k] == pytest.approx(lines[float(k)], abs=2e-4)
    assert np.delete(amp, [124, 869, 3]).max() < 2e-4


def test_pieces_give_the_same_average():
    x, theta = _record(2.0, {124.0: 1.0, 7.0: 0.3})
    a = OrderTracker(124, revolutions=4)
    a.push(x, theta)
    b = OrderTracker(124, revolutions=4)
    rng = np.random.default_rng(3)
    cuts = np.sort(rng.choice(np.arange(1, x.size), 40, replace=False))
    for lo, hi in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [x.size]])):
        b.push(x[lo:hi], theta[lo:hi])
    assert a.completed == b.completed >= 4
    np.testing.assert_allclose(a.average(), b.average(), rtol=0, atol=1e-12)


def test_non_synchronous_line_averages_out():
    # a line at order k + 1/2 changes sign from one revolution to the next: the
    # average of an even number of revolutions is zero, (1/R) |sin(π ν R) / sin(π ν)|
    x, theta = _record(2.0, {124.0: 1.0, 6.5: 1.0})
    tr = OrderTracker(124, revolutions=8)
    tr.push(x, theta)
    assert tr.ready()
    _, amp = tr.spectrum()
    assert amp[124] == pytest.approx(1.0, abs=2e-4)
    assert np.delete(amp, 124).max() < 2e-4


def test_whole_record_spectrum_and_peaks():
    # on-bin sines: the Hann-corrected amplitude is the sine's amplitude
    n = 25600
    t = np.arange(n) / FS
    x = 2.0 * np.sin(2 * np.pi * 759.0 * t) + 0.5 * np.cos(2 * np.pi * 42.0 * t) + 3.0
    f, a = amplitude_spectrum(x, FS)
    peaks = spectrum_peaks(f, a, count=50)
    assert peaks[0]["frequency_hz"] == pytest.approx(759.0)
    assert peaks[0]["amplitude_m_s2"] == pytest.approx(2.0, rel=1e-3)
    assert peaks[1]["frequency_hz"] == pytest.approx(42.0)
    assert peaks[1]["amplitude_m_s2"] == pytest.approx(0.5, rel=1e-3)
    assert len(peaks) <= 50


def test_sideband_family_energies():
    # family 1 of Z = 124: mesh 1.0 (energy 0.5), sidebands 0.2 at 120 (a planet-pass
    # sideband for N = 4) and 0.1 at 127: energy (0.04 + 0.01)/2, planet-pass 0.02
    amps = np.zeros(1025)
    amps[124], amps[120], amps[127] = 1.0, 0.2, 0.1
    fam = sideband_families(np.arange(1025), amps, 124, 4)
    f1 = fam[1]
    assert f1["order"] == 124
    assert f1["mesh_energy_m2_s4"] == pytest.approx(0.5)
    assert f1["sideband_energy_m2_s4"] == pytest.approx(0.025)
    assert f1["planet_pass_energy_m2_s4"] == pytest.approx(0.02)
    assert [s["order"] for s in f1["sidebands"]] == [*range(118, 124), *range(125, 131)]
    assert fam[0]["order"] == 0 and fam[0]["sideband_energy_m2_s4"] == 0.0
    assert len(fam) == 1 + (1024 - 6) // 124


def test_tracker_refuses_mismatched_input():
    tr = OrderTracker(124, channels=2)
    with pytest.raises(ValueError, match=r"expected \(2, n\) samples"):
        tr.push(np.zeros(10), np.zeros(10))
    assert np.isnan(tr.average()).all()  # nothing averaged yet


def test_interpolator_is_the_direct_sum_up_to_rounding():
    # the interpolator takes two dot products with the table's neighbouring rows and
    # mixes them once; it must be the direct sum with interpolated weights to rounding,
    # also for kernels clipped at both ends (and each point's value must not depend on
    # the other points: the same point alone gives the same value to the bit)
    rng = np.random.default_rng(7)
    for channels, n, k, count in ((1, 4000, 171, 1001), (3, 600, 24, 7), (2, 300, 40, 3)):
        x = rng.normal(size=(channels, n))
        table = _polyphase_table(0.25, k)
        pos = np.sort(rng.uniform(-10.0, n + 10.0, count))  # past both ends: clipped
        fast, direct = np.empty((channels, count)), np.empty((channels, count))
        _interpolate(x, pos, table, k, fast)
        _interpolate_direct(x, pos, table, k, direct)
        # the same sum regrouped (two dot products mixed once): rounding only
        assert np.max(np.abs(fast - direct)) <= 1e-13 * np.max(np.abs(x))
        alone = np.empty((channels, 1))
        _interpolate(x, pos[count // 2 : count // 2 + 1], table, k, alone)
        assert np.array_equal(alone[:, 0], fast[:, count // 2])


def test_grid_positions_are_numpys_interpolation_to_the_bit():
    # the tracker's inversion of the angle: np.interp of the grid angles over the sample
    # angles, with repeated angles (a stop) and grid angles past both ends
    from planetary_twin.vibration.orders import _grid_positions

    rng = np.random.default_rng(3)
    a = np.cumsum(rng.uniform(0.0, 2e-3, 5000))
    a[1000:1010] = a[1000]  # ten samples at one angle
    dg = 2 * np.pi / 2048
    g0 = int(a[0] / dg) - 3  # three grid angles before the first sample
    count = int(a[-1] / dg) - g0 + 4  # and a few after the last
    out = np.empty(count)
    last = _grid_positions(a, g0, dg, out)
    expect = np.interp((g0 + np.arange(count)) * dg, a, np.arange(a.size, dtype=float))
    assert np.array_equal(out, expect) and last == expect[-1]
