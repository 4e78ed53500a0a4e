"""Several twins per process, as ROS 2 component containers host several nodes.

``planetary-twin fleet --namespaces /gb0,/gb1,... [--processes P] [--params-file FILE]``
(:func:`run_fleet`) shares the namespaces out over ``P`` processes (default: the CPUs
this process may run on). Each process (:func:`host_twins`) holds one rclpy context --
one DDS participant, one copy of the compiled kernels and of Python -- and runs its
twins on one executor (:func:`planetary_twin.ros.executor.make_executor`). Every twin
stays its own :class:`planetary_twin.ros.node.TwinNode` named ``planetary_twin`` in its
namespace: its own parameters (a parameter file keyed ``/gb3/planetary_twin:`` or
``/**:`` applies as to a node alone), topics, services, diagnostics
(``/gb3/planetary_twin: model``, its ``hardware_id``), recording and life state.
The twins on the wall clock are ticked together, one wake-up of the process per output
period, and share the process's compute budget
(:class:`planetary_twin.ros.shared_tick.SharedTick`); twins on sim time keep their own
timers.

One twin's failure does not stop the others: a twin that cannot start (bad config or
parameter) is logged and left out; a twin whose callback raises while running is taken
out (a last ERROR diagnostic, its recording finished, its node destroyed) while the
others go on; bad input samples are counted and skipped and a recording that fails (a
full disk) stops alone, as in a node by itself. SIGINT or SIGTERM ends every process
of the fleet, each finishing the recordings of its twins.

Exit status of a process and of the fleet: 0 when every twin ran until the end, 1 when
some twin could not start or was taken out, 2 when no twin could start.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence

#: max_compute_fraction at or above which a twin in a fleet process is warned about: the
#: models would take all the time between wake-ups and the ticks' other work comes on
#: top, so each wake-up starts later than the last (docs/node.md, "Lag").
RUNAWAY_COMPUTE_FRACTION = 0.95
#: How long the supervisor waits for its processes after forwarding a signal [s];
#: then SIGKILL (a process that ignores SIGINT for that long is hung).
STOP_TIMEOUT_S = 10.0


def normalize_namespaces(text: str) -> list[str]:
    """``"/gb0,gb1, /site/gb2"`` -> ``["/gb0", "/gb1", "/site/gb2"]``.

    Raises
    ------
    ValueError
        An empty list, an empty or invalid name, or a name given twice.
    """
    from rclpy.validate_namespace import validate_namespace

    out: list[str] = []
    for raw in text.split(","):
        ns = raw.strip()
        if not ns:
            raise ValueError(f"empty namespace in {text!r}")
        ns = "/" + ns.strip("/")
        try:
            validate_namespace(ns)
        except Exception as exc:  # rclpy's InvalidNamespaceException (several lines)
            why = str(exc).splitlines()[0].removeprefix("Invalid namespace: ").rstrip(":")
            raise ValueError(f"{raw.strip()!r} is not a valid namespace: {why}") from None
        if ns in out:
            raise ValueError(f"{ns} given twice")
        out.append(ns)
    return out


def default_processes() -> int:
    """The number of CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def split(namespaces: Sequence[str], processes: int) -> list[list[str]]:
    """Namespaces in ``processes`` contiguous shares as equal as they can be.

    ``split(["/gb0", ..., "/gb4"], 2)`` -> ``[["/gb0", "/gb1", "/gb2"], ["/gb3", "/gb4"]]``;
    never an empty share (fewer namespaces than processes: one each).
    """
    n = len(namespaces)
    p = max(1, min(processes, n))
    shares, start = [], 0
    for i in range(p):
        size = n // p + (1 if i < n % p else 0)
        shares.append(list(namespaces[start : start + size]))
        start += size
    return shares


