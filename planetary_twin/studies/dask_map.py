"""Run a pure function over many independent items on Dask distributed.

:class:`Engine` is an embedded :class:`distributed.LocalCluster` by default (one
process per worker, one thread each, no dashboard, quiet logs, a temporary local
directory) or a client of an existing scheduler (``tcp://HOST:PORT``, started with
``dask scheduler`` and ``dask worker``; see ``docs/montecarlo.md``).

:meth:`Engine.map` calls ``fn(index, *args)`` for ``index`` in ``0 .. n - 1``. The items
are grouped into batches (one Dask task each) so that the per-task overhead of the
scheduler stays small against the work; the shared ``args`` are sent to the workers
once. The results come back in index order whatever the scheduling. An item that
raises is reported (:class:`ItemFailure`, with its index and message) and the other
items complete. The function must be importable on the workers (a module-level
function of an installed package).
"""

from __future__ import annotations

import contextlib
import logging
import math
import shutil
import socket
import tempfile
import time
import traceback
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from planetary_twin.base.cores import default_workers as default_workers
from planetary_twin.base.progress import bar as progress_bar

__all__ = [
    "Engine",
    "EngineError",
    "ItemFailure",
    "MapResult",
    "default_workers",
    "handshake",
    "MAX_CONNECT_TIMEOUT_S",
]

# Adaptive batches: each task should hold about this much work [s], long against
# the scheduler's cost per task (a few ms: 1 to 3 % of it) ...
TARGET_TASK_S = 0.5
# ... but a worker's last task at most this fraction of what it still has to do, so
# that the tail, where some workers are idle, stays short.
TAIL_FRACTION = 0.5


class EngineError(RuntimeError):
    """The engine cannot start or reach its workers; ``key`` names the option."""

    def __init__(self, key: str, reason: str):
        self.key = key
        self.reason = reason
        super().__init__(f"{key}: {reason}")


@dataclass(frozen=True)
class ItemFailure:
    """One item whose function raised (or whose worker died)."""

    index: int
    message: str  # "ExceptionType: text"


@dataclass
class MapResult:
    """Results of :meth:`Engine.map` in index order (None where the item failed)."""

    values: list[Any]
    failures: list[ItemFailure]
    wall_s: float  # from the first submission to the last result [s]
    compute_s: float  # sum over batches of the time spent in ``fn`` on the workers [s]
    workers: int
    batches: int
    batch_size: int
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def overhead_fraction(self) -> float:
        """``1 - compute / (wall x workers)``: the share of worker time not spent in ``fn``.

        It counts scheduling, (de)serialisation, transfer and idle workers (a tail of
        unequal batches); NaN when nothing was timed.
        """
        capacity = self.wall_s * self.workers
        return 1.0 - self.compute_s / capacity if capacity > 0 else math.nan


class _BatchSizer:
    """Cut 0..n-1 into consecutive batches whose size follows the measured cost.

    The first ``in_flight`` batches (two per worker) have ``probe`` items; every later
    batch holds about :data:`TARGET_TASK_S` of work at the mean cost per item measured
    so far, but at most :data:`TAIL_FRACTION` of one worker's share of what is left.
    A fixed ``batch_size`` disables all this.
    """

    def __init__(self, n: int, workers: int, batch_size: int | None):
        self.n = n
        self.workers = workers
        self.fixed = batch_size
        self.in_flight = 2 * workers
        self.probe = max(1, min(4, math.ceil(n / (8 * workers))))
        self.start = 0
        self.items_done = 0
        self.compute_s = 0.0
        self.sizes: list[int] = []

    @property
    def left(self) -> int:
        return self.n - self.start

    def done(self, items: int, compute_s: float) -> None:
        self.items_done += items
        self.compute_s += compute_s

    def next(self) -> tuple[int, int]:
        if self.fixed is not None:
            size = self.fixed
        elif self.items_done == 0 or self.compute_s <= 0:
            size = self.probe
        else:
            per_item = self.compute_s / self.items_done
            size = math.floor(TARGET_TASK_S / per_item)
            size = min(size, math.ceil(TAIL_FRACTION * self.left / self.workers))
        size = max(1, min(size, self.left))
        a = self.start
        self.start += size
        self.sizes.append(size)
        return a, a + size


