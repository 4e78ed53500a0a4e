"""Helpers for the node tests: an isolated ROS 2 environment and a driver node.

The driver publishes /clock, input_speed and input_torque through the package's bag
player (planetary_twin.ros.player.BagPlayer, shared with ``planetary-twin demo``) and
collects the twin's outputs over real DDS (loopback only, a domain id of its own per
test run: ``PTW_TEST_DOMAIN_ID``, else ``ROS_DOMAIN_ID``, else a random one).
Conditions are awaited by spinning, never by sleeping for a fixed time.
"""

from __future__ import annotations

import contextlib
import glob
import os
import random
import tempfile
import time
from collections.abc import Iterator

os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="ptw_roslog_"))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
if "PTW_TEST_DOMAIN_ID" not in os.environ:
    # the caller's ROS_DOMAIN_ID when set (several test runs on one machine each keep to
    # their own domain), else a random one
    os.environ["PTW_TEST_DOMAIN_ID"] = os.environ.get("ROS_DOMAIN_ID") or str(
        random.SystemRandom().randint(1, 101)
    )
os.environ["ROS_DOMAIN_ID"] = os.environ["PTW_TEST_DOMAIN_ID"]

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from planetary_twin.ros.node import TwinNode  # noqa: E402
from planetary_twin.ros.player import BagPlayer  # noqa: E402

DOMAIN_ID = int(os.environ["PTW_TEST_DOMAIN_ID"])
WAIT_S = 30.0  # upper bound for a condition that should hold within milliseconds


def shm_segments() -> set:
    """Fast DDS shared-memory files present now (to clean up what a test leaves)."""
    return set(glob.glob("/dev/shm/fastrtps_*")) | set(glob.glob("/dev/shm/sem.fastrtps_*"))


def remove_new_shm(before: set) -> None:
    """Remove Fast DDS shared-memory files created since ``before`` whose owner is gone."""
    for path in shm_segments() - before:
        try:
            os.unlink(path)
        except OSError:
            pass


class Driver:
    """A node that feeds the twin and records what it publishes.

    Parameters
    ----------
    context : rclpy.context.Context
        The context to create the node in.
    prefix : str
        Namespace prefix of the twin's relative topics ("" for the root namespace).
    """

    def __init__(self, context, prefix: str = "") -> None:
        self.node = rclpy.create_node(f"ptw_driver_{os.getpid()}", context=context)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.player = BagPlayer(self.node, prefix)
        self.clock_pub, self.speed_pub, self.torque_pub = self.player.publishers
        self.received = {
            "mesh_forces": [],
            "mesh_forces/max": [],
            "load_sharing": [],
            "diagnostics": [],
            "life": [],
        }
        for topic, msg_type in (
            ("mesh_forces", JointState),
            ("mesh_forces/max", JointState),
            ("load_sharing", JointState),
            ("life", JointState),
        ):
            self.node.create_subscription(
                msg_type, prefix + topic, self.received[topic].append, qos
            )
        self.node.create_subscription(
            DiagnosticArray, "/diagnostics", self.received["diagnostics"].append, qos
        )

    @property
    def t_ns(self) -> int:
        """Last /clock value published [ns]."""
        return self.player.t_ns

    def publish_clock(self, t_ns: int) -> None:
        """Publish /clock at ``t_ns``."""
        self.player.publish_clock(t_ns)

    def publish_inputs(self, speed: float | None, torque: float | None) -> None:
        """Publish one speed and/or torque sample (None: do not publish that one)."""
        self.player.publish_inputs(speed, torque)

    def latest_diagnostics(self) -> dict:
        """The last DiagnosticArray received, as {name: DiagnosticStatus}."""
        if not self.received["diagnostics"]:
            return {}
        return {s.name: s for s in self.received["diagnostics"][-1].status}

    def destroy(self) -> None:
        """Destroy the driver node."""
        self.node.destroy_node()