class FleetHost:
    """The twins of one process on one executor.

    Parameters
    ----------
    namespaces : sequence of str
        One twin per namespace.
    context : rclpy.context.Context
        An initialised context (its arguments: parameter files, remapping, ...).
    executor_kind : {"events", "single"}, optional
        See :func:`planetary_twin.ros.executor.make_executor`.
    """

    def __init__(self, namespaces: Sequence[str], context, executor_kind: str | None = None):
        import rclpy

        from planetary_twin.ros.executor import make_executor
        from planetary_twin.ros.node import NODE_NAME, TwinNode
        from planetary_twin.ros.shared_tick import SharedTick

        self.context = context
        self.log = rclpy.logging.get_logger("planetary_twin_fleet")
        #: Running twins by namespace.
        self.twins: dict = {}
        #: Namespace -> why the twin could not start or was taken out.
        self.failed: dict[str, str] = {}
        self._retiring: list = []
        self.asked = len(namespaces)
        for ns in namespaces:
            if not context.ok():  # SIGINT while the twins start
                break
            try:
                twin = TwinNode(NODE_NAME, context=context, namespace=ns)
            except KeyboardInterrupt:  # Ctrl-C while this one warms up: the twins already
                for started in self.twins.values():  # built finish their recordings
                    started.close()
                    started.destroy_node()
                raise
            except Exception as exc:  # a bad config or parameter: this twin only
                if not context.ok():
                    break
                self.failed[ns] = f"cannot start: {exc}"
                self.log.fatal(f"{ns}/{NODE_NAME}: cannot start, the others go on: {exc}")
                continue
            twin.on_error = self._on_error
            self.twins[ns] = twin
            if twin.compute_fraction >= RUNAWAY_COMPUTE_FRACTION and len(namespaces) > 1:
                self.log.warning(
                    f"{ns}/{NODE_NAME}: max_compute_fraction {twin.compute_fraction:g} leaves "
                    "no time for the ticks' own work in a fleet process: the wake-ups fall "
                    "behind (16 twins at 1.0 published at 1.9 Hz); keep it below "
                    f"{RUNAWAY_COMPUTE_FRACTION:g} (default 0.8)"
                )
        self.shared_tick = SharedTick(skip=lambda twin: twin in self._retiring)
        self._regroup = False
        for twin in self.twins.values():
            twin.on_period_change = self._on_period_change
        self.shared_tick.arrange(list(self.twins.values()))
        sim = any(t.uses_sim_time for t in self.twins.values())
        self.executor = make_executor(context, executor_kind, sim_time=sim)
        for twin in self.twins.values():
            self.executor.add_node(twin)
        if self.twins:
            self.log.info(
                f"{len(self.twins)} twins in this process ({os.getpid()}): "
                f"{', '.join(self.twins)}; executor {type(self.executor).__name__}"
            )

    def _on_error(self, twin, exc: Exception) -> None:
        """A callback of ``twin`` raised: take it out after this callback."""
        if twin in self._retiring or twin.get_namespace() not in self.twins:
            return
        self._retiring.append(twin)
        fqn = twin.get_fully_qualified_name()
        self.failed[twin.get_namespace()] = f"stopped by an error: {exc!r}"
        self.log.fatal(f"{fqn}: stopped by an error, the other twins go on: {exc!r}")
        try:  # a last report, so that monitoring sees why it went silent
            from planetary_twin.twin import diagnostics, messages

            now = twin.get_clock().now().nanoseconds
            status = diagnostics.Status(
                f"{fqn}: model", 2, f"twin stopped by an error: {exc}"[:500]
            )
            data = messages.encode_diagnostic_array(
                now, [status], twin.pipeline.settings.hardware_id
            )
            twin._publish("diagnostics", data, now)
        except Exception:
            pass

    def _on_period_change(self, twin) -> None:
        """A twin's output_rate_hz changed (a parameter callback): regroup after it."""
        self._regroup = True

    def _reap(self) -> None:
        """Remove the twins taken out; regroup the shared ticks when the twins or their
        periods changed (here, between two callbacks)."""
        if not (self._retiring or self._regroup):
            return
        gone = []
        while self._retiring:
            twin = self._retiring.pop()
            self.twins.pop(twin.get_namespace(), None)
            gone.append(twin)
        self._regroup = False
        # before the nodes go: a shared timer may be on one of them
        self.shared_tick.arrange(list(self.twins.values()))
        for twin in gone:
            self.executor.remove_node(twin)
            twin.close()
            twin.destroy_node()

    def spin(self) -> None:
        """Run the twins until the context shuts down (SIGINT, SIGTERM)."""
        from rclpy.executors import ExternalShutdownException

        from planetary_twin.ros.executor import SIGINT, SPIN_TIMEOUT_S

        SIGINT.spinning = True  # from here SIGINT ends the spin through the context alone
        try:
            while self.context.ok() and self.twins:
                self.executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
                self._reap()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass

    def close(self) -> None:
        """Finish every recording, destroy the nodes and the executor."""
        self._reap()
        self.shared_tick.close()
        for twin in self.twins.values():
            try:
                twin.close()
            finally:
                twin.destroy_node()
        self.twins = {}
        self.executor.shutdown()

    def status(self) -> int:
        """0: every twin ran to the end; 1: some did not; 2: none could start."""
        if not self.failed:
            return 0
        never = [why for why in self.failed.values() if why.startswith("cannot start")]
        return 2 if len(never) == self.asked else 1


