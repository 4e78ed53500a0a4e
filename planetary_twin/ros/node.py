"""The planetary_twin ROS 2 node: inputs -> twin -> mesh forces, load sharing, diagnostics.

Run it with ``ros2 run planetary_twin node`` (colcon), ``planetary-twin node`` (pip)
or ``python -m planetary_twin.ros.node``; see docs/node.md. The node is a thin layer:
parameters, subscriptions, publishers, the output timer, time jumps and signals. The
twin itself (input checks, stepping, message encoding, diagnostics) is the ROS-free
:class:`planetary_twin.twin.pipeline.TwinPipeline`, the object the offline replay drives
too, so that both produce the same bytes.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import ClockChange, JumpThreshold, ROSClock
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from planetary_twin.bag import Recording
from planetary_twin.base import process_end
from planetary_twin.life.hook import LifeSettings, attach_life
from planetary_twin.ros.batched_inputs import BatchedInput, InputBatcher
from planetary_twin.ros.calibration import start_calibration
from planetary_twin.ros.executor import (
    SIGINT,
    WithInfo,
    make_executor,
    release_context,
    spin_until_shutdown,
)
from planetary_twin.twin import diagnostics, messages
from planetary_twin.twin import node_params as params
from planetary_twin.twin.budget import tick_budget
from planetary_twin.twin.pipeline import OUTPUT_TYPES, PipelineSettings, TwinPipeline
from planetary_twin.twin.runner import SPEED, TORQUE
from planetary_twin.vibration.hook import VibrationSettings, attach_vibration, output_topics

NODE_NAME = "planetary_twin"
OUTPUT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: The inputs of a twin on sim time, a callback per sample: best effort as
#: qos_profile_sensor_data, but keep last 100 (1 s at 100 Hz) instead of its 5, so that a
#: tick that holds the executor for 50 ms does not overwrite samples the model integrates
#: (a fresh-clone test run lost 5 of 501 with keep last 5).
SIM_INPUT_QOS = QoSProfile(
    depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT
)
#: Longest warm-up (kernel compilation excepted) before the node starts [s].
WARM_UP_BUDGET_S = 5.0


#: The measured accelerometer: best effort (matches every publisher), deep enough for the
#: bursts of Imu messages a kHz accelerometer sends between two executor turns.
ACCELEROMETER_QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.BEST_EFFORT)
#: ROS type of each message type name the node publishes.
_MSG_CLASSES = {messages.JOINT_STATE: JointState, messages.FLOAT64_MULTI_ARRAY: Float64MultiArray}

#: /clock as the recorder subscribes to it: best effort matches every publisher.
#: Longest wall time the first messages of an input wait for its publishers' offered QoS
#: (asked by a thread) before the input is recorded without them [s].
OFFERED_QOS_WAIT_S = 10.0
CLOCK_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
#: The rclpy class of each output type (planetary_twin.twin.messages.OUTPUTS).
MESSAGE_CLASSES = {messages.JOINT_STATE: JointState, messages.DIAGNOSTIC_ARRAY: DiagnosticArray}


def _sent_ns(info, default: int) -> int:
    """The DDS source timestamp of a received message [ns], or ``default`` if unknown."""
    t = info.get("source_timestamp") if isinstance(info, dict) else None
    return int(t) if isinstance(t, int) and t > 0 else default


def _sequence_numbers(info) -> tuple:
    """The message info's publication and reception sequence numbers (None: not filled)."""
    if not isinstance(info, dict):
        return None, None
    return tuple(
        n if isinstance(n, int) and 0 < n < 2**63 else None  # "unsupported": UINT64_MAX
        for n in (info.get("publication_sequence_number"), info.get("reception_sequence_number"))
    )


