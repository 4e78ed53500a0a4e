"""The twin node in process, over real DDS on loopback, driven by a test /clock."""

import math

import pytest
import rclpy
from node_harness import make_context, remove_new_shm, shm_segments, sim_twins, spin_until
from rclpy.exceptions import InvalidParameterValueException
from rclpy.parameter import Parameter

from planetary_twin.ros.node import TwinNode
from planetary_twin.twin import diagnostics as dg

MS = 1_000_000
T0 = 1_000 * 1_000_000_000  # sim time origin of the tests (1000 s)


@pytest.fixture
def sim():
    """A twin node with use_sim_time and a driver, in one context."""
    yield from sim_twins()


def _finite(msg):
    return all(math.isfinite(x) for arr in (msg.position, msg.velocity, msg.effort) for x in arr)


def test_publishes_mesh_forces_load_sharing_and_diagnostics(sim):
    run = sim(statistics_window_s=0.5)
    run.run(T0, T0 + 1_200 * MS, 10 * MS, speed=50.0, torque=500.0)
    run.settle()
    got = run.driver.received
    n = run.twin.model.n_planets
    names = run.twin.mesh_names
    assert names == [f"sun_planet_{j}" for j in range(1, n + 1)] + [
        f"ring_planet_{j}" for j in range(1, n + 1)
    ]
    assert len(got["mesh_forces"]) > 50
    for msg in got["mesh_forces"]:
        assert list(msg.name) == names
        assert len(msg.position) == len(msg.velocity) == len(msg.effort) == 2 * n
        assert _finite(msg)
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got["mesh_forces"]]
    assert stamps == sorted(stamps) and T0 <= stamps[0] and stamps[-1] < T0 + 1_200 * MS
    assert max(got["mesh_forces"][-1].effort) > 0.0  # loaded meshes carry force
    assert len(got["load_sharing"]) >= 2 and len(got["mesh_forces/max"]) >= 2
    share = got["load_sharing"][-1]
    assert list(share.name) == [f"planet_{j}" for j in range(1, n + 1)] + ["kgamma"]
    assert sum(share.effort[:n]) == pytest.approx(1.0, rel=1e-6)
    assert share.effort[n] == pytest.approx(n * max(share.effort[:n]), rel=1e-6)
    mx = got["mesh_forces/max"][-1]
    assert list(mx.name) == names and _finite(mx)
    assert all(f >= 0.0 for f in mx.effort)
    diag = run.driver.latest_diagnostics()
    life = "/planetary_twin: life"  # planetary_twin.life.hook (life_enabled)
    assert set(diag) == {dg.LOAD_SHARING, dg.DYNAMIC_LOAD, dg.CONTACT, dg.INPUTS, dg.MODEL, life}
    assert diag[dg.INPUTS].level == bytes([dg.OK])
    values = {kv.key: kv.value for kv in diag[dg.LOAD_SHARING].values}
    assert float(values["kgamma"]) == pytest.approx(share.effort[n], rel=1e-5)
    assert all(s.hardware_id == run.twin.model.config.name for s in diag.values())


def test_waits_for_inputs_and_reports_stale(sim):
    run = sim(statistics_window_s=0.1)
    run.run(T0, T0 + 300 * MS, 10 * MS, speed=None, torque=None)
    run.settle()
    assert run.driver.received["mesh_forces"] == []
    diag = run.driver.latest_diagnostics()
    assert diag[dg.INPUTS].level == bytes([dg.STALE])
    assert "never received" in diag[dg.INPUTS].message
    assert diag[dg.LOAD_SHARING].level == bytes([dg.STALE])


def test_silent_input_becomes_stale_and_outputs_stay_finite(sim):
    run = sim(statistics_window_s=0.1, staleness_timeout_s=0.05, diagnostics_period_s=0.1)
    t = run.run(T0, T0 + 200 * MS, 10 * MS, speed=50.0, torque=300.0)
    t = run.run(t, t + 300 * MS, 10 * MS, speed=None, torque=300.0)  # speed goes silent
    run.settle()
    diag = run.driver.latest_diagnostics()
    assert diag[dg.INPUTS].level == bytes([dg.STALE])
    assert "input_speed" in diag[dg.INPUTS].message
    assert "input_torque" not in diag[dg.INPUTS].message
    assert all(_finite(m) for m in run.driver.received["mesh_forces"])


