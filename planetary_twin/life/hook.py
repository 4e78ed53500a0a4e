"""The fatigue life of a live twin, hooked into :class:`~planetary_twin.twin.TwinPipeline`.

:func:`attach_life` listens to the pipeline's per-step feed
(:attr:`planetary_twin.twin.runner.TwinRunner.step_listeners`: every recorded step of every
advance), feeds the mesh forces (with the speed of that advance) into a
:class:`~planetary_twin.life.monitor.LifeMonitor`, and at every closed window marks the
window (damage rates of the current duty), writes the state file and adds a ``life``
output (``sensor_msgs/JointState``, layout in msg_schemas/topics.md) and a ``life``
diagnostic status. No rclpy: the node and the replay use the same hook.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planetary_twin.life.monitor import LifeMonitor, LifeThresholds
from planetary_twin.twin import diagnostics, messages
from planetary_twin.twin.runner import StepRows

__all__ = ["LifeSettings", "LifeHook", "attach_life", "LIFE_KEY"]

LIFE_KEY = "life"


@dataclass
class LifeSettings:
    """Options of the live life monitoring (node parameters ``life_*``).

    Attributes
    ----------
    design_life_h : float
        Design life [h].
    warn, error : float
        Design life consumed per hour of the worst gear and mode at which the ``life``
        diagnostic is WARN / ERROR.
    state_file : str
        JSON state file, written at every window and reloaded at start; "" = none.
    """

    design_life_h: float = 20000.0
    warn: float = 1.0
    error: float = 3.0
    state_file: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


class LifeHook:
    """The life monitor attached to one pipeline (see :func:`attach_life`)."""

    def __init__(self, pipeline: Any, settings: LifeSettings):
        self.pipeline = pipeline
        self.settings = settings
        model = pipeline.model
        self.monitor = LifeMonitor(
            model,
            settings.design_life_h,
            LifeThresholds(settings.warn, settings.error),
            settings.state_file or None,
        )
        self.monitor.actual.restart_stream()  # a loaded state: this stepper starts anew
        self.stepper = pipeline.runner.stepper
        nd = model.ndof
        #: The mesh forces' columns of the stepper's record rows (kernels.REC_*).
        self._forces = slice(1 + nd, 1 + nd + 2 * model.n_planets)
        self._warm_up()
        prefix = getattr(pipeline.settings, "status_prefix", diagnostics.DEFAULT_PREFIX)
        self.name = f"{prefix}: life"

    # -- stepping ----------------------------------------------------------------------
    def on_steps(self, feed: StepRows) -> None:
        """Step listener: count the mesh forces of these steps in the life (or, while the
        held inputs are stale or refused, only the time, without ageing)."""
        rec = feed.rows
        t = rec[:, 0]
        mon = self.monitor
        if not bool(getattr(self.pipeline, "inputs_fresh", True)):
            mon.skip_unseen(max(0.0, float(t[-1]) - feed.t_start) / 3600.0)
            return
        acc = mon.actual
        if acc.t_last is not None and t[0] < acc.t_last:  # the stepper was reset
            acc.restart_stream()
        if acc.t_last is None:  # count the first step's interval too
            acc.t_last = min(feed.t_start, float(t[0]))
        mon.feed(t, rec[:, self._forces], feed.sun_speed)

    def _warm_up(self) -> None:
        """Compile (or load from numba's cache) the kernels now, with the array layouts
        of the live feed, so that the first window does not stall the node."""
        model = self.pipeline.model
        nd, nm = model.ndof, 2 * model.n_planets
        rec = np.zeros((4, 1 + nd + 2 * nm))
        rec[:, 0] = np.arange(4) * 1e-4
        rec[:, 1 + nd : 1 + nd + nm] = 1000.0
        tmp = LifeMonitor(model, self.settings.design_life_h)
        tmp.feed(rec[:, 0], rec[:, 1 + nd : 1 + nd + nm], 1000.0)
        tmp.reference.add_equal_share(np.full((1, nm), 1000.0), np.ones(1))
        tmp.close_window()

    # -- windows -----------------------------------------------------------------------
    def on_window(self, window: Any) -> list[tuple[str, bytes]]:
        """Window listener: close the life window, save the state, publish ``life``."""
        self.monitor.close_window()
        names, pos, vel, eff = self.monitor.joint_state()
        return [(LIFE_KEY, messages.encode_joint_state(window.end_ns, names, pos, vel, eff))]

    def statuses(self) -> list:
        """The ``life`` diagnostic status (a pipeline status provider)."""
        level, msg, values = self.monitor.diagnostic()
        return [diagnostics.Status(self.name, level, msg, values)]

    def update(self, settings: LifeSettings) -> None:
        """Apply changed design life and thresholds (the state file stays)."""
        self.settings.design_life_h = settings.design_life_h
        self.settings.warn, self.settings.error = settings.warn, settings.error
        mon = self.monitor
        mon.design_life_h = settings.design_life_h
        for acc in (mon.actual, mon.reference):
            acc.design_life_h = settings.design_life_h
        mon.thresholds = LifeThresholds(settings.warn, settings.error)

    def reset(self) -> str:
        """Forget the accumulated damage (the reset service); returns a message."""
        self.monitor.reset()
        where = f", state file {self.settings.state_file}" if self.settings.state_file else ""
        return f"life state reset{where}"


def attach_life(pipeline: Any, settings: LifeSettings | None = None) -> LifeHook:
    """Hook live life monitoring into a pipeline.

    Parameters
    ----------
    pipeline : TwinPipeline
    settings : LifeSettings, optional

    Returns
    -------
    LifeHook

    Raises
    ------
    planetary_twin.life.monitor.LifeStateError
        The state file belongs to another gearbox config or cannot be read.
    planetary_twin.model.config.ConfigError
        The gearbox has no tooth geometry.
    """
    settings = settings or LifeSettings()
    if settings.state_file:
        check_state_folder(Path(settings.state_file))
    hook = LifeHook(pipeline, settings)
    pipeline.runner.step_listeners.append(hook.on_steps)
    pipeline.window_listeners.append(hook.on_window)
    pipeline.status_providers.append(hook.statuses)
    return hook


def check_state_folder(state_file: Path) -> None:
    """Refuse, at start, a state file whose folder is missing or cannot be written.

    A probe file is created and removed in the folder (``os.access`` does not see a
    read-only mount or an ACL). A disk that fills up later is reported by the ``life``
    diagnostic instead (:meth:`LifeMonitor.close_window`).

    Raises
    ------
    ValueError
        The folder does not exist or is not writable; the message names it.
    """
    parent = state_file.parent
    if not parent.is_dir():
        raise ValueError(f"life state file folder {str(parent)!r} does not exist")
    try:
        fd, probe = tempfile.mkstemp(prefix=state_file.name + ".", suffix=".tmp", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ValueError(
            f"life state file folder {str(parent)!r} is not writable ({exc.strerror or exc}): "
            "give a state file in a writable folder"
        ) from None
