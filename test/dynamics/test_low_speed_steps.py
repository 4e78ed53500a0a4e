"""The twin's low-speed floor of steps per mesh period
(``StepControl.low_speed_steps_per_mesh_period``, docs/dynamics.md "Fewer steps at low
speed"): the rule by hand, continuity, what it leaves alone, and its accuracy against a
fine fixed step (the dynamic load ratios, the planet shares and the fatigue damage the
life monitor accumulates from every step)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planetary_twin.dynamics.stepper import (
    EXCITED_H1,
    EXCITED_H2,
    LOW_SPEED_H1,
    LOW_SPEED_H2,
    StepControl,
    Stepper,
)
from planetary_twin.life.accumulator import LifeAccumulator
from planetary_twin.model.config import load_config
from planetary_twin.model.lumped import build_model
from planetary_twin.twin import pipeline

RPM = math.pi / 30
#: the twin's step control without and with the floor
TWIN = {
    "excited_steps_per_mesh_period": pipeline.TWIN_EXCITED_STEPS_PER_MESH_PERIOD,
    "speed_quantum": pipeline.TWIN_SPEED_QUANTUM,
    "fox_goodwin_steps_per_mode_period": pipeline.TWIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD,
}
LOW = pipeline.TWIN_LOW_SPEED_STEPS_PER_MESH_PERIOD


@pytest.fixture(scope="module")
def default():
    return build_model(load_config("default"))


def _f_max(model) -> float:
    """Highest natural frequency [Hz], from the fixed step's mode bound (5 per period)."""
    fixed = Stepper(model, stepping=StepControl(control="fixed"))
    return 1.0 / (5 * fixed.time_step(30 * RPM))


def test_the_floor_by_hand_continuous_and_only_at_low_speed(default):
    """S = max(floor(h), 32 w(h)) with h = f_max / f_mesh: floor 24 up to h = 36, 16
    from h = 48, linear in log h between; w the excited band's taper (1 at h <= 24, 0
    at h >= 64). At 400 rpm on the default gearbox (f_max 12 719 Hz, f_mesh 303.7 Hz):
    h = 41.88, u = ln(41.88/36) / ln(48/36) = 0.526, floor = 24 - 8 u = 19.79, and
    32 w = 32 ln(64/41.88) / ln(64/24) = 13.8 below it. Above h = 36 (465 rpm and up)
    every speed keeps the rule without the floor, bit for bit; the rule is continuous."""
    base = Stepper(default, stepping=StepControl(**TWIN))
    low = Stepper(default, stepping=StepControl(low_speed_steps_per_mesh_period=LOW, **TWIN))
    f_max = _f_max(default)
    h = f_max / default.mesh_frequency(400 * RPM)
    assert h == pytest.approx(41.88, abs=0.01)
    u = math.log(h / LOW_SPEED_H1) / math.log(LOW_SPEED_H2 / LOW_SPEED_H1)
    band = 32 * math.log(EXCITED_H2 / h) / math.log(EXCITED_H2 / EXCITED_H1)
    assert band < 24 - 8 * u
    assert low.steps_per_period(400 * RPM) == pytest.approx(24 - 8 * u, rel=1e-6)
    assert 24 - 8 * u == pytest.approx(19.79, abs=0.01)
    rpm = np.geomspace(5, 30000, 4000)
    s0 = np.array([base.steps_per_period(r * RPM) for r in rpm])
    s1 = np.array([low.steps_per_period(r * RPM) for r in rpm])
    hh = f_max / np.array([default.mesh_frequency(r * RPM) for r in rpm])
    assert (s1 == s0)[hh <= LOW_SPEED_H1].all()  # 465 rpm and up: untouched
    assert (s1 == LOW)[hh >= LOW_SPEED_H2].all()  # 349 rpm and below: 16
    assert (s1 <= s0).all() and s1.min() == LOW
    assert np.abs(np.diff(s1)).max() < 0.5  # continuous (speed steps of 0.2 %)
    # off (the default of StepControl, the studies): the rule as before
    plain = Stepper(default, stepping=StepControl(excited_steps_per_mesh_period=32))
    assert min(plain.steps_per_period(r * RPM) for r in (30, 100, 300)) == 24.0


def test_the_floor_is_checked_and_leaves_max_step_bound_speeds_unchanged(default):
    """The value must be 0 (off) or 4..steps_per_mesh_period; below 41 rpm (16 steps
    of the 22.8 Hz mesh period at 30 rpm would be 2.7 ms) the 2 ms max_step bounds the
    step with or without the floor, so the NREL stage at its rated duty (sun 47.8 rpm,
    mesh 11.3 Hz) keeps its steps."""
    for bad in (3.0, 25.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="low_speed_steps_per_mesh_period"):
            StepControl(low_speed_steps_per_mesh_period=bad)
    low = Stepper(default, stepping=StepControl(low_speed_steps_per_mesh_period=LOW, **TWIN))
    assert low.time_step(30 * RPM) == 2e-3
    nrel = build_model(load_config("nrel5mw_stage1"))
    a = Stepper(nrel, stepping=StepControl(**TWIN))
    b = Stepper(nrel, stepping=StepControl(low_speed_steps_per_mesh_period=LOW, **TWIN))
    for rpm in (30.0, 47.76, 60.0):
        assert a.time_step(rpm * RPM) == b.time_step(rpm * RPM) == 2e-3


def _run(model, rpm, torque, periods, options):
    """Window statistics and the damage of every life channel (every step fed to a
    LifeAccumulator, as the life monitor is) after settling for as long."""
    s = Stepper(model, geometry="varying", stepping=StepControl(**options))
    tm = 1.0 / model.mesh_frequency(rpm * RPM)
    s.advance(max(periods * tm, 0.02), rpm * RPM, torque)
    s.window_stats(reset=True)
    s.set_recording(1, 80_000)
    s.advance(periods * tm, rpm * RPM, torque)
    rows = s.records()
    acc = LifeAccumulator(model)
    acc.feed(rows["t"], rows["force"], rpm * RPM)
    acc.flush()
    return s, s.window_stats(), acc.damage


def test_sixteen_steps_at_300_rpm_match_the_fine_fixed_step(default):
    """300 rpm, 3000 N m (stresses past the endurance limit), 20 mesh periods, varying
    geometry: the twin's 16 steps per mesh period against Newmark with 20 steps per
    period of the highest mode (96 per mesh period at least): max and min DLR of every
    mesh within 0.5 % (measured 0.13 / 0.17 %; the twin's 24 steps: 0.13 / 0.14 %),
    planet shares within 1e-4, the damage of every damaged channel within 2 % (0.73 %;
    24 steps 0.75 %), at two thirds of the steps."""
    rpm, torque, periods = 300, 3000.0, 20
    fine = {"control": "fixed", "steps_per_mode_period": 20.0, "steps_per_mesh_period": 96}
    _, ref, d_ref = _run(default, rpm, torque, periods, fine)
    twin, _, _ = _run(default, rpm, torque, periods, TWIN)
    low, ws, d_low = _run(
        default, rpm, torque, periods, {**TWIN, "low_speed_steps_per_mesh_period": LOW}
    )
    assert low.nstep < 0.7 * twin.nstep
    np.testing.assert_allclose(ws.max_dlr, ref.max_dlr, rtol=0.005)
    np.testing.assert_allclose(ws.min_dlr, ref.min_dlr, rtol=0.005)
    np.testing.assert_allclose(ws.planet_share, ref.planet_share, atol=1e-4)
    hit = d_ref > 0
    assert hit.sum() >= 2
    np.testing.assert_allclose(d_low[hit], d_ref[hit], rtol=0.02)