@pytest.mark.parametrize(
    "speed, torque, channel, kind",
    [
        (math.nan, 100.0, "speed", "non_finite"),
        (math.inf, 100.0, "speed", "non_finite"),
        (-10.0, 100.0, "speed", "negative"),
        (1.0e4, 100.0, "speed", "too_large"),
        (50.0, math.nan, "torque", "non_finite"),
        (50.0, -math.inf, "torque", "non_finite"),
        (50.0, -5.0, "torque", "negative"),
        (50.0, 1.0e9, "torque", "too_large"),
    ],
)
def test_bad_inputs_are_refused_counted_and_reported(sim, speed, torque, channel, kind):
    run = sim(statistics_window_s=0.1, diagnostics_period_s=0.1)
    t = run.run(T0, T0 + 150 * MS, 10 * MS, speed=50.0, torque=100.0)
    t = run.run(t, t + 100 * MS, 10 * MS, speed=speed, torque=torque)
    run.settle()
    mon = run.twin.monitors[channel]
    assert mon.refused[kind] == 10
    assert mon.last_value in (50.0, 100.0)  # the last good value is held
    assert all(_finite(m) for m in run.driver.received["mesh_forces"])
    warned = [
        a
        for a in run.driver.received["diagnostics"]
        if any(s.name == dg.INPUTS and s.level == bytes([dg.WARN]) for s in a.status)
    ]
    assert warned, "refused samples must show as WARN on /diagnostics"
    t = run.run(t, t + 200 * MS, 10 * MS, speed=50.0, torque=100.0)  # still running
    run.settle()
    assert run.driver.latest_diagnostics()[dg.INPUTS].level == bytes([dg.OK])
    assert len(run.driver.received["mesh_forces"]) > 30


def test_zero_torque_publishes_no_nan_and_is_not_an_alarm(sim):
    run = sim(statistics_window_s=0.1, diagnostics_period_s=0.1)
    run.run(T0, T0 + 300 * MS, 10 * MS, speed=50.0, torque=0.0)
    run.settle()
    got = run.driver.received
    assert got["mesh_forces"] and all(_finite(m) for m in got["mesh_forces"])
    assert got["load_sharing"] and all(_finite(m) for m in got["load_sharing"])
    diag = run.driver.latest_diagnostics()
    assert diag[dg.LOAD_SHARING].level == bytes([dg.OK])
    assert "not graded" in diag[dg.LOAD_SHARING].message
    assert diag[dg.DYNAMIC_LOAD].level == bytes([dg.OK])


