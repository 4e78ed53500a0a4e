"""TwinRunner and InputMonitor without ROS: input timing, skipping ahead, failures."""

from types import SimpleNamespace

import numpy as np
import pytest

from planetary_twin.twin.inputs import InputMonitor
from planetary_twin.twin.runner import SPEED, TORQUE, TwinRunner

MS = 1_000_000


class FakeStepper:
    """Records every advance; its 'cost' is charged to a fake wall clock."""

    def __init__(self, clock=None, cost_per_model_s=0.0):
        self.clock = clock
        self.cost = cost_per_model_s
        self.calls = []
        self.reset()

    def reset(self):
        self.t = 0.0
        self.status, self.message = "ok", ""
        self.window_resets = 0

    def advance(self, interval, speed, torque):
        self.calls.append((round(interval, 9), speed, torque))
        self.t += interval
        if self.clock is not None:
            self.clock.now += interval * self.cost

    def snapshot(self):
        f = np.full(4, 1.0)
        return SimpleNamespace(force=f, deflection=f, deflection_rate=f)

    def window_stats(self, reset=True):
        self.window_resets += reset
        return SimpleNamespace(kgamma=1.0, planet_share=np.full(2, 0.5))


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_waits_for_both_inputs_then_holds_each_sample_from_its_time():
    st = FakeStepper()
    r = TwinRunner(st, window_s=1.0)
    r.push(SPEED, 10 * MS, 100.0)
    assert r.advance_to(20 * MS) is None and not r.started
    r.push(TORQUE, 25 * MS, 50.0)
    r.push(SPEED, 27 * MS, 200.0)
    out = r.advance_to(30 * MS)
    assert r.started and out.stamp_ns == 30 * MS
    assert st.calls == [(0.002, 100.0, 50.0), (0.003, 200.0, 50.0)]
    assert r.advance_to(30 * MS) is None  # no time passed


def test_windows_close_on_time():
    r = TwinRunner(FakeStepper(), window_s=0.05)
    r.push(SPEED, 0, 1.0)
    r.push(TORQUE, 0, 1.0)
    windows = [
        out.window for t in range(10, 210, 10) if (out := r.advance_to(t * MS)).window is not None
    ]
    assert [(w.start_ns, w.end_ns) for w in windows] == [
        (0, 50 * MS),
        (50 * MS, 100 * MS),
        (100 * MS, 150 * MS),
        (150 * MS, 200 * MS),
    ]


def test_skips_ahead_when_the_model_cannot_keep_up():
    clock = FakeClock()
    st = FakeStepper(clock, cost_per_model_s=4.0)  # 4 s of work per model second
    r = TwinRunner(st, window_s=10.0, clock=clock)
    r.push(SPEED, 0, 1.0)
    r.push(TORQUE, 0, 1.0)
    r.advance_to(10 * MS, budget_s=0.02)  # learns the cost
    for k in range(2, 12):
        r.push(SPEED, k * 10 * MS - 5 * MS, float(k))
        out = r.advance_to(k * 10 * MS, budget_s=0.02)
        assert out.stamp_ns == k * 10 * MS  # outputs stay on the clock
    # each 10 ms tick may only simulate 0.02 / 4 = 5 ms: the rest is lag
    assert r.counters.skips == 10
    assert r.counters.lag_s == pytest.approx(10 * 0.005, rel=1e-6)
    assert r.counters.model_s == pytest.approx(0.01 + 10 * 0.005, rel=1e-6)
    assert st.calls[-1][1] == 11.0  # the latest input is in use
    assert clock.now <= 0.04 + 10 * 0.02 + 1e-9  # never more work than budgeted


