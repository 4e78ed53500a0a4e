"""Live life monitoring: the accumulator of the measured duty, its errorless reference,
window rates, the ``life`` diagnostic and a crash-safe state file (no rclpy here).

:class:`LifeMonitor` wraps two :class:`~planetary_twin.life.accumulator.LifeAccumulator`:

* ``actual``: the peak mesh forces of every mesh period, as simulated from the
  measured speed and torque;
* ``reference``: the same mesh periods with every planet at the **equal share**: the
  peak forces of the N sun meshes (and of the N ring meshes) replaced by their mean.
  Quasi-statically that is exactly the errorless gearbox at the same torque (the sun
  torque fixes the sum of the sun-mesh forces, and each planet's ring-mesh force equals
  its sun-mesh force); dynamically it keeps the measured duty and the fluctuation common
  to all planets and removes the unequal sharing. ``damage rate / reference damage
  rate`` per planet is the life penalty of the configured errors at the measured duty
  (offline, ``planetary-twin life`` runs the errorless model itself).

The state file (JSON: both accumulators, the window count, the config hash) is written
at each window with a temporary file in the same folder, ``fsync`` and ``os.replace``
(then the folder is fsynced): a crash leaves the previous or the new file, never a torn
one, so at most the window in progress is lost. A state of another config is refused.
"""

from __future__ import annotations

import errno
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planetary_twin.base.atomic_file import write_atomically
from planetary_twin.life.accumulator import LifeAccumulator, LifeItem, config_hash
from planetary_twin.model.lumped import Model

__all__ = [
    "LifeMonitor",
    "LifeThresholds",
    "LifeStateError",
    "LifeStateDamaged",
    "REMAINING_CAP_H",
    "keep_aside",
    "remove_stray_temporaries",
]

STATE_KIND = "planetary_twin life state"
REMAINING_CAP_H = 1e12  # published for "no damage accruing" (outputs carry no inf)
OK, WARN, ERROR = 0, 1, 2


class LifeStateError(ValueError):
    """A life state file cannot be used (another gearbox, unreadable, wrong kind)."""


@dataclass(frozen=True)
class LifeThresholds:
    """Levels of the ``life`` diagnostic, in design-life consumption per hour.

    ``rate x design_life_h`` of the worst gear and mode at or above ``warn`` is WARN,
    at or above ``error`` ERROR (1.0 consumes the design life exactly in
    ``design_life_h`` hours of this duty).
    """

    warn: float = 1.0
    error: float = 3.0