def test_backwards_time_jump_restarts_the_twin(sim):
    run = sim(statistics_window_s=0.1)
    t = run.run(T0, T0 + 300 * MS, 10 * MS, speed=50.0, torque=200.0)
    assert run.twin.runner.counters.restarts == 0
    run.run(T0, T0 + 300 * MS, 10 * MS, speed=50.0, torque=200.0)  # bag loops
    run.settle()
    assert run.twin.runner.counters.restarts == 1
    assert run.twin.runner.t_ns < t
    stamps = [
        m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        for m in run.driver.received["mesh_forces"]
    ]
    assert min(stamps[len(stamps) // 2 :]) < max(stamps[: len(stamps) // 2])
    assert all(_finite(m) for m in run.driver.received["mesh_forces"])


def test_model_failure_resets_and_reports_error(sim):
    run = sim(statistics_window_s=0.1, diagnostics_period_s=0.1)
    stepper = run.twin.runner.stepper
    advance = stepper.advance
    calls = {"n": 0}

    def failing_advance(interval, speed, torque):
        advance(interval, speed, torque)
        calls["n"] += 1
        if calls["n"] == 12:
            stepper.status, stepper.message = "failed", "injected non-finite state"

    stepper.advance = failing_advance
    run.run(T0, T0 + 400 * MS, 10 * MS, speed=50.0, torque=200.0)
    run.settle()
    assert run.twin.runner.counters.failures == 1
    errors = [
        s
        for a in run.driver.received["diagnostics"]
        for s in a.status
        if s.name == dg.MODEL and s.level == bytes([dg.ERROR])
    ]
    assert errors and "injected" in errors[0].message
    assert stepper.status == "ok"
    assert all(_finite(m) for m in run.driver.received["mesh_forces"])
    assert run.driver.latest_diagnostics()[dg.MODEL].level != bytes([dg.ERROR])


def test_parameter_updates_are_validated(sim):
    run = sim()
    twin = run.twin

    def set_one(name, value):
        return twin.set_parameters([Parameter(name, value=value)])[0]

    res = set_one("kgamma_warn", 1.5)  # above kgamma_error (1.3)
    assert not res.successful and "kgamma_error" in res.reason
    res = set_one("output_rate_hz", 0.0)  # outside its range
    assert not res.successful
    res = set_one("geometry", "constant")  # read-only
    assert not res.successful and "read-only" in res.reason
    res = set_one("max_dlr_error", 1.0)  # below max_dlr_warn (1.5)
    assert not res.successful
    res = set_one("output_rate_hz", 10)  # an integer for a double parameter
    assert not res.successful
    assert twin.get_parameter("kgamma_warn").value == pytest.approx(1.15)
    res = set_one("kgamma_error", 2.0)
    assert res.successful and twin.thresholds.kgamma_error == 2.0
    res = set_one("output_rate_hz", 50.0)
    assert res.successful
    res = set_one("statistics_window_s", 0.2)
    assert res.successful and twin.runner.window_ns == 200 * MS
    res = set_one("max_speed_rad_s", 100.0)
    assert res.successful and twin.monitors["speed"].max_value == 100.0
    t = run.run(T0, T0 + 100 * MS, 20 * MS, speed=50.0, torque=10.0)
    run.run(t, t + 100 * MS, 20 * MS, speed=150.0, torque=10.0)
    assert twin.monitors["speed"].refused["too_large"] == 5


def test_parameter_refused_over_the_parameter_service(sim):
    from rcl_interfaces.srv import SetParameters

    run = sim()
    client = run.driver.node.create_client(SetParameters, "/planetary_twin/set_parameters")
    assert spin_until(run.executor, client.service_is_ready)
    req = SetParameters.Request()
    req.parameters = [Parameter("kgamma_warn", value=5.0).to_parameter_msg()]
    future = client.call_async(req)
    assert spin_until(run.executor, future.done)
    result = future.result().results[0]
    assert not result.successful and "kgamma_error" in result.reason


def test_bad_start_up_parameters_are_refused():
    before = shm_segments()
    context = make_context()
    try:
        # the whole set is checked after the last declaration, and the message names the
        # parameters at fault (it used to blame the last one declared, life_error)
        with pytest.raises(ValueError) as err:
            TwinNode(
                context=context,
                parameter_overrides=[
                    Parameter("kgamma_warn", value=2.0),
                    Parameter("kgamma_error", value=1.5),
                ],
            )
        assert "kgamma_warn (2) must not exceed kgamma_error (1.5)" in str(err.value)
        with pytest.raises(ValueError) as err:
            TwinNode(context=context, parameter_overrides=[Parameter("geometry", value="wobbly")])
        assert "geometry must be one of constant, varying, not 'wobbly'" in str(err.value)
        assert "life_error" not in str(err.value)
        with pytest.raises(ValueError) as err:  # in the range, but below Fox-Goodwin's bound
            TwinNode(
                context=context,
                parameter_overrides=[Parameter("fox_goodwin_steps_per_mode_period", value=2.0)],
            )
        assert "fox_goodwin_steps_per_mode_period must be 0 (off) or at least 3.5" in str(
            err.value
        )
        with pytest.raises(ValueError) as err:  # in the range, but below the least floor
            TwinNode(
                context=context,
                parameter_overrides=[Parameter("low_speed_steps_per_mesh_period", value=2.0)],
            )
        assert "low_speed_steps_per_mesh_period must be 0 (off) or at least 4, not 2" in str(
            err.value
        )
        with pytest.raises((ValueError, InvalidParameterValueException), match="nonexistent"):
            TwinNode(
                context=context,
                parameter_overrides=[Parameter("config_file", value="/nonexistent/gearbox.yaml")],
            )
    finally:
        rclpy.try_shutdown(context=context)
        remove_new_shm(before)


def test_example_parameter_file_lists_every_parameter_with_its_default():
    from pathlib import Path

    import yaml

    from planetary_twin.twin.node_params import PARAMETERS

    path = Path(__file__).resolve().parents[2] / "config" / "node_params.yaml"
    values = yaml.safe_load(path.read_text())["/**"]["ros__parameters"]
    assert values == {p.name: p.default for p in PARAMETERS}
    assert all(type(values[p.name]) is type(p.default) for p in PARAMETERS)


def test_node_starts_with_the_example_parameter_file():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "config" / "node_params.yaml"
    before = shm_segments()
    context = rclpy.Context()
    from node_harness import DOMAIN_ID

    rclpy.init(
        context=context,
        domain_id=DOMAIN_ID,
        args=["twin", "--ros-args", "--params-file", str(path), "-p", "output_rate_hz:=50.0"],
    )
    try:
        twin = TwinNode(context=context)
        assert twin.get_parameter("output_rate_hz").value == 50.0
        assert twin.get_parameter("geometry").value == "varying"
        twin.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        remove_new_shm(before)


def test_launch_file_names_the_installed_executable_and_parameter_file():
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    text = (root / "launch" / "twin.launch.py").read_text()
    tree = ast.parse(text)
    names = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in names
    assert 'executable="node"' in text and '"node_params.yaml"' in text
    assert (root / "config" / "node_params.yaml").exists()


def test_input_limits_follow_the_rated_duty_at_their_defaults():
    # nrel5mw_stage1: carrier input, rated 12.1 rpm and 4.18 MN·m; the sun-sized
    # defaults (3000 rad/s, 5000 N·m) would refuse every torque sample
    from planetary_twin.twin.runner import SPEED, TORQUE

    before = shm_segments()
    context = make_context()
    try:
        twin = TwinNode(
            context=context,
            parameter_overrides=[
                Parameter("config_file", value="nrel5mw_stage1"),
                Parameter("geometry", value="constant"),
            ],
        )
        mon = twin.pipeline.monitors
        assert mon[SPEED].max_value == pytest.approx(1.5 * 12.1 * math.pi / 30)
        assert mon[TORQUE].max_value == pytest.approx(2 * 4.180074e6)
        # a value given explicitly wins, and a change back to the default follows again
        twin.set_parameters([Parameter("max_torque_nm", value=1.0e6)])
        assert mon[TORQUE].max_value == 1.0e6
        twin.set_parameters([Parameter("max_torque_nm", value=5000.0)])
        assert mon[TORQUE].max_value == pytest.approx(2 * 4.180074e6)
        twin.close()
        twin.destroy_node()
        plain = TwinNode(context=context)
        assert plain.pipeline.monitors[TORQUE].max_value == 5000.0
        # the step scheme's parameter reaches the stepper: the twin's 4.5 by default
        assert plain.runner.stepper.stepping.fox_goodwin_steps_per_mode_period == 4.5
        # and the low-speed floor: 16 steps per mesh period at 300 rpm (h = 56), 24 off
        low_dt = plain.runner.stepper.time_step(300 * math.pi / 30)
        plain.close()
        plain.destroy_node()
        off = TwinNode(
            context=context,
            parameter_overrides=[
                Parameter("fox_goodwin_steps_per_mode_period", value=0.0),
                Parameter("low_speed_steps_per_mesh_period", value=0.0),
            ],
        )
        assert off.runner.stepper.stepping.fox_goodwin_steps_per_mode_period == 0.0
        assert low_dt / off.runner.stepper.time_step(300 * math.pi / 30) == pytest.approx(1.5)
        off.close()
        off.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        remove_new_shm(before)