def test_no_budget_simulates_everything_deterministically():
    """Without a budget a model 100 times slower than real time still simulates every
    interval, with the zero-order hold of each sample from its time; a sample stamped
    before the time already simulated (a late one) holds from then on."""
    st = FakeStepper(FakeClock(), cost_per_model_s=100.0)
    r = TwinRunner(st, window_s=1.0, clock=st.clock)
    r.push(SPEED, 0, 1.0)
    r.push(TORQUE, 0, 2.0)
    expected, t, speed = [], 0, 1.0  # by hand, in ms
    for k in range(1, 20):
        r.push(SPEED, k * 7 * MS, float(k))
        r.advance_to(k * 10 * MS)
        held_from = max(7 * k, t)  # a late sample (7k < t) holds from t
        if held_from > t:
            expected.append((round((held_from - t) * 1e-3, 9), speed, 2.0))
        speed, t = float(k), 10 * k
        expected.append((round((t - held_from) * 1e-3, 9), speed, 2.0))
    assert st.calls == expected
    assert r.counters.late_samples == sum(1 for k in range(1, 20) if 7 * k < 10 * (k - 1))
    assert r.counters.lag_s == 0.0 and r.counters.skips == 0
    assert r.counters.model_s == pytest.approx(0.19, rel=1e-12)


def test_failure_resets_the_stepper_and_restarts_at_the_tick():
    st = FakeStepper()
    r = TwinRunner(st, window_s=1.0)
    r.push(SPEED, 0, 1.0)
    r.push(TORQUE, 0, 1.0)
    r.advance_to(10 * MS)
    st.status, st.message = "failed", "boom"
    out = r.advance_to(20 * MS)
    assert out.failure == "boom" and out.snapshot is None
    assert st.status == "ok" and r.counters.failures == 1
    assert r.advance_to(30 * MS).snapshot is not None


def test_non_finite_snapshot_is_never_passed_on():
    st = FakeStepper()
    st.snapshot = lambda: SimpleNamespace(
        force=np.array([np.nan]), deflection=np.zeros(1), deflection_rate=np.zeros(1)
    )
    r = TwinRunner(st)
    r.push(SPEED, 0, 1.0)
    r.push(TORQUE, 0, 1.0)
    out = r.advance_to(10 * MS)
    assert out.snapshot is None and out.failure


def test_late_samples_apply_now_and_restart_forgets_everything():
    r = TwinRunner(FakeStepper())
    r.push(SPEED, 0, 1.0)
    r.push(TORQUE, 0, 1.0)
    r.advance_to(50 * MS)
    r.push(SPEED, 20 * MS, 3.0)
    assert r.counters.late_samples == 1
    r.advance_to(60 * MS)
    assert r.stepper.calls[-1] == (0.01, 3.0, 1.0)
    r.restart()
    assert not r.started and r.current_inputs == {SPEED: None, TORQUE: None}
    assert r.counters.restarts == 1


def test_queue_is_bounded():
    r = TwinRunner(FakeStepper(), max_queue=5)
    for k in range(20):
        r.push(SPEED, k, float(k))
    assert r.counters.collapsed_samples == 15 and r.current_inputs[SPEED] == 14.0


def test_input_monitor_counts_each_kind_and_flags_the_first():
    m = InputMonitor("input_speed", "rad/s", 3000.0, 0.5)
    kinds = [
        m.check(v, t).kind
        for v, t in [(1.0, 10), (float("nan"), 11), ("x", 12), (-1.0, 13), (5000.0, 14), (2.0, 5)]
    ]
    assert kinds == [None, "non_finite", "non_finite", "negative", "too_large", "out_of_order"]
    assert m.refused == {"non_finite": 2, "negative": 1, "too_large": 1, "out_of_order": 1}
    assert m.check(float("inf"), 20).first_of_kind is False
    assert m.check(-2.0, 20).first_of_kind is False
    assert m.accepted == 1 and m.last_value == 1.0
    assert not m.is_stale(10 + 400 * MS) and m.is_stale(10 + 600 * MS)
    m.restart()
    assert m.is_stale(0) and m.age_s(0) is None


def test_snapshot_check_sees_every_non_finite_value_and_no_other():
    """runner._finite answers from the sum of the values when it is finite; a sum that
    overflows (finite values near the float limit) is checked value by value."""
    from planetary_twin.twin.runner import _finite

    big = np.full(4, 1e308)
    assert _finite(np.zeros(3), np.ones(2), np.arange(4.0))
    assert _finite(big, big, -big)  # the sums overflow, every value is finite
    for bad in (np.nan, np.inf, -np.inf):
        for k in range(3):
            arrays = [np.ones(3), np.ones(3), np.ones(3)]
            arrays[k][1] = bad
            assert not _finite(*arrays)
    assert not _finite(np.array([np.inf, -np.inf]), np.zeros(1), np.zeros(1))  # inf - inf