class LifeMonitor:
    """Accumulated damage, damage rate and remaining life of a live twin.

    Parameters
    ----------
    model : Model
    design_life_h : float
        Design life [h].
    thresholds : LifeThresholds, optional
    state_file : str or Path, optional
        Where the state is kept; loaded at construction when it exists.

    Raises
    ------
    LifeStateError
        The state file belongs to another gearbox config or cannot be read.
    """

    def __init__(
        self,
        model: Model,
        design_life_h: float = 20000.0,
        thresholds: LifeThresholds | None = None,
        state_file: str | Path | None = None,
    ):
        self.model = model
        self.design_life_h = float(design_life_h)
        self.thresholds = thresholds or LifeThresholds()
        self.actual = LifeAccumulator(model, design_life_h)
        self.reference = LifeAccumulator(model, design_life_h)
        self.config_hash = config_hash(model.config)
        self.windows = 0
        self.state_file = Path(state_file) if state_file else None
        self.loaded = False
        self._n = model.n_planets
        self.actual.on_closed = self._mirror
        #: Model time driven by stale or refused inputs, not aged [h] (since the start).
        self.unseen_hours = 0.0
        #: The last failed save ("" when the last save succeeded): path and errno.
        self.save_error = ""
        #: Where a refused (damaged) state file was kept aside at start, and why.
        self.refused: tuple[Path, str] | None = None
        if self.state_file is not None:
            remove_stray_temporaries(self.state_file)
            if self.state_file.exists():
                try:
                    self.load(self.state_file)
                    self.loaded = True
                except LifeStateDamaged as exc:
                    self.refused = (keep_aside(self.state_file), str(exc))

    # -------------------------------------------------------------- feeding
    def feed(self, t: np.ndarray, force: np.ndarray, sun_speed: float | np.ndarray) -> int:
        """Add consecutive stepper steps (see :meth:`LifeAccumulator.feed`)."""
        hours0 = self.actual.hours
        closed = self.actual.feed(t, force, sun_speed)
        self.reference.hours += self.actual.hours - hours0
        self.reference.last_speed = self.actual.last_speed
        return closed

    def _mirror(self, peaks: np.ndarray, weight: np.ndarray) -> None:
        """The closed mesh periods at the equal share, into the reference (ndarray.mean's
        sum and division, the same bits, in one compiled call: this runs at every step
        feed that closes a mesh period)."""
        self.reference.add_equal_share(peaks, weight)

    def count_static(self, force: np.ndarray, periods: float, hours: float, speed: float):
        """Add ``periods`` mesh periods at quasi-static forces (2N) over ``hours``."""
        n = self._n
        q = np.array(force, dtype=float)
        q[:n] = q[:n].mean()
        q[n:] = q[n:].mean()
        for acc, f in ((self.actual, force), (self.reference, q)):
            acc.count(np.asarray(f, dtype=float)[None, :], periods)
            acc.add_hours(hours, speed)

    def close_window(self) -> None:
        """End a window: its damage rates become the current duty's; save the state.

        A save that fails (read-only folder, full disk, file-size limit) does not raise:
        the state stays in memory, :attr:`save_error` says why (the ``life`` diagnostic
        is ERROR) and the next window tries again.
        """
        self.actual.mark_window()
        self.reference.mark_window()
        self.windows += 1
        if self.state_file is not None:
            self._save_reporting(self.state_file)

    def _save_reporting(self, path: Path) -> bool:
        try:
            self.save(path)
        except OSError as exc:
            self.save_error = f"cannot write the life state {path}: {_oserror(exc)}"
            return False
        self.save_error = ""
        return True

    def reset(self) -> None:
        """Forget all accumulated damage (the explicit reset service) and save.

        Atomic: when the save fails the accumulated state is restored in memory and the
        ``OSError`` is raised (the service answers success=false, nothing was lost).
        """
        before = (self.actual.to_state(), self.reference.to_state(), self.windows)
        self.actual.reset()
        self.reference.reset()
        self.windows = 0
        if self.state_file is not None:
            try:
                self.save(self.state_file)
            except OSError as exc:
                self.actual.load_state(before[0])
                self.reference.load_state(before[1])
                self.windows = before[2]
                self.save_error = f"cannot write the life state {self.state_file}: {_oserror(exc)}"
                raise
            self.save_error = ""
        self.refused = None
        self.unseen_hours = 0.0

    def skip_unseen(self, hours: float) -> None:
        """Model time the twin ran on held inputs that were stale or refused: not aged.

        The mesh period in progress is dropped (the forces are not continuous across the
        gap); the hours are counted in :attr:`unseen_hours` and reported.
        """
        self.unseen_hours += max(0.0, float(hours))
        self.actual.restart_stream()

    # -------------------------------------------------------------- outputs
    def items(self) -> list[LifeItem]:
        """Per gear and mode, as :meth:`LifeAccumulator.items`."""
        return self.actual.items()

    def penalty(self) -> dict[str, float | None]:
        """Life penalty per planet and mode: damage rate / equal-share damage rate.

        None where the reference takes no damage (every stress below the endurance
        limit at equal sharing) or no window has closed.
        """
        ref = {(i.gear, i.mode): i for i in self.reference.items()}
        out: dict[str, float | None] = {}
        for it in self.actual.items():
            if not it.gear.startswith("planet"):
                continue
            r0 = ref[(it.gear, it.mode)].damage_per_hour
            r = it.damage_per_hour
            ok = math.isfinite(r) and math.isfinite(r0) and r0 > 0
            out[f"{it.gear}/{it.mode}"] = r / r0 if ok else None
        return out

    def joint_state(self) -> tuple[list[str], list[float], list[float], list[float]]:
        """Layout of the ``life`` topic (sensor_msgs/JointState), no NaN or inf.

        Returns
        -------
        names, position, velocity, effort
            ``<gear>/<mode>``; accumulated damage (Miner sum, 1 = end of life); damage
            per hour over the last window (0 before the first window); remaining life at
            that rate [h] (:data:`REMAINING_CAP_H` when no damage accrues).
        """
        names, pos, vel, eff = [], [], [], []
        for it in self.items():
            names.append(f"{it.gear}/{it.mode}")
            pos.append(float(it.damage))
            r = it.damage_per_hour
            vel.append(float(r) if math.isfinite(r) else 0.0)
            rem = it.remaining_life_h
            eff.append(float(min(rem, REMAINING_CAP_H)) if math.isfinite(rem) else REMAINING_CAP_H)
        return names, pos, vel, eff

    def diagnostic(self) -> tuple[int, str, list[tuple[str, str]]]:
        """The ``life`` diagnostic item: level, message and key/value strings."""
        level, msg, values = self._diagnostic()
        values.append(("hours_unseen", f"{self.unseen_hours:.6g}"))
        if self.refused is not None:
            kept, why = self.refused
            values.append(("refused_state", str(kept)))
            return (
                ERROR,
                f"the life state file was refused at start ({why}); kept as {kept}; "
                "damage counted from zero since",
                values,
            )
        if self.save_error:
            return ERROR, self.save_error + "; the state is kept in memory, retrying", values
        return level, msg, values

    def _diagnostic(self) -> tuple[int, str, list[tuple[str, str]]]:
        items = self.items()
        if self.windows == 0:
            return OK, "no window yet", [("design_life_h", f"{self.design_life_h:g}")]
        worst = max(
            items,
            key=lambda i: i.design_life_per_hour if math.isfinite(i.design_life_per_hour) else -1,
        )
        ratio = worst.design_life_per_hour if math.isfinite(worst.design_life_per_hour) else 0.0
        level = OK
        if ratio >= self.thresholds.error:
            level = ERROR
        elif ratio >= self.thresholds.warn:
            level = WARN
        if ratio > 0:
            msg = (
                f"{worst.gear} {worst.mode}: consuming {ratio:.3g} h of design life per hour, "
                f"{_h(worst.remaining_life_h)} left at this duty"
            )
        else:
            msg = "no damage accruing at this duty"
        values = [
            ("design_life_h", f"{self.design_life_h:g}"),
            ("worst", f"{worst.gear}/{worst.mode}"),
            ("design_life_per_hour", f"{ratio:.6g}"),
            ("windows", str(self.windows)),
            ("hours", f"{self.actual.hours:.6g}"),
        ]
        for it in items:
            key = f"{it.gear}/{it.mode}"
            r = it.damage_per_hour if math.isfinite(it.damage_per_hour) else 0.0
            values += [
                (f"{key} damage", f"{it.damage:.6g}"),
                (f"{key} damage_per_hour", f"{r:.6g}"),
                (f"{key} remaining_h", _h(it.remaining_life_h, raw=True)),
            ]
        for key, p in self.penalty().items():
            values.append((f"{key} life_penalty", "n/a" if p is None else f"{p:.4g}"))
        return level, msg, values

    # ---------------------------------------------------------------- state
    def to_state(self) -> dict[str, Any]:
        """JSON-ready state of both accumulators."""
        return {
            "kind": STATE_KIND,
            "config_hash": self.config_hash,
            "config_name": self.model.config.name,
            "design_life_h": self.design_life_h,
            "windows": self.windows,
            "actual": self.actual.to_state(),
            "reference": self.reference.to_state(),
        }

    def save(self, path: str | Path) -> Path:
        """Write the state atomically (``base.atomic_file.write_atomically``)."""
        return write_atomically(path, json.dumps(self.to_state(), allow_nan=False))

    def load(self, path: str | Path) -> None:
        """Restore a saved state, every field checked before anything is changed.

        Raises
        ------
        LifeStateError
            A state of another gearbox config (hash): the wrong file was given.
        LifeStateDamaged
            Unreadable, not a life state, or a field of the wrong type, shape or range
            (the message names the field).
        """
        p = Path(path)
        try:
            state = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError) as exc:
            raise LifeStateDamaged(f"cannot read the life state {p}: {exc}") from None
        if not isinstance(state, dict) or state.get("kind") != STATE_KIND:
            raise LifeStateDamaged(f"{p} is not a planetary_twin life state file")
        if state.get("config_hash") != self.config_hash:
            raise LifeStateError(
                f"the life state {p} belongs to another gearbox config "
                f"({state.get('config_name')!r}, hash {str(state.get('config_hash'))[:12]}); "
                f"this config is {self.model.config.name!r} (hash {self.config_hash[:12]}): "
                "give this gearbox's state file, or reset the life state"
            )
        actual = LifeAccumulator(self.model, self.design_life_h)
        reference = LifeAccumulator(self.model, self.design_life_h)
        for name, acc in (("actual", actual), ("reference", reference)):
            part = state.get(name)
            if not isinstance(part, dict):
                raise LifeStateDamaged(
                    f"the life state {p} is damaged: {name}: expected a mapping, "
                    f"got {str(part)[:40]!r}"
                )
            try:
                acc.load_state(part)
            except (KeyError, TypeError, ValueError) as exc:
                raise LifeStateDamaged(f"the life state {p} is damaged: {name}.{exc}") from None
        windows = state.get("windows")
        if isinstance(windows, bool) or not isinstance(windows, int) or not 0 <= windows < 2**53:
            raise LifeStateDamaged(
                f"the life state {p} is damaged: windows: {str(windows)[:40]} is not a "
                "whole number >= 0"
            )
        for name, acc in (("actual", actual), ("reference", reference)):
            mine = getattr(self, name)
            mine.load_state(acc.to_state())
        self.windows = windows