def host_twins(
    namespaces: Sequence[str],
    params_file: str | None = None,
    ros_args: Sequence[str] = (),
    executor_kind: str | None = None,
) -> int:
    """Run one twin per namespace in this process until SIGINT or SIGTERM.

    Parameters
    ----------
    namespaces : sequence of str
        Absolute namespaces, one twin each.
    params_file : str, optional
        A ROS 2 parameter file (keys ``/ns/planetary_twin`` or ``/**``).
    ros_args : sequence of str
        More ROS arguments for every twin (``-p name:=value``, ``-r from:=to``).
    executor_kind : {"events", "single"}, optional
        The executor (default: events, or single when a twin is on sim time).

    Returns
    -------
    int
        The exit status (module docstring).
    """
    import rclpy

    args = ["planetary_twin_fleet", "--ros-args"]
    if params_file:
        args += ["--params-file", params_file]
    args += list(ros_args)
    from planetary_twin.ros.executor import SIGINT, release_context

    SIGINT.install()  # before rclpy.init, which chains its own handler to this one
    rclpy.init(args=args)
    context = rclpy.get_default_context()
    host = None
    try:
        host = FleetHost(namespaces, context, executor_kind)
        if host.twins:
            host.spin()
    except KeyboardInterrupt:
        pass
    finally:
        if host is not None:
            host.close()
        rclpy.try_shutdown()
    release_context(context)  # the participant leaves now; the process may end at once
    SIGINT.restore()
    return 2 if host is None else host.status()


def _child_command(share, params_file, ros_args, executor_kind) -> list[str]:
    cmd = [sys.executable, "-m", "planetary_twin.cli", "fleet", "--namespaces", ",".join(share)]
    cmd += ["--processes", "1"]
    if params_file:
        cmd += ["--params-file", params_file]
    if executor_kind:
        cmd += ["--executor", executor_kind]
    if ros_args:
        cmd += ["--ros-args", *ros_args]
    return cmd


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    os.setsid()  # our own process group: a terminal's Ctrl-C reaches the supervisor only
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except Exception:
        pass


def run_fleet(
    namespaces: Sequence[str],
    processes: int | None = None,
    params_file: str | None = None,
    ros_args: Sequence[str] = (),
    executor_kind: str | None = None,
) -> int:
    """Run the fleet: in this process when one is asked, else supervise ``processes``.

    The supervisor starts one ``planetary-twin fleet --processes 1`` per share
    (:func:`split`), forwards SIGINT and SIGTERM to them, and returns the worst exit
    status (a process killed by a signal counts 1).
    """
    shares = split(namespaces, processes or default_processes())
    if len(shares) == 1:
        return host_twins(shares[0], params_file, ros_args, executor_kind)
    children = [
        subprocess.Popen(
            _child_command(share, params_file, ros_args, executor_kind),
            preexec_fn=_die_with_parent,
        )
        for share in shares
    ]
    stopping: list[int] = []

    def forward(signum, _frame):
        stopping.append(signum)
        for child in children:
            if child.poll() is None:
                child.send_signal(signum)

    old = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        while any(c.poll() is None for c in children) and not stopping:
            time.sleep(0.1)
        deadline = time.monotonic() + STOP_TIMEOUT_S
        for child in children:
            try:
                child.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
    codes = [c.returncode for c in children]
    from planetary_twin.base import process_end

    process_end.work_finished()  # the supervisor holds no file and no ROS context
    return max((1 if code < 0 else code) for code in codes)