def _descriptor(p: params.Param) -> ParameterDescriptor:
    d = ParameterDescriptor(description=p.description, read_only=p.read_only)
    if p.low is None or p.high is None:
        return d
    if isinstance(p.default, float):
        d.floating_point_range = [
            FloatingPointRange(from_value=float(p.low), to_value=float(p.high), step=0.0)
        ]
    elif isinstance(p.default, int):
        d.integer_range = [IntegerRange(from_value=int(p.low), to_value=int(p.high), step=0)]
    return d


class TwinNode(Node):
    """Digital twin of a planetary gearbox, driven by speed and torque topics.

    Parameters
    ----------
    **kwargs
        Passed on to ``rclpy.node.Node`` (e.g. ``context``, ``parameter_overrides``).

    Raises
    ------
    planetary_twin.model.config.ConfigError
        When the gearbox config is invalid.
    rclpy.exceptions.InvalidParameterValueException
        When a parameter given at start-up is refused.
    """

    def __init__(self, node_name: str = NODE_NAME, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        try:
            self._build()
        except BaseException:  # a twin that cannot start leaves no node and no open file
            recording = getattr(self, "recording", None)
            if recording is not None:
                recording.close()
            self.destroy_node()
            raise

    def _build(self) -> None:
        self._values: dict = {}
        self._declaring = True  # the whole set is checked once, after the last declaration
        self.add_on_set_parameters_callback(self._on_set_parameters)
        for p in params.PARAMETERS:
            self._values[p.name] = self.declare_parameter(p.name, p.default, _descriptor(p)).value
        self._declaring = False
        v = self._values
        reason = params.check(v)
        if reason:
            raise ValueError(f"invalid parameters: {reason}")
        settings = _settings(v)
        settings.status_prefix = self.get_fully_qualified_name()
        self.pipeline = TwinPipeline(settings, logger=self.get_logger())
        # a pending shutdown (SIGINT, SIGTERM) ends a tick between two slices
        self.pipeline.runner.should_stop = lambda: not self.context.ok()
        self._last_tick_wall: float | None = None
        #: This twin's share of its thread (1 alone; 1/n for n twins on one executor,
        #: set by planetary_twin.ros.fleet_host): the compute budget of a tick is
        #: max_compute_fraction x share of the time since the last tick, so that the
        #: twins of a process together stay within max_compute_fraction of its thread.
        #: Not used once the twin is ticked by a shared timer (hand_over_tick), which
        #: gives each tick its budget (planetary_twin.ros.shared_tick).
        self.compute_share = 1.0
        #: Called as ``on_period_change(node)`` when output_rate_hz changes on a twin
        #: whose tick was handed over (hand_over_tick), instead of a new own timer.
        self.on_period_change: Callable[[TwinNode], None] | None = None
        #: Called as ``on_error(node, exc)`` when a callback of this twin raises; None:
        #: the exception goes on to the executor (main() then exits 1). A process that
        #: hosts several twins (planetary_twin.ros.fleet_host) takes the twin out alone.
        self.on_error: Callable[[TwinNode, Exception], None] | None = None

        self.recording = Recording(
            v["recording_path"],
            v["recording_split_size_mb"],
            v["recording_split_duration_s"],
            v["recording_compression"],
            self.get_logger(),
        )
        #: Fatigue life monitoring (planetary_twin.life.hook.LifeHook) or None.
        self.life = None
        try:
            # before the life hook: the warm-up's steps are not operation (the replay
            # has none), they must not count in the life
            self.pipeline.warm_up(WARM_UP_BUDGET_S)
            if v["life_enabled"]:
                self.life = attach_life(self.pipeline, _life_settings(v))
            #: Vibration (planetary_twin.vibration.hook.VibrationHook) or None.
            self.vibration = _vibration(self.pipeline, v)
        except BaseException:  # Ctrl-C during the warm-up: leave a finished recording
            self.close()  # (its last line not through /rosout, whose context is gone)
            raise
        topics = {
            o.key: (v[o.parameter], MESSAGE_CLASSES[o.type_name])
            for o in messages.OUTPUTS
            if not o.optional or (o.key == "life" and self.life is not None)
        }
        if self.life is not None:
            self._reset_life_srv = self.create_service(
                Trigger, "~/reset_life", self._on_reset_life
            )
        #: Live calibration of the planet errors (calibration.hook.CalibrationHook) or None.
        self.calibration = None
        if v["planet_loads_topic"]:  # docs/calibration.md
            try:
                self.calibration = start_calibration(self, v, topics)
            except BaseException:  # a state file that cannot be used: exit 2, recording closed
                self.recording.close()
                raise
        #: The batched measured accelerometer (wall clock): (BatchedInput, take) or None.
        self._accelerometer: tuple | None = None
        self._accelerometer_last_ns = 0
        self._vibration_io(v, topics)
        self._pubs = {}
        #: Messages published so far, per output ('mesh_forces', ..., 'diagnostics').
        self.published = dict.fromkeys(topics, 0)
        for key, (topic, msg_type) in topics.items():
            self._pubs[key] = self.create_publisher(msg_type, topic, OUTPUT_QOS)
        sim_time = self.uses_sim_time = bool(self.get_parameter("use_sim_time").value)
        #: Inputs taken at the output tick (wall clock), or None: a callback per sample.
        self.batcher: InputBatcher | None = None
        self._input_topics: dict = {}
        # each input is of its input_*_type (raw bytes; the pipeline decodes them with
        # the replay's InputDecoder); on a topic shared by both inputs (one JointState
        # with velocity and effort) the speed's subscription records it
        self._input_types = {SPEED: settings.speed_format.msgtype}
        self._input_types[TORQUE] = settings.torque_format.msgtype
        self._records_input: dict = {}
        self._recorded_inputs: set = set()
        self._unregistered: dict = {}  # topic -> records waiting for the offered QoS
        self._first_input_wall: dict = {}
        self._offered: dict = {}  # topic -> offered QoS profiles (filled by a thread)
        self._qos_stop = threading.Event()
        self._qos_thread: threading.Thread | None = None
        readers = []
        for channel, topic in ((SPEED, v["input_speed_topic"]), (TORQUE, v["input_torque_topic"])):
            msg_class = message_class(self._input_types[channel])
            if sim_time:  # the stamp is the /clock value at arrival: a callback per sample
                topic_name = self.create_subscription(
                    msg_class,
                    topic,
                    WithInfo(self._input_callback(channel)),
                    SIM_INPUT_QOS,
                    raw=True,
                ).topic_name
            else:
                reader = BatchedInput(self, msg_class, topic)
                readers.append((channel, reader))
                topic_name = reader.topic_name
            self._input_topics[channel] = topic_name
            # the first of the inputs on this topic records it
            self._records_input[channel] = list(self._input_topics.values()).count(topic_name) == 1
        if readers:
            self.batcher = InputBatcher(readers, self._take_input)
        for key, pub in self._pubs.items():
            self.recording.add_topic(pub.topic_name, OUTPUT_TYPES[key])
        if self.get_parameter("use_sim_time").value and self.recording.active:
            # record /clock too, so that the recording replays by itself (as a bag does)
            self.create_subscription(
                Clock, "/clock", WithInfo(self._on_clock), CLOCK_QOS, raw=True
            )
        if self.recording.active:
            watched = sorted(set(self._input_topics.values()))
            watched += ["/clock"] if sim_time else []
            self._qos_thread = threading.Thread(
                target=self._watch_offered_qos, args=(watched,), daemon=True
            )
            self._qos_thread.start()
        self._timer: Timer | None = self.create_timer(1.0 / v["output_rate_hz"], self._on_tick)
        # backward jumps restart the twin; the first forward one (the first /clock on sim
        # time) runs the first tick at once: inputs that came before any clock are applied
        # at the first clock's time, as the replay does, not at a later timer tick (a timer
        # that fired at 1.01 s shifted every window of the demo by 10 ms)
        self._jump_handle = self.get_clock().create_jump_callback(
            JumpThreshold(
                min_forward=Duration(nanoseconds=1),
                min_backward=Duration(nanoseconds=-1),
                on_clock_change=True,
            ),
            post_callback=self._on_time_jump,
        )
        self.get_logger().info(
            f"twin of {self.model.n_planets} planets ({v['geometry']} geometry), inputs "
            f"{_input_text(v, SPEED)} and {_input_text(v, TORQUE)}, "
            f"outputs at {v['output_rate_hz']:g} Hz"
            + (f", recording to {v['recording_path']}" if v["recording_path"] else "")
        )

    # -- the pipeline's parts, for callers and tests ------------------------------------
    @property
    def model(self):
        """The lumped model of the twin."""
        return self.pipeline.model

    @property
    def mesh_names(self) -> list:
        """Mesh names, in the order of the published arrays."""
        return self.pipeline.mesh_names

    @property
    def runner(self):
        """The pipeline's :class:`planetary_twin.twin.runner.TwinRunner`."""
        return self.pipeline.runner

    @property
    def monitors(self) -> dict:
        """The pipeline's input checks at arrival, per channel."""
        return self.pipeline.monitors

    @property
    def thresholds(self) -> diagnostics.Thresholds:
        """Alarm thresholds of the diagnostics."""
        return self.pipeline.settings.thresholds

    @property
    def output_period_s(self) -> float:
        """The output period [s] (1 / output_rate_hz)."""
        return 1.0 / self._values["output_rate_hz"]

    @property
    def compute_fraction(self) -> float:
        """max_compute_fraction: the share of the wall time the model may compute [-]."""
        return self._values["max_compute_fraction"]

    # -- parameters --------------------------------------------------------------------
    def _on_set_parameters(self, changes) -> SetParametersResult:
        new = dict(self._values)
        for p in changes:
            if p.name not in params.BY_NAME:
                continue
            new[p.name] = p.value
        if self._declaring:  # checked as a whole after the last one (a bad value would
            return SetParametersResult(successful=True)  # be blamed on the last declared)
        reason = params.check(new)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        if hasattr(self, "pipeline"):
            self._apply(new)
        self._values = new
        return SetParametersResult(successful=True)

    def _apply(self, new: dict) -> None:
        old = self._values
        self._values = new
        s = _settings(new)
        s.fill_limits(self.model.config)  # a limit left at its default follows
        self.pipeline.update(
            statistics_window_s=s.statistics_window_s,
            output_rate_hz=s.output_rate_hz,
            max_speed_rad_s=s.max_speed_rad_s,
            max_torque_nm=s.max_torque_nm,
            staleness_timeout_s=s.staleness_timeout_s,
            thresholds=s.thresholds,
            diagnostics_period_s=s.diagnostics_period_s,
            speed_rate_hz=s.speed_rate_hz,
            torque_rate_hz=s.torque_rate_hz,
            input_loss_warn=s.input_loss_warn,
        )
        if self.life is not None:
            self.life.update(_life_settings(new))
        if self.vibration is not None:
            self.vibration.update(VibrationSettings.from_parameters(new))
        if new["output_rate_hz"] != old["output_rate_hz"]:
            if self._timer is None:  # ticked by a shared timer: its owner regroups
                if self.on_period_change is not None:
                    self.on_period_change(self)
                return
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / new["output_rate_hz"], self._on_tick)

    def hand_over_tick(self) -> None:
        """Stop this twin's own output timer: a shared timer calls :meth:`tick` from now
        on (planetary_twin.ros.shared_tick; several twins ticked in one wake-up)."""
        if self._timer is not None:
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = None

    # -- inputs ------------------------------------------------------------------------
    def _input_callback(self, channel: str):
        def callback(data: bytes, info) -> None:
            try:
                self._take_input(channel, self.get_clock().now().nanoseconds, data, info)
            except Exception as exc:
                if not self.context.ok():  # a callback racing the shutdown
                    return
                if self.on_error is None:
                    raise
                self.on_error(self, exc)

        return callback

    def _take_input(self, channel: str, t_ns: int, data: bytes, info) -> None:
        if self._records_input[channel]:
            self._record_input(
                self._input_topics[channel], self._input_types[channel], data, t_ns, info
            )
        self.pipeline.on_input(channel, t_ns, data, *_sequence_numbers(info))

    def _record_input(self, topic: str, msgtype: str, data: bytes, t_ns: int, info) -> None:
        """Record a received input. Its channel is registered with the QoS its publishers
        offer, as rosbag2 records them when it discovers them: the graph is asked by a
        thread of its own (a graph query inside an executor callback hangs the
        EventsExecutor), and the first messages wait for its answer (at most
        OFFERED_QOS_WAIT_S of wall time: a long numba call holds the GIL and starves the
        thread; close() asks the graph itself for what is still waiting)."""
        if not self.recording.active:
            return
        # publish_time = the sender's source timestamp, as rosbag2 records it
        record = (topic, msgtype, data, t_ns, _sent_ns(info, t_ns))
        if topic not in self._recorded_inputs:
            waiting = self._unregistered.setdefault(topic, [])
            waiting.append(record)
            waited = time.monotonic() - self._qos_since(topic)
            if topic not in self._offered and waited < OFFERED_QOS_WAIT_S:
                return
            self._register_input(topic, msgtype)
            return
        self.recording.write(*record)

    def _qos_since(self, topic: str) -> float:
        return self._first_input_wall.setdefault(topic, time.monotonic())

    def _register_input(self, topic: str, msgtype: str) -> None:
        self._recorded_inputs.add(topic)
        self.recording.add_topic(topic, msgtype, self._offered.get(topic, []))
        for record in self._unregistered.pop(topic, []):
            self.recording.write(*record)

    def _watch_offered_qos(self, topics: list) -> None:
        """Thread: the offered QoS of each input topic's publishers, once they appear."""
        while not self._qos_stop.is_set() and not all(t in self._offered for t in topics):
            for topic in topics:
                if topic in self._offered:
                    continue
                try:
                    infos = self.get_publishers_info_by_topic(topic)
                except Exception:  # the node is going away
                    return
                if infos:
                    self._offered[topic] = [i.qos_profile for i in infos]
            self._qos_stop.wait(0.05)

    def _vibration_io(self, v: dict, topics: dict) -> None:
        """With vibration_enabled: its output topics, and the measured accelerometer."""
        if self.vibration is None:
            return
        measured = v["vibration_measured_type"] != "none"
        for key, topic in output_topics(v["vibration_topic_prefix"], measured).items():
            topics[key] = (topic, _MSG_CLASSES[OUTPUT_TYPES[key]])
        if measured:
            self._subscribe_accelerometer(v)

    def _subscribe_accelerometer(self, v: dict) -> None:
        """The measured accelerometer: recorded as received, queued in the vibration hook."""
        kind = v["vibration_measured_type"]
        msg_type, type_name = (
            (Imu, messages.IMU)
            if kind == "imu"
            else (Float64MultiArray, messages.FLOAT64_MULTI_ARRAY)
        )
        resolved: list = []

        hook = self.vibration
        if hook is None:
            return

        def take(data: bytes, info, t_ns: int) -> None:
            self.recording.write(resolved[0], type_name, data, t_ns, _sent_ns(info, t_ns))
            hook.on_message(t_ns, data)

        if not self.get_parameter("use_sim_time").value:
            # wall clock: taken in one batch at the output tick, stamped with the
            # middleware's reception time, as the speed and torque (no executor wake-up
            # per message: a 1 kHz Imu is 1000 callbacks a second otherwise)
            reader = BatchedInput(self, msg_type, v["vibration_measured_topic"], ACCELEROMETER_QOS)
            self._accelerometer = (reader, take)
            resolved.append(reader.topic_name)
        else:  # the stamp is the /clock value at arrival: a callback per message

            def callback(data: bytes, info) -> None:
                take(data, info, self.get_clock().now().nanoseconds)

            sub = self.create_subscription(
                msg_type,
                v["vibration_measured_topic"],
                WithInfo(callback),
                ACCELEROMETER_QOS,
                raw=True,
            )
            resolved.append(sub.topic_name)
        self.recording.add_topic(resolved[0], type_name, [])

    def _take_accelerometer(self, now_ns: int, wall_clock: bool) -> None:
        """The measured accelerometer messages received since the last tick (wall clock),
        each with its reception time (``now_ns`` when a /clock drives the node)."""
        if self._accelerometer is None:
            return
        reader, take = self._accelerometer
        last = self._accelerometer_last_ns
        for data, info in reader.take_all():
            t = info.get("received_timestamp", 0) if wall_clock else now_ns
            t = max(t if isinstance(t, int) and t > 0 else now_ns, last)  # in arrival order
            last = t
            take(data, info, t)
        self._accelerometer_last_ns = last

    def _on_clock(self, data: bytes, info) -> None:
        try:
            t_ns = messages.decode_clock_ns(data)
        except ValueError:
            return  # not a Clock: the time source ignores it too
        self._record_input("/clock", messages.CLOCK, data, t_ns, info)

    # -- time --------------------------------------------------------------------------
    def _on_time_jump(self, jump) -> None:
        try:
            changed = jump.clock_change in (
                ClockChange.ROS_TIME_ACTIVATED,
                ClockChange.ROS_TIME_DEACTIVATED,
            )
            if jump.delta.nanoseconds < 0 or changed:
                self.restart(f"time jumped by {jump.delta.nanoseconds * 1e-9:.6g} s")
            elif self.pipeline.last_tick_ns is None and self.uses_sim_time:
                self._on_tick()
        except Exception as exc:  # a jump callback must never raise into rcl
            self.get_logger().error(f"time jump handling failed: {exc!r}")

    def restart(self, why: str) -> None:
        """Reset the twin and forget the inputs (e.g. when a bag restarts in a loop)."""
        if self.runner.started:
            self.get_logger().info(f"{why}: twin reset")
        self.pipeline.restart()

    # -- outputs -----------------------------------------------------------------------
    def _on_tick(self) -> None:
        self.tick()

    def tick(self, now_ns: int | None = None, budget_s: float | None = None) -> None:
        """One output tick: take the inputs, run the due tick, publish and record.

        Parameters
        ----------
        now_ns : int, optional
            The node clock's time of the tick [ns] (a shared timer reads it once for
            all its twins); default: now.
        budget_s : float, optional
            The model's compute budget [s] when ``skip_ahead`` is on (a shared timer's
            share, planetary_twin.twin.budget.SharedBudget); default: this twin's own,
            ``max_compute_fraction`` x ``compute_share`` of the time since its last tick.

        An exception goes to :attr:`on_error` when set, else on to the caller.
        """
        try:
            self._tick(now_ns, budget_s)
        except Exception as exc:
            if not self.context.ok():  # SIGINT shut the context down during the tick (a
                return  # publish then fails): the end of the spin, not the twin's failure
            if self.on_error is None:
                raise
            self.on_error(self, exc)

    def _tick(self, now_ns: int | None, budget_s: float | None) -> None:
        clock = self.get_clock()
        if now_ns is None:
            now_ns = clock.now().nanoseconds
        sim = isinstance(clock, ROSClock) and clock.ros_time_is_active  # a node's is
        if self.batcher is not None:
            self.batcher.drain(now_ns, wall_clock=not sim)
        self._take_accelerometer(now_ns, wall_clock=not sim)
        wall = time.perf_counter()
        period = self.output_period_s
        since = None if self._last_tick_wall is None else wall - self._last_tick_wall
        self._last_tick_wall = wall
        budget = None
        if self._values["skip_ahead"]:
            budget = budget_s
            if budget is None:
                fraction = self._values["max_compute_fraction"]
                budget = tick_budget(fraction, self.compute_share, since, period)
        outputs = self.pipeline.tick(now_ns, budget_s=budget)
        if not self.recording.active:
            for key, data in outputs:
                self._publish(key, data, now_ns)
            return
        records = []  # recorded together after the tick's publishing: one taking of the lock
        for key, data in outputs:
            pub = self._pubs[key]
            pub.publish(data)
            self.published[key] += 1
            records.append((pub.topic_name, OUTPUT_TYPES[key], data, now_ns, None))
        self.recording.write_many(records, exact=True)  # the twin's encoders: exact

    def diagnostic_statuses(self, now_ns: int) -> list:
        """Grade the twin's state now (see planetary_twin.twin.diagnostics.evaluate)."""
        return self.pipeline.diagnostic_statuses(now_ns)

    def _publish(self, key: str, data: bytes, now_ns: int) -> None:
        pub = self._pubs[key]
        pub.publish(data)
        self.published[key] += 1
        self.recording.write(pub.topic_name, OUTPUT_TYPES[key], data, now_ns, exact=True)

    def _on_reset_life(self, request, response):
        """std_srvs/Trigger ~/reset_life: the only way to forget the accumulated damage."""
        assert self.life is not None  # the service exists only with the life hook
        try:
            response.message = self.life.reset()
            response.success = True
            self.get_logger().warning(response.message)
        except OSError as exc:
            response.success = False
            response.message = f"life reset failed: {exc}"
        return response

    def close(self) -> None:
        """Finish the recording (call before destroy_node).

        After SIGINT the context is no longer valid and the node's logger cannot
        publish to /rosout ("Failed to publish log message to rosout"): the last lines
        go to the console only, through a logger that has no /rosout publisher.
        """
        if not self.context.ok():
            name = f"{self.get_logger().name}.shutdown"
            self.recording.logger = rclpy.logging.get_logger(name)
        qos_thread = getattr(self, "_qos_thread", None)
        if qos_thread is not None:  # (not yet during the warm-up)
            self._qos_stop.set()
            qos_thread.join(timeout=1.0)
            for topic, records in list(self._unregistered.items()):
                if topic not in self._offered and self.context.ok():  # not in a callback here
                    try:
                        infos = self.get_publishers_info_by_topic(topic)
                    except Exception:  # the node is going away: record what is known
                        infos = []
                    if infos:
                        self._offered[topic] = [i.qos_profile for i in infos]
                self._register_input(topic, records[0][1])
        self.recording.close()

    def destroy_node(self) -> None:
        """Release the batched inputs (no executor knows them), then the node."""
        batcher = getattr(self, "batcher", None)
        if batcher is not None:
            for _, reader in batcher.inputs:
                reader.destroy()
            self.batcher = None
        accelerometer = getattr(self, "_accelerometer", None)
        if accelerometer is not None:
            accelerometer[0].destroy()
            self._accelerometer = None
        super().destroy_node()