def spin_until(executor, condition, timeout_s: float = WAIT_S) -> bool:
    """Spin ``executor`` until ``condition()`` is true; False if it never became true."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=0.01)
    return condition()


def subscribed(node, topic: str) -> bool:
    """True once some subscription on ``topic`` is visible to ``node``."""
    return node.count_subscribers(topic) > 0


class SimTimeRun:
    """Step a twin node through sim time, in process, over DDS.

    Parameters
    ----------
    twin : planetary_twin.ros.node.TwinNode
        A twin node created with use_sim_time in ``context``.
    driver : Driver
        The driver node in the same context.
    executor : rclpy.executors.Executor
        Executor that holds both nodes.
    """

    def __init__(self, twin, driver: Driver, executor) -> None:
        self.twin, self.driver, self.executor = twin, driver, executor
        d = driver.node
        assert spin_until(
            executor,
            lambda: (
                subscribed(d, "/clock")
                and subscribed(d, twin.monitors["speed"].name)
                and subscribed(d, twin.monitors["torque"].name)
                and d.count_publishers("mesh_forces") > 0
                and all(p.get_subscription_count() > 0 for p in twin._pubs.values())
            ),
        )

    def step(self, t_ns: int, speed: float | None, torque: float | None) -> None:
        """Set the clock to ``t_ns``, then deliver one sample of each given input."""
        twin, ex = self.twin, self.executor
        self.driver.publish_clock(t_ns)
        assert spin_until(ex, lambda: twin.get_clock().now().nanoseconds == t_ns)
        counts = {k: m.accepted + m.total_refused() for k, m in twin.monitors.items()}
        self.driver.publish_inputs(speed, torque)
        want = {"speed": speed is not None, "torque": torque is not None}

        def arrived():
            return all(
                m.accepted + m.total_refused() > counts[k]
                for k, m in twin.monitors.items()
                if want[k]
            )

        assert spin_until(ex, arrived)
        ex.spin_once(timeout_sec=0.0)

    def run(self, t0_ns: int, t1_ns: int, dt_ns: int, speed, torque) -> int:
        """Step from ``t0_ns`` (inclusive) to ``t1_ns`` (exclusive); return the end time.

        ``speed`` and ``torque`` are values or callables of the time in seconds.
        """
        t = t0_ns
        while t < t1_ns:
            s = speed(t * 1e-9) if callable(speed) else speed
            q = torque(t * 1e-9) if callable(torque) else torque
            self.step(t, s, q)
            t += dt_ns
        return t

    def settle(self) -> None:
        """Spin until the driver has received what the twin published so far."""
        keys = {
            "mesh_forces": "mesh_forces",
            "mesh_forces_max": "mesh_forces/max",
            "load_sharing": "load_sharing",
            "diagnostics": "diagnostics",
            "life": "life",
        }

        def caught_up():
            return all(
                len(self.driver.received[topic]) >= self.twin.published.get(key, 0)
                for key, topic in keys.items()
            )

        spin_until(self.executor, caught_up, timeout_s=5.0)


def own_domain(offset: int) -> int:
    """A ROS domain id of a test's own, ``offset`` (1..100) from the run's.

    For tests that start a node process: Fast DDS numbers its shared-memory ports by
    domain, and a port left by a process the suite killed can swallow a new participant's
    data (eProsima Fast-DDS issue 5053; seen as a matched node that receives nothing).
    """
    return (DOMAIN_ID + offset) % 101 + 1


def make_context(domain_id: int | None = None):
    """A fresh, initialised rclpy context on the test domain (or ``domain_id``)."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID if domain_id is None else domain_id)
    return context


def make_executor(context, *nodes):
    """A single-threaded executor holding ``nodes``."""
    ex = SingleThreadedExecutor(context=context)
    for n in nodes:
        ex.add_node(n)
    return ex


@contextlib.contextmanager
def twin_on_dds(*parameters: Parameter, **node_kwargs) -> Iterator[tuple]:
    """A twin node with a :class:`Driver` and an executor of both, in a fresh context.

    Yields ``(twin, driver, executor)``; ``parameters`` are the twin's parameter
    overrides, ``node_kwargs`` go to :class:`TwinNode` (``cli_args``, ...). On exit,
    whatever happened, the executor is shut down, the twin closed (its recording
    finished) and destroyed, the driver destroyed, the context shut down and the
    shared-memory segments they left removed.
    """
    before = shm_segments()
    context = make_context()
    twin = driver = ex = None
    try:
        twin = TwinNode(context=context, parameter_overrides=list(parameters), **node_kwargs)
        driver = Driver(context)
        ex = make_executor(context, twin, driver.node)
        yield twin, driver, ex
    finally:
        if ex is not None:
            ex.shutdown()
        if twin is not None:
            twin.close()
            twin.destroy_node()
        if driver is not None:
            driver.destroy()
        rclpy.try_shutdown(context=context)
        remove_new_shm(before)


def sim_twins():
    """Body of a fixture: yields ``start(**parameter_overrides) -> SimTimeRun``.

    Every twin node it starts (use_sim_time, with a Driver) shares one context; all
    of them, the context and the shared-memory segments they left are cleaned up
    when the fixture ends.
    """
    before = shm_segments()
    context = make_context()
    made = []

    def start(**overrides):
        ov = [Parameter("use_sim_time", value=True)]
        ov += [Parameter(k, value=v) for k, v in overrides.items()]
        twin = TwinNode(context=context, parameter_overrides=ov)
        driver = Driver(context)
        ex = make_executor(context, twin, driver.node)
        made.append((twin, driver, ex))
        return SimTimeRun(twin, driver, ex)

    yield start
    for twin, driver, ex in made:
        ex.shutdown()
        twin.close()
        twin.destroy_node()
        driver.destroy()
    rclpy.try_shutdown(context=context)
    remove_new_shm(before)


class RawCollector:
    """Subscribes raw (CDR bytes, as published) to the twin's four output topics.

    Parameters
    ----------
    context : rclpy.context.Context
        The context to create the node in.
    prefix : str
        Namespace prefix of the twin's relative topics.
    """

    TOPICS = ("mesh_forces", "mesh_forces/max", "load_sharing", "/diagnostics", "life")

    def __init__(self, context, prefix: str = "") -> None:
        self.node = rclpy.create_node(f"ptw_raw_{os.getpid()}", context=context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.received: dict[str, list[bytes]] = {t: [] for t in self.TOPICS}
        for topic in self.TOPICS:
            msg_type = DiagnosticArray if topic == "/diagnostics" else JointState
            name = topic if topic.startswith("/") else prefix + topic
            self.node.create_subscription(
                msg_type, name, self.received[topic].append, qos, raw=True
            )

    def destroy(self) -> None:
        """Destroy the collector node."""
        self.node.destroy_node()