def _run_batch(
    fn: Callable[..., Any], start: int, stop: int, args: Sequence[Any]
) -> dict[str, Any]:
    """Worker side: ``fn(i, *args)`` for i in start..stop-1, each failure caught."""
    values: list[Any] = []
    errors: list[tuple[int, str]] = []
    t0 = time.perf_counter()
    for i in range(start, stop):
        try:
            values.append(fn(i, *args))
        except Exception as exc:  # an item's failure must not cost the batch
            values.append(None)
            errors.append((i, _describe(exc)))
    return {"values": values, "errors": errors, "compute_s": time.perf_counter() - t0}


def _describe(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or traceback.format_exception_only(type(exc), exc)[-1]
    return f"{type(exc).__name__}: {text}"


def _probe() -> str:
    """Worker side: the planetary_twin version the worker imports."""
    from planetary_twin import __version__

    return __version__


#: Longest wait for closing a cluster interrupted while it started [s].
STARTUP_CLOSE_TIMEOUT_S = 10.0


def _clusters() -> list:
    """The clusters distributed knows in this process (its atexit hook closes them)."""
    from distributed.deploy.spec import SpecCluster

    return list(getattr(SpecCluster, "_instances", ()))


class Engine:
    """A Dask distributed client: an embedded LocalCluster or an existing scheduler.

    Parameters
    ----------
    workers : int, optional
        Worker processes of the embedded cluster (default: the cores available);
        ignored with ``scheduler``.
    scheduler : str, optional
        Address of a running scheduler, ``tcp://HOST:PORT``.
    timeout_s : float
        How long to wait for the scheduler and for its first worker [s].

    Raises
    ------
    EngineError
        ``--workers`` below 1, a malformed or unreachable ``--scheduler``, a
        scheduler without workers, or workers that cannot import planetary_twin.

    Notes
    -----
    Use it as a context manager; :meth:`close` stops an embedded cluster and removes
    its temporary directory.
    """

    def __init__(
        self, workers: int | None = None, scheduler: str | None = None, timeout_s: float = 5.0
    ):
        from distributed import Client

        self.scheduler = scheduler
        self._cluster = None
        self._tmp: str | None = None
        self.startup_s = math.nan
        t0 = time.perf_counter()
        if scheduler:
            _check_address(scheduler)
            timeout_s = min(float(timeout_s), MAX_CONNECT_TIMEOUT_S)
            handshake(scheduler, timeout_s)
            try:
                self.client = Client(scheduler, timeout=timeout_s)
            except (OSError, TimeoutError) as exc:
                raise EngineError(
                    "--scheduler",
                    f"cannot reach a Dask scheduler at {scheduler} within {timeout_s:g} s "
                    f"({type(exc).__name__}); start one with `dask scheduler` or leave "
                    "--scheduler out to use the embedded cluster",
                ) from None
            except Exception as exc:  # something answered, but not Dask's protocol
                raise EngineError(
                    "--scheduler",
                    f"what answers at {scheduler} is not a Dask scheduler "
                    f"({type(exc).__name__} in the handshake); check the address and port "
                    "(`dask scheduler` prints it, default port 8786)",
                ) from None
            try:
                self.client.wait_for_workers(1, timeout=timeout_s)
            except (OSError, TimeoutError):
                self.client.close()
                raise EngineError(
                    "--scheduler",
                    f"the scheduler at {scheduler} has no workers after {timeout_s:g} s; "
                    f"start some with `dask worker {scheduler}`",
                ) from None
            self._check_workers(timeout_s)
        else:
            n = default_workers() if workers is None else workers
            if not (isinstance(n, int) and n >= 1):
                raise EngineError("--workers", f"must be an integer >= 1, got {workers!r}")
            self._tmp = tempfile.mkdtemp(prefix="planetary-twin-dask-")
            before = set(_clusters())
            try:
                self._cluster = _local_cluster(n, self._tmp)
                self.client = Client(self._cluster)
            except BaseException:  # Ctrl-C or a failure while starting: leave nothing
                # a cluster interrupted in its constructor is not ours yet, but distributed
                # holds it: close it here, and not again in distributed's atexit hook,
                # which asserts on a worker still starting (Status.init) and prints that
                for cluster in [c for c in _clusters() if c not in before]:
                    cluster.shutdown_on_close = False
                    with contextlib.suppress(BaseException):
                        cluster.close(timeout=STARTUP_CLOSE_TIMEOUT_S)
                shutil.rmtree(self._tmp, ignore_errors=True)
                raise
        self.startup_s = time.perf_counter() - t0

    # ------------------------------------------------------------------ state
    @property
    def workers(self) -> int:
        """Worker threads currently known to the scheduler."""
        info = self.client.scheduler_info(n_workers=-1)
        return max(1, sum(int(w.get("nthreads", 1)) for w in info["workers"].values()))

    def describe(self) -> dict[str, Any]:
        """Where the work runs: ``{"scheduler", "embedded", "workers"}``."""
        rpc = self.client.scheduler
        return {
            "scheduler": self.scheduler or (rpc.address if rpc is not None else None),
            "embedded": self._cluster is not None,
            "workers": self.workers,
        }

    def _check_workers(self, timeout_s: float) -> None:
        from planetary_twin import __version__

        try:
            fut = self.client.submit(_probe, pure=False)
            version = fut.result(timeout=max(timeout_s, 30.0))
        except Exception as exc:
            self.client.close()
            raise EngineError(
                "--scheduler",
                f"the workers of {self.scheduler} cannot run planetary_twin "
                f"({_describe(exc)}); install the same planetary_twin on them "
                "(docs/montecarlo.md)",
            ) from None
        if version != __version__:
            logging.getLogger(__name__).warning(
                "workers run planetary_twin %s, this process %s", version, __version__
            )

    # ------------------------------------------------------------------- map
    def map(
        self,
        fn: Callable[..., Any],
        n: int,
        args: Sequence[Any] = (),
        batch_size: int | None = None,
        progress: bool | None = None,
        desc: str = "",
        unit: str = "item",
    ) -> MapResult:
        """``[fn(i, *args) for i in range(n)]`` over the workers, in batches.

        Parameters
        ----------
        fn : callable
            ``fn(index, *args)``, importable on the workers; deterministic in its
            arguments if the results are to be independent of the scheduling.
        n : int
            Number of items (>= 0).
        args : sequence
            Shared arguments, sent to the workers once.
        batch_size : int, optional
            Items per task. Default: adaptive (:class:`_BatchSizer`): small first
            batches measure the cost of an item, then batches of about
            ``TARGET_TASK_S`` of work, shrinking towards the end so that the workers
            finish together.
        progress : bool or None
            tqdm bar on stderr as batches complete (None: only on a terminal).
        desc, unit : str
            Label and unit of the progress bar.

        Returns
        -------
        MapResult

        Raises
        ------
        KeyboardInterrupt
            After cancelling the outstanding tasks.
        """
        from distributed import as_completed

        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        if batch_size is not None and batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        workers = self.workers
        sizer = _BatchSizer(n, workers, batch_size)
        values: list[Any] = [None] * n
        failures: list[ItemFailure] = []
        bar = progress_bar(n, desc, unit, show=progress)
        t0 = time.perf_counter()
        futures: dict[Any, tuple[int, int]] = {}
        try:
            # hash=False: a fresh key per call. With content keys, a second map of the
            # same arguments could reuse a key whose release from the previous call is
            # still in flight, and lose its data under the running tasks.
            shared = self.client.scatter(list(args), broadcast=True, hash=False) if args else []

            def submit() -> Any:
                a, b = sizer.next()
                fut = self.client.submit(_run_batch, fn, a, b, shared, pure=False)
                futures[fut] = (a, b)
                return fut

            first = [submit() for _ in range(sizer.in_flight) if sizer.left]
            queue = as_completed(first)
            for fut in queue:
                a, b = futures[fut]
                try:
                    out = fut.result()
                except Exception as exc:  # the batch itself died (e.g. a killed worker)
                    msg = _describe(exc)
                    failures.extend(ItemFailure(i, msg) for i in range(a, b))
                else:
                    values[a:b] = out["values"]
                    failures.extend(ItemFailure(i, m) for i, m in out["errors"])
                    sizer.done(b - a, out["compute_s"])
                if sizer.left:
                    queue.add(submit())
                if bar is not None:
                    bar.update(b - a)
        except BaseException:
            self.client.cancel(list(futures))
            raise
        finally:
            if bar is not None:
                bar.close()
        wall = time.perf_counter() - t0
        failures.sort(key=lambda f: f.index)
        return MapResult(
            values,
            failures,
            wall,
            sizer.compute_s,
            workers,
            len(futures),
            max(sizer.sizes, default=0),
            {"batch_sizes": sizer.sizes},
        )

    # ------------------------------------------------------------- lifetime
    def close(self) -> None:
        """Close the client; stop and remove an embedded cluster (quietly)."""
        from distributed.utils import silence_logging_cmgr

        with silence_logging_cmgr(logging.ERROR):  # no INFO lines at shutdown
            try:
                self.client.close()
            finally:
                if self._cluster is not None:
                    try:
                        self._cluster.close()
                    except Exception:  # pragma: no cover - best effort at shutdown
                        # distributed asserts on a worker still starting (Status.init)
                        # once the others are closed (seen after Ctrl-C); its atexit hook
                        # would close the cluster again and print that traceback
                        self._cluster.shutdown_on_close = False
                    self._cluster = None
                if self._tmp is not None:
                    shutil.rmtree(self._tmp, ignore_errors=True)
                    self._tmp = None

    def __enter__(self) -> Engine:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _check_address(address: str) -> None:
    scheme, sep, rest = address.partition("://")
    host, colon, port = rest.rpartition(":")
    if not sep or scheme not in ("tcp", "tls") or not colon or not host or not port.isdigit():
        raise EngineError(
            "--scheduler",
            f"{address!r} is not an address; give tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786",
        )


#: Longest wait for a scheduler's handshake or first worker [s], whatever is asked.
MAX_CONNECT_TIMEOUT_S = 60.0
#: Largest first message a Dask scheduler sends on a new connection (its handshake).
_MAX_HANDSHAKE_BYTES = 1 << 20


def handshake(address: str, timeout_s: float) -> None:
    """Check, within ``timeout_s``, that a Dask scheduler answers at ``address``.

    A Dask TCP listener writes its handshake as soon as it accepts a connection: a
    message of frames whose first 8 bytes are the little-endian length of what follows.
    A closed port, a silent server (an HTTP server waits for a request) or one that
    sends anything else is refused here with one line naming ``--scheduler``, before
    ``distributed.Client`` (which can wait far longer than its timeout) is asked.
    ``tls://`` addresses are only checked for a TCP connection.

    Raises
    ------
    EngineError
    """
    scheme, _, rest = address.partition("://")
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    deadline = time.monotonic() + timeout_s
    try:
        sock = socket.create_connection((host, int(port)), timeout=timeout_s)
    except OSError as exc:
        raise EngineError(
            "--scheduler",
            f"cannot reach a Dask scheduler at {address} within {timeout_s:g} s "
            f"({exc.strerror or type(exc).__name__}); start one with `dask scheduler` or "
            "leave --scheduler out to use the embedded cluster",
        ) from None
    with sock:
        if scheme != "tcp":
            return
        head = b""
        try:
            while len(head) < 8:
                sock.settimeout(max(0.01, deadline - time.monotonic()))
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    break
                head += chunk
        except OSError:
            pass
    size = int.from_bytes(head, "little") if len(head) == 8 else 0
    if not 0 < size <= _MAX_HANDSHAKE_BYTES:
        said = "nothing" if not head else f"{head[:8]!r}"
        raise EngineError(
            "--scheduler",
            f"what answers at {address} is not a Dask scheduler (it said {said} within "
            f"{timeout_s:g} s, a scheduler greets first); check the address and port "
            "(`dask scheduler` prints it, default port 8786)",
        )


def _local_cluster(n: int, directory: str):
    """An embedded cluster: n processes x 1 thread, no dashboard, quiet logs."""
    from distributed import LocalCluster

    from planetary_twin.studies.dask_worker import PRELOAD

    with warnings.catch_warnings():
        # without a dashboard the scheduler still serves its health routes over HTTP,
        # on another port when 8787 is taken (another cluster): nothing to warn about
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        return LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
            local_directory=directory,
            # Ctrl-C reaches the whole process group: the workers ignore it, this
            # process stops them (no KeyboardInterrupt traceback from each worker)
            preload=[PRELOAD],
        )