def message_class(type_name: str):
    """The rclpy message class of ``pkg/msg/Type`` (e.g. ``sensor_msgs/msg/JointState``)."""
    import importlib

    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _input_text(v: dict, channel: str) -> str:
    """How an input is read, for the start-up log: topic (type.field) [unit]."""
    p = f"input_{channel}_"
    where = v[p + "type"].split("/")[-1]
    if v[p + "field"]:
        where += "." + v[p + "field"]
    if v[p + "joint"]:
        where += f"[{v[p + 'joint']}]"
    return f"{v[p + 'topic']} ({where}) [{v[p + 'unit']}]"


def _unless_default(v: dict, name: str) -> float | None:
    """The parameter's value, or None when it is at its default."""
    return None if v[name] == params.BY_NAME[name].default else v[name]


def _settings(v: dict) -> PipelineSettings:
    """The pipeline's settings from the node's parameter values."""
    return PipelineSettings(
        config_file=v["config_file"],
        geometry=v["geometry"],
        statistics_window_s=v["statistics_window_s"],
        output_rate_hz=v["output_rate_hz"],
        # at their defaults the limits follow the config's rated duty (None: the
        # pipeline takes planetary_twin.twin.inputs.config_limits)
        max_speed_rad_s=_unless_default(v, "max_speed_rad_s"),
        max_torque_nm=_unless_default(v, "max_torque_nm"),
        staleness_timeout_s=v["staleness_timeout_s"],
        thresholds=diagnostics.Thresholds(
            v["kgamma_warn"],
            v["kgamma_error"],
            v["max_dlr_warn"],
            v["max_dlr_error"],
            v["min_alarm_torque_nm"],
        ),
        hardware_id=v["hardware_id"],
        speed_name=v["input_speed_topic"],
        torque_name=v["input_torque_topic"],
        diagnostics_period_s=v["diagnostics_period_s"],
        excited_steps_per_mesh_period=v["excited_steps_per_mesh_period"],
        fox_goodwin_steps_per_mode_period=v["fox_goodwin_steps_per_mode_period"],
        low_speed_steps_per_mesh_period=v["low_speed_steps_per_mesh_period"],
        speed_format=params.input_format(v, SPEED),
        torque_format=params.input_format(v, TORQUE),
        use_receive_time=v["use_receive_time"],
        speed_rate_hz=v["input_speed_rate_hz"],
        torque_rate_hz=v["input_torque_rate_hz"],
        input_loss_warn=v["input_loss_warn"],
    )