class LifeStateDamaged(LifeStateError):
    """A life state file that cannot be used: unreadable, or a field out of its range."""


def remove_stray_temporaries(state_file: Path) -> list[Path]:
    """Remove the temporary files a killed save left beside ``state_file``.

    :meth:`LifeMonitor.save` writes ``<name>.<random>.tmp`` and renames it; a process
    killed in between leaves it behind. Returns what was removed.
    """
    removed = []
    for tmp in state_file.parent.glob(state_file.name + ".*.tmp"):
        try:
            tmp.unlink()
            removed.append(tmp)
        except OSError:
            pass
    return removed


def keep_aside(path: Path) -> Path:
    """Rename a refused state file to ``<name>.refused-<UTC time>[-k]``, never over a file."""
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    for k in range(1000):
        target = path.with_name(f"{path.name}.refused-{stamp}" + (f"-{k}" if k else ""))
        if not target.exists():
            os.rename(path, target)
            return target
    raise LifeStateError(f"cannot keep the refused life state {path} aside: too many copies")


def _oserror(exc: OSError) -> str:
    name = errno.errorcode.get(exc.errno or 0, "")
    return f"[{name or exc.errno}] {exc.strerror or exc}"


def _h(hours: float, raw: bool = False) -> str:
    if not math.isfinite(hours):
        return "unbounded" if raw else "unbounded life"
    return f"{hours:.6g}" if raw else f"{hours:.3g} h"
