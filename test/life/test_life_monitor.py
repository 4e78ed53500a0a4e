"""Live life monitoring: the equal-share reference, the state file (atomic, refused for
another gearbox, at most one window lost on SIGKILL), the topic layout."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import yaml

from planetary_twin.dynamics.stepper import Recording, StepControl, Stepper
from planetary_twin.life.accumulator import LifeAccumulator
from planetary_twin.life.monitor import REMAINING_CAP_H, LifeMonitor, LifeStateError
from planetary_twin.model.config import bundled_config_path, parse_config
from planetary_twin.model.config import without_planet_errors as errorless
from planetary_twin.model.lumped import build_model
from planetary_twin.model.static import solve_static

RPM = math.pi / 30


def _cfg(**material):
    d = yaml.safe_load(bundled_config_path("default").read_text(encoding="utf-8"))
    d["material"].update(material)
    return parse_config(d)


def test_equal_share_reference_is_the_errorless_gearbox_quasi_statically():
    """Life penalty = damage rate / that of the errorless model at the same torque."""
    cfg = _cfg(sn_beyond_knee="sloped")
    model = build_model(cfg)
    mon = LifeMonitor(model)
    st = solve_static(model, 2000.0)
    mon.count_static(st.force, 1e6, 1.0, 1000 * RPM)
    mon.close_window()
    ideal_model = build_model(errorless(cfg))
    ideal = LifeAccumulator(ideal_model)
    ideal.count(solve_static(ideal_model, 2000.0).force[None, :], 1e6)
    ideal.add_hours(1.0, 1000 * RPM)
    ideal.mark_window()
    ref = {(i.gear, i.mode): i.damage_per_hour for i in ideal.items()}
    act = {(i.gear, i.mode): i.damage_per_hour for i in mon.items()}
    pen = mon.penalty()
    for j in (1, 2):
        for mode in ("contact", "bending"):
            key = (f"planet_{j}", mode)
            assert pen[f"planet_{j}/{mode}"] == pytest.approx(act[key] / ref[key], rel=1e-9)
    assert pen["planet_1/contact"] > 1 > pen["planet_2/contact"]  # planet 1 overloaded


def test_equal_share_rows_are_numpys_means_to_the_bit():
    """The reference's rows (each half of a row replaced by its mean) come from a
    compiled kernel; they must be numpy's np.add.reduce(half) / n to the last bit, for
    every planet count it serves and any number of rows; the accumulator's pending rows
    are then those of the numpy path."""
    from planetary_twin.life.accumulator import EQUAL_SHARE_KERNEL_MAX_N, _equal_share_rows

    rng = np.random.default_rng(18)
    for n in range(1, EQUAL_SHARE_KERNEL_MAX_N + 1):
        for k in (1, 2, 3, 17):
            peaks = rng.standard_normal((k, 2 * n)) * 10.0 ** rng.integers(-3, 9, (k, 2 * n))
            weight = rng.integers(1, 4, k).astype(float)
            want = np.empty_like(peaks)
            np.divide(np.add.reduce(peaks[:, :n], axis=1, keepdims=True), n, out=want[:, :n])
            np.divide(np.add.reduce(peaks[:, n:], axis=1, keepdims=True), n, out=want[:, n:])
            pbuf, pw = np.full((k + 5, 2 * n), np.nan), np.zeros(k + 5)
            _equal_share_rows(peaks, weight, n, pbuf, pw, 5)
            assert pbuf[5:].tobytes() == want.tobytes() and np.array_equal(pw[5:], weight)
            assert np.isnan(pbuf[:5]).all()  # nothing written before start
    model = build_model(_cfg())
    a, b = LifeAccumulator(model), LifeAccumulator(model)
    n = model.n_planets
    peaks = rng.uniform(1e3, 5e3, (9, 2 * n))
    q = np.empty_like(peaks)
    q[:, :n] = peaks[:, :n].mean(axis=1, keepdims=True)
    q[:, n:] = peaks[:, n:].mean(axis=1, keepdims=True)
    a.add_equal_share(peaks, np.ones(9))
    b.add_pending(q, np.ones(9))
    assert a._pbuf[:9].tobytes() == b._pbuf[:9].tobytes() and a._np == b._np == 9


def test_state_roundtrip_refusal_and_topic_layout(tmp_path):
    model = build_model(_cfg())
    path = tmp_path / "life.json"
    mon = LifeMonitor(model, state_file=path)
    assert not mon.loaded
    # the fixed step (27.9 steps per mesh period at 3000 rpm), for which the equal-share
    # peaks below stay under the endurance limit; the default step control resolves the
    # mesh-mode ringing there (96 steps per mesh period) and lifts them above it
    st = Stepper(
        model,
        stepping=StepControl(control="fixed"),
        recording=Recording(every=1, capacity=20000),
    )
    st.advance(0.03, 3000 * RPM, 3000.0)
    r = st.records()
    mon.feed(r["t"], r["force"], 3000 * RPM)
    mon.close_window()
    again = LifeMonitor(model, state_file=path)
    assert again.loaded and again.windows == 1
    assert again.actual.damage == pytest.approx(mon.actual.damage, rel=0, abs=0)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind
    names, pos, vel, eff = again.joint_state()
    assert names[0] == "sun/contact" and len(names) == 2 * (4 + 2)
    assert all(math.isfinite(v) for v in pos + vel + eff)
    i = names.index("planet_1/bending")
    assert pos[i] > 0 and vel[i] > 0 and eff[i] == pytest.approx((1 - pos[i]) / vel[i])
    idle = [k for k, v in enumerate(vel) if v == 0]
    assert names.index("planet_2/bending") in idle  # the unloaded pair takes no damage
    assert all(eff[k] == REMAINING_CAP_H for k in idle)  # "no damage accruing"
    level, msg, values = again.diagnostic()
    assert level == 2 and "planet" in msg  # 3000 N m wears planets 1 and 3 fast
    pen = dict(values)["planet_1/bending life_penalty"]  # "n/a": equal share takes no damage
    assert pen == "n/a" or float(pen) > 1.0  # planet 1 is the overloaded one
    other = build_model(parse_config(yaml.safe_load(bundled_config_path("case2").read_text())))
    with pytest.raises(LifeStateError, match="another gearbox config"):
        LifeMonitor(other, state_file=path)
    path.write_text("{not json")  # damaged: kept aside, the twin starts from zero
    fresh = LifeMonitor(model, state_file=path)
    assert not fresh.loaded and not path.exists()
    kept, why = fresh.refused
    assert kept.read_text() == "{not json" and "cannot read" in why
    assert fresh.diagnostic()[0] == 2 and str(kept) in fresh.diagnostic()[1]


CHILD = textwrap.dedent(
    """
    import math, sys
    from planetary_twin.model.config import load_config
    from planetary_twin.life.monitor import LifeMonitor
    from planetary_twin.model.lumped import build_model
    from planetary_twin.dynamics.stepper import Recording, Stepper

    model = build_model(load_config("default"))
    mon = LifeMonitor(model, state_file=sys.argv[1])
    st = Stepper(model, recording=Recording(every=1, capacity=20000))
    w = 3000 * math.pi / 30
    while True:
        st.advance(0.01, w, 3000.0)
        r = st.records()
        mon.feed(r["t"], r["force"], w)
        mon.close_window()
        print(mon.windows, flush=True)
    """
)


def test_sigkill_loses_at_most_the_window_in_progress(tmp_path):
    path = tmp_path / "life.json"
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True
    )
    try:
        done = 0
        while done < 4:
            line = proc.stdout.readline()
            assert line, "the child stopped"
            done = int(line)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    rest = proc.stdout.read().split()
    last = int(rest[-1]) if rest else done
    model = build_model(_cfg())
    mon = LifeMonitor(model, state_file=path)  # a torn file would raise here
    assert last <= mon.windows <= last + 1  # only the window in progress is lost
    # the saved state is exactly that of the windows it counts (deterministic re-run)
    again = LifeMonitor(model)
    st = Stepper(model, recording=Recording(every=1, capacity=20000))
    w = 3000 * RPM
    for _ in range(mon.windows):
        st.advance(0.01, w, 3000.0)
        r = st.records()
        again.feed(r["t"], r["force"], w)
        again.close_window()
    assert np.any(again.actual.damage > 0)
    assert mon.actual.damage == pytest.approx(again.actual.damage, rel=1e-12)
    assert json.loads(path.read_text())["windows"] == mon.windows