def _vibration(pipeline: TwinPipeline, v: dict):
    """The vibration hook attached to the pipeline with vibration_enabled, else None."""
    if not v["vibration_enabled"]:
        return None
    return attach_vibration(pipeline, VibrationSettings.from_parameters(v))


def _life_settings(v: dict) -> LifeSettings:
    """The life monitoring's settings from the node's parameter values."""
    return LifeSettings(v["design_life_h"], v["life_warn"], v["life_error"], v["life_state_file"])


def main(argv: Sequence[str] | None = None) -> int:
    """Run the node until shutdown (Ctrl-C, SIGTERM or rclpy shutdown).

    Parameters
    ----------
    argv : sequence of str, optional
        Command-line arguments after the program name, ROS arguments included
        (``--ros-args -p output_rate_hz:=50.0 -r __ns:=/gearbox``); default sys.argv[1:].

    Returns
    -------
    int
        Exit status: 0 after a normal shutdown, 2 when the node could not start (a bad
        config or parameter), 1 after an error while running.
    """
    args = [sys.argv[0] if sys.argv else NODE_NAME]
    args += list(sys.argv[1:] if argv is None else argv)
    SIGINT.install()  # before rclpy.init: no KeyboardInterrupt inside a tick once spinning
    rclpy.init(args=args)
    node = None
    status = 0
    logger = rclpy.logging.get_logger(NODE_NAME)
    try:
        node = TwinNode()
        executor = make_executor(node.context, sim_time=node.uses_sim_time)
        executor.add_node(node)
        spin_until_shutdown(executor, node.context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:
        if node is None:  # config or parameter errors at start-up: input errors, as the CLI
            logger.fatal(f"cannot start: {exc}")
            status = 2
        elif rclpy.ok():  # an error while running
            logger.fatal(f"stopped by an error: {exc}")
            status = 1
        # else a callback raced the shutdown (SIGINT invalidates the context while a
        # timer publishes): a normal end
    finally:
        context = node.context if node is not None else rclpy.get_default_context()
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    release_context(context)  # the participant leaves now, rather than at the exit
    SIGINT.restore()
    # run as a program (the console scripts, python -m): end without the interpreter's
    # teardown (planetary_twin.base.process_end), which took 0.5-1.5 s after SIGINT
    return process_end.exit_if_finished(status) if argv is None else status


if __name__ == "__main__":
    sys.exit(main())
