#!/usr/bin/env python3
"""Stand-ins of the twin node that do its input and output without (some of) its work.

Run by ``benchmarks/node_benchmark.py --floor`` as the node process instead of
``python -m planetary_twin.ros.node``, with the same ROS arguments, to tell what the
node's CPU share is made of:

* ``io``: the twin node itself (:class:`planetary_twin.ros.node.TwinNode`, its
  parameters, executor, timer, batched inputs, publishers, life hook), whose pipeline
  runs for real for its first :data:`CAPTURE_TICKS` ticks with outputs and is then
  replaced: the inputs are still taken from the middleware at every tick but no longer
  checked, applied or simulated, and each tick publishes the captured messages again,
  in their order (diagnostics at 1 Hz among them). What is left is the node's ROS side.
* ``bare``: no planetary_twin node at all: a plain rclpy node on the same executor kind
  (the EventsExecutor), the two inputs as batched raw subscriptions, a 100 Hz timer that
  takes them and publishes the same captured messages on the same topics. The floor of
  any rclpy node doing this node's I/O on this machine.
* ``timer``: an rclpy node on the same executor with a 100 Hz timer that does nothing
  (no subscription, no publisher): what waking 100 times a second through rclpy costs.
* ``sleep``: no ROS: a Python loop that sleeps to the next 10 ms deadline: what waking
  100 times a second costs a Python process on this machine.

Usage: ``python benchmarks/node_floor.py {io,bare,timer,sleep} [--rpm R] [--torque T]
--ros-args ...``.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from collections.abc import Callable

#: Ticks with outputs the ``io`` stand-in lets its real pipeline run (3 s at 100 Hz,
#: three diagnostics reports among them).
CAPTURE_TICKS = 300


def _spin(node, before_destroy: Callable[[], object] = lambda: None) -> None:
    """Spin ``node`` on the twins' executor until shutdown; then clean up and destroy it."""
    import rclpy

    from planetary_twin.ros.executor import make_executor, spin_until_shutdown

    executor = make_executor(node.context)
    executor.add_node(node)
    try:
        spin_until_shutdown(executor, node.context)
    finally:
        before_destroy()
        node.destroy_node()
        rclpy.try_shutdown()


def captured_outputs(rpm: float, torque: float, ticks: int = CAPTURE_TICKS) -> list:
    """The outputs of ``ticks`` ticks at 100 Hz of a default pipeline fed at 100 Hz."""
    from planetary_twin.twin.pipeline import PipelineSettings, TwinPipeline
    from planetary_twin.twin.runner import SPEED, TORQUE

    pipe = TwinPipeline(PipelineSettings(output_rate_hz=100.0, statistics_window_s=1.0))
    speed = rpm * 2 * math.pi / 60
    out: list = []
    k = 0
    while len(out) < ticks:
        t_ns = 1_000_000_000 + k * 10_000_000
        pipe.on_value(SPEED, t_ns - 5_000_000, speed)
        pipe.on_value(TORQUE, t_ns - 5_000_000, torque)
        got = pipe.tick(t_ns)
        if got:
            out.append(got)
        k += 1
    return out


def serve_io(argv: list[str]) -> None:
    """The twin node, its pipeline replaced by its own captured outputs after a while."""
    import rclpy

    from planetary_twin.ros.node import TwinNode

    rclpy.init(args=argv)
    node = TwinNode()
    pipeline = node.pipeline
    real_tick, real_input = pipeline.tick, pipeline.on_input
    captured: list = []
    cycle = None

    def tick(now_ns, budget_s=None):
        nonlocal cycle
        if cycle is not None:
            return next(cycle)
        got = real_tick(now_ns, budget_s)
        if got:
            captured.append(got)
            if len(captured) >= CAPTURE_TICKS:
                cycle = itertools.cycle(captured)
        return got

    def on_input(*args, **kwargs):
        return True if cycle is not None else real_input(*args, **kwargs)

    pipeline.tick, pipeline.on_input = tick, on_input
    _spin(node, node.close)


def serve_bare(argv: list[str], rpm: float, torque: float) -> None:
    """A plain rclpy node doing the twin node's input and output, nothing else."""
    import rclpy
    from std_msgs.msg import Float64

    from planetary_twin.ros.batched_inputs import BatchedInput
    from planetary_twin.ros.node import OUTPUT_QOS, message_class
    from planetary_twin.twin.messages import OUTPUT_TOPICS
    from planetary_twin.twin.pipeline import OUTPUT_TYPES

    captured = captured_outputs(rpm, torque)
    ticks = itertools.cycle(captured)
    rclpy.init(args=argv)
    node = rclpy.create_node("planetary_twin")
    keys = {key for tick in captured for key, _ in tick}
    pubs = {
        key: node.create_publisher(
            message_class(OUTPUT_TYPES[key]), OUTPUT_TOPICS[key].topic, OUTPUT_QOS
        )
        for key in keys
    }
    readers = [BatchedInput(node, Float64, t) for t in ("input_speed", "input_torque")]

    def on_tick() -> None:
        for reader in readers:
            reader.take_all()
        for key, data in next(ticks):
            pubs[key].publish(data)

    node.create_timer(0.01, on_tick)
    _spin(node, lambda: [reader.destroy() for reader in readers])


def serve_timer(argv: list[str]) -> None:
    """An rclpy node whose only entity is a 100 Hz timer that does nothing."""
    import rclpy

    rclpy.init(args=argv)
    node = rclpy.create_node("planetary_twin_timer")
    node.create_timer(0.01, lambda: None)
    _spin(node)


def serve_sleep() -> None:
    """A Python loop waking at every 10 ms deadline until SIGINT or SIGTERM."""
    import signal
    import time

    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    deadline = time.monotonic()
    while not stop:
        deadline += 0.01
        time.sleep(max(0.0, deadline - time.monotonic()))


def main(argv: list[str] | None = None) -> int:
    """Command line entry point."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ros = argv[argv.index("--ros-args") :] if "--ros-args" in argv else []
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mode", choices=("io", "bare", "timer", "sleep"))
    ap.add_argument("--rpm", type=float, default=100.0)
    ap.add_argument("--torque", type=float, default=500.0, help="N m (default 500)")
    args = ap.parse_args(argv[: len(argv) - len(ros)])
    if args.mode == "io":
        serve_io(["node_floor", *ros])
    elif args.mode == "bare":
        serve_bare(["node_floor", *ros], args.rpm, args.torque)
    elif args.mode == "timer":
        serve_timer(["node_floor", *ros])
    else:
        serve_sleep()
    return 0


if __name__ == "__main__":
    sys.exit(main())
