"""The offline ``vibration`` study: the predicted signal at the sensors, its orders,
spectrum, peaks and indicators, as the ``--json`` document (docs/vibration.md).

:func:`predict` runs the twin's stepper at one speed and torque, feeds every step to a
:class:`~planetary_twin.vibration.sensor.SensorModel` and the samples to an
:class:`~planetary_twin.vibration.orders.OrderTracker` until the requested number of whole
base revolutions is averaged; :func:`vibration_study` turns that into the document.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from planetary_twin.dynamics.kernels import REC_X
from planetary_twin.dynamics.stepper import Recording, Stepper
from planetary_twin.model.config import GearboxConfig, ToothFault
from planetary_twin.model.kinematics import input_to_sun, member_speeds
from planetary_twin.model.lumped import Model, build_model
from planetary_twin.vibration.faults import fault_frequencies, fault_lines
from planetary_twin.vibration.indicators import indicators, ser_by_harmonic
from planetary_twin.vibration.orders import (
    OrderTracker,
    amplitude_spectrum,
    default_points_per_revolution,
    sideband_families,
    spectrum_peaks,
)
from planetary_twin.vibration.sensor import (
    SensorModel,
    SensorSettings,
    order_base_speed,
    settings_from_config,
)

__all__ = ["Prediction", "predict", "vibration_study", "fault_dict", "WARMUP_S", "PEAKS"]

#: Model time simulated before the sensor starts, at least (and one base revolution):
#: the start from the static solution (mean stiffness) rings down in it.
WARMUP_S = 0.2
PEAKS = 50
RECORD_CAPACITY = 65536


@dataclass
class Prediction:
    """What :func:`predict` computed (SI)."""

    model: Model
    settings: SensorSettings
    sun_speed: float
    sun_torque: float
    samples: np.ndarray  # (n_sensors, n) over the analysed revolutions [m/s²]
    angles: np.ndarray  # (n,) base angle of each sample [rad]
    average: np.ndarray  # (n_sensors, P) synchronous average
    revolutions: int
    sample_rate: float
    steps: int
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def mesh_order(self) -> int:
        """Z_ring: the mesh order of every arrangement."""
        teeth = self.model.teeth
        return int(teeth["ring"]) if teeth is not None else 0


def predict(
    model: Model,
    sun_speed: float,
    sun_torque: float,
    settings: SensorSettings,
    revolutions: int = 8,
    progress: Callable[[float], None] | None = None,
    points_per_revolution: int | None = None,
    profile: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> Prediction:
    """The predicted sensor signal over ``revolutions`` whole base revolutions.

    Parameters
    ----------
    model : Model
        With tooth geometry (a mesh order).
    sun_speed, sun_torque : float
        Model inputs [rad/s], [N m] (:func:`~planetary_twin.model.kinematics.input_to_sun`).
    settings : SensorSettings
    revolutions : int
        Whole base revolutions in the synchronous average (and in the record).
    progress : callable, optional
        Called with the fraction done (0..1) now and then.
    points_per_revolution : int, optional
        Angle grid; default: a power of two covering 12 mesh orders and the samples.
    profile : (durations [s], sun speeds [rad/s], sun torques [N m]), optional
        Inputs held over consecutive intervals after the warm-up (at ``sun_speed``,
        ``sun_torque``): a measured record's speed history. The record then spans the
        intervals, whole, and the average holds its last ``revolutions`` whole
        revolutions; without it the inputs are constant and the record ends once
        ``revolutions`` whole revolutions are in.
    """
    if model.teeth is None:
        raise ValueError("the vibration study needs tooth geometry (gears: in the config)")
    w_base = order_base_speed(model, sun_speed)
    if not (w_base > 0 and sun_torque > 0):
        raise ValueError("the vibration study needs a positive speed and torque")
    t_rev = 2 * math.pi / w_base
    z = int(model.teeth["ring"])
    spr = settings.sample_rate * t_rev
    points = points_per_revolution or default_points_per_revolution(z, spr)
    st = Stepper(model, recording=Recording(every=1, capacity=RECORD_CAPACITY))
    dt = st.time_step(sun_speed)
    piece = min(t_rev / 16, dt * (RECORD_CAPACITY - 2))
    # warm-up; the static part of each ring-mesh force is its mean over whole mesh periods
    warm = max(WARMUP_S, t_rev)
    t_mesh = 1.0 / model.toothed_mesh_frequency(sun_speed)
    tail = []
    done_t = 0.0
    while done_t < warm - 1e-12:
        step = min(piece, warm - done_t)
        st.advance(step, sun_speed, sun_torque)
        done_t += step
        rows = st.record_rows()
        tail.append(rows.copy())
        keep_t = rows[-1, 0] - 4 * t_mesh if rows.size else 0.0
        tail = [r for r in tail if r.size and r[-1, 0] >= keep_t]
    n = model.n_planets
    nd = model.ndof
    last = np.concatenate(tail)
    periods = max(int((last[-1, 0] - last[0, 0]) / t_mesh), 1)
    sel = last[:, 0] > last[-1, 0] - periods * t_mesh
    static = last[sel, REC_X + nd + n : REC_X + nd + 2 * n].mean(axis=0)
    sm = SensorModel(model, settings)
    sm.prime(static)
    tracker = OrderTracker(
        z, revolutions=revolutions, points_per_revolution=points, channels=sm.n_sensors
    )
    chunks: list[np.ndarray] = []
    angles: list[np.ndarray] = []

    def advance(interval: float, speed: float, torque: float) -> None:
        st.advance(interval, speed, torque)
        y = sm.feed(st.record_rows(), speed)
        a = sm.sample_angles
        if y.shape[1]:
            chunks.append(y)
            angles.append(a)
            tracker.push(y, a)

    if profile is None:
        guard = 0
        while tracker.completed < revolutions:
            advance(piece, sun_speed, sun_torque)
            if progress is not None:
                progress(min(tracker.completed / revolutions, 1.0))
            guard += 1
            if guard > 64 * (revolutions + 4) * 16:  # pragma: no cover - a stalled clock
                raise RuntimeError("the order tracker does not advance")
    else:
        durations, speeds, torques = (np.asarray(v, dtype=float) for v in profile)
        for i, (left, speed, torque) in enumerate(zip(durations, speeds, torques)):
            longest = min(
                2 * math.pi / order_base_speed(model, speed) / 16,
                st.time_step(speed) * (RECORD_CAPACITY - 2),
            )
            while left > 1e-12:
                step = min(left, longest)
                advance(step, float(speed), float(torque))
                left -= step
            if progress is not None and i % 100 == 0:
                progress(i / len(durations))
    samples = np.concatenate(chunks, axis=1)
    ang = np.concatenate(angles)
    # the record: the samples of the averaged revolutions (about), or the whole profile
    end = ang[-1]
    first = end - 2 * math.pi * revolutions if profile is None else -math.inf
    keep = ang >= first
    return Prediction(
        model=model,
        settings=settings,
        sun_speed=sun_speed,
        sun_torque=sun_torque,
        samples=samples[:, keep],
        angles=ang[keep],
        average=tracker.average(),
        revolutions=revolutions,
        sample_rate=settings.sample_rate,
        steps=int(st.nstep),
        extra={"points_per_revolution": points, "warmup_s": warm},
    )


def fault_dict(f: ToothFault) -> dict[str, Any]:
    """A fault as JSON: member (``sun``, ``planet_K``, ``ring``), tooth, depth, extent."""
    member = f"planet_{f.planet + 1}" if f.member == "planet" else f.member
    return {
        "member": member,
        "tooth": f.tooth,
        "depth": f.depth,
        "extent": f.extent,
        "position": f.position,
    }


def _line_amplitude(freq: np.ndarray, amp: np.ndarray, f0: float) -> float:
    """Largest amplitude within ±1 bin of ``f0`` (a line between two bins shows in both)."""
    if freq.size < 2:
        return math.nan
    df = freq[1] - freq[0]
    sel = np.abs(freq - f0) <= df
    return float(amp[sel].max()) if sel.any() else math.nan


def sensor_doc(
    pred: Prediction,
    s: int,
    fault_hz: dict[str, float] | None = None,
    members: list[str] | None = None,
) -> dict[str, Any]:
    """One sensor's entry of the ``--json`` document."""
    z = pred.mesh_order
    x = pred.samples[s]
    avg = pred.average[s]
    orders, amps = _orders(avg, z)
    freq, spec = amplitude_spectrum(x, pred.sample_rate)
    ind = indicators(x, avg, z)
    angle = pred.settings.angles[s]
    out: dict[str, Any] = {
        "angle_deg": math.degrees(angle),
        "direction": pred.settings.directions[s],
        "orders": [{"order": int(k), "amplitude_m_s2": float(a)} for k, a in zip(orders, amps)],
        "peaks": spectrum_peaks(freq, spec, PEAKS),
        "indicators": ind,
        "ser_by_harmonic": ser_by_harmonic(*_orders(avg, z, full=True), z),
        "sideband_families": [
            {k: v for k, v in fam.items() if k != "sidebands"}
            for fam in sideband_families(
                *_orders(avg, z, full=True), z, pred.model.n_planets, harmonics=3
            )
        ],
        "frequency_resolution_hz": float(freq[1] - freq[0]) if freq.size > 1 else None,
    }
    if fault_hz and members:
        mesh_hz = pred.model.toothed_mesh_frequency(pred.sun_speed)
        lines = []
        for m in members:
            for line in fault_lines(mesh_hz, fault_hz[m], top_hz=0.4 * pred.sample_rate):
                lines.append(
                    {
                        "member": m,
                        **line,
                        "amplitude_m_s2": _line_amplitude(freq, spec, line["frequency_hz"]),
                    }
                )
        out["fault_lines"] = lines
    return out


def _orders(avg: np.ndarray, z: int, full: bool = False) -> tuple[np.ndarray, np.ndarray]:
    from planetary_twin.vibration.orders import order_spectrum

    orders, amps = order_spectrum(avg)
    if full:
        return orders, amps
    top = min(int(orders[-1]), 4 * z)  # at least 3 Z + the sidebands of the third harmonic
    return orders[: top + 1], amps[: top + 1]


def vibration_study(
    cfg: GearboxConfig,
    input_speed: float,
    input_torque: float,
    sensors_deg: list[float] | None = None,
    fault: ToothFault | None = None,
    revolutions: int = 8,
    name: str = "",
    progress: Callable[[float], None] | None = None,
) -> tuple[dict[str, Any], Prediction]:
    """The ``vibration --json`` document and the prediction behind it.

    Parameters
    ----------
    cfg : GearboxConfig
    input_speed, input_torque : float
        Of the input member [rad/s], [N m].
    sensors_deg : list of float, optional
        Sensor angles replacing the configured ones [deg].
    fault : ToothFault, optional
        A tooth fault added to the configured ones.
    revolutions : int
        Whole base revolutions averaged.
    name : str
        What to call the config in the output.
    progress : callable, optional
        Fraction done.
    """
    faults = tuple(cfg.faults) + ((fault,) if fault is not None else ())
    cfg = replace(cfg, faults=faults)
    model = build_model(cfg)
    settings = settings_from_config(cfg, sensors_deg)
    sun_speed, sun_torque = input_to_sun(model, input_speed, input_torque)
    pred = predict(model, sun_speed, sun_torque, settings, revolutions, progress)
    speeds = member_speeds(model, input_speed)
    fhz = fault_frequencies(model, sun_speed)
    base = "carrier" if model.reaction_member == "ring" else "ring"
    members = sorted({f.member for f in faults}, key=["sun", "planet", "ring"].index)
    z = pred.mesh_order
    doc: dict[str, Any] = {
        "config": name or cfg.name,
        "rpm": input_speed * 30 / math.pi,
        "torque_nm": input_torque,
        "input_member": cfg.input_member,
        "carrier_hz": abs(speeds["carrier"]) / (2 * math.pi),
        "mesh_hz": model.toothed_mesh_frequency(sun_speed),
        "mesh_order": float(z),
        "order_base": base,
        "order_base_hz": order_base_speed(model, sun_speed) / (2 * math.pi),
        "sample_rate_hz": pred.sample_rate,
        "revolutions": revolutions,
        "points_per_revolution": pred.extra["points_per_revolution"],
        "fault": fault_dict(faults[0]) if faults else None,
        "faults": [fault_dict(f) for f in faults],
        "fault_frequencies_hz": fhz,
        "fault_orders": {
            k: v / (order_base_speed(model, sun_speed) / (2 * math.pi)) for k, v in fhz.items()
        },
        "transfer_mass_kg": SensorModel(model, settings).transfer_mass,
        "window": {
            "shape": settings.window_shape,
            "width_deg": math.degrees(settings.window_width),
        },
        "highpass_hz": settings.highpass,
        "sensors": [sensor_doc(pred, s, fhz, members) for s in range(len(settings.angles))],
    }
    return doc, pred


def _energy_db(measured: float, predicted: float, floor: float) -> float:
    """10 log10((E_m + floor) / (E_p + floor)): a residual that a noise floor bounds."""
    return 10.0 * math.log10((measured + floor) / (predicted + floor))


def _fault_energy(freq: np.ndarray, amp: np.ndarray, lines: list[dict]) -> float:
    vals = [_line_amplitude(freq, amp, ln["frequency_hz"]) for ln in lines]
    return float(sum(v * v / 2.0 for v in vals if math.isfinite(v)))


#: Speed spread (max - min) over the mean above which ``compare`` follows the record's
#: speed instead of predicting at the mean speed (0.5 %: a line at 3 Z_ring moves by
#: 1.9 orders at 124 teeth, a bin of the whole-record spectrum and more).
STATIONARY_SPREAD = 0.005
#: Length of the pieces over which a record's inputs are held [s] (the node's 100 Hz).
PROFILE_PIECE_S = 0.01


def _input_profile(model: Model, record, torque: float) -> tuple:
    """(durations, sun speeds, sun torques) of a record's inputs, held over pieces of
    :data:`PROFILE_PIECE_S` (their means; the last piece may be shorter)."""
    fs = record.sample_rate
    n = record.speed_rpm.size
    per = max(int(round(PROFILE_PIECE_S * fs)), 1)
    edges = np.arange(0, n, per)
    counts = np.diff(np.append(edges, n))
    w_in = np.add.reduceat(np.asarray(record.speed_rpm, dtype=float), edges) / counts
    w_in *= math.pi / 30
    if record.torque_nm is not None:
        tq = np.add.reduceat(np.asarray(record.torque_nm, dtype=float), edges) / counts
    else:
        tq = np.full(edges.size, float(torque))
    suns = [input_to_sun(model, float(w), float(t)) for w, t in zip(w_in, tq)]
    if any(not (w > 0) for w, _ in suns):
        raise ValueError("the record's speed is not positive throughout")
    return counts / fs, np.array([w for w, _ in suns]), np.array([t for _, t in suns])


def compare_study(
    cfg: GearboxConfig,
    record,
    torque: float | None = None,
    sensor_deg: float | None = None,
    revolutions: int = 8,
    threshold_db: float = 6.0,
    name: str = "",
    progress: Callable[[float], None] | None = None,
) -> tuple[dict[str, Any], Prediction, dict[str, Any]]:
    """Measured against predicted: indicators, orders, the residual per sideband family.

    The prediction follows the record's input speed (and its ``torque_nm``, else
    ``torque`` [N m]) held over 10 ms pieces, as the live twin takes 100 Hz inputs, when
    the speed varies by more than :data:`STATIONARY_SPREAD` of its mean; else it runs at
    the mean speed and torque (a stationary record) over as many revolutions as the
    record holds. Either way at the record's sample rate, the synchronous averages over
    at most ``revolutions`` and the whole-record spectra over the same length. A
    family's residual is ``10 log10((E_meas + E_floor) / (E_pred + E_floor))`` with
    ``E_floor`` twice the measured noise floor (the median line energy of its spectrum
    times the family's lines; noise against nothing reads +1.8 dB): flagged when its
    residual exceeds ``threshold_db`` in magnitude. Families: the synchronous average's
    mesh harmonics 1-3 with sidebands ±1..6 (and orders 1..6), in the whole-record
    spectrum the fault lines of each member (its harmonics 1-3 and h f_m ± k f_fault,
    h = 1..3, k = 1..3), and the whole record's mean square ("overall").

    Returns
    -------
    doc, prediction, measured
        The ``vibration compare --json`` document, the prediction and the measured
        analysis (``average``, ``samples``, ``angles`` for the figure).
    """
    model = build_model(cfg)
    if model.teeth is None:
        raise ValueError("compare needs tooth geometry (gears: in the config)")
    z = int(model.teeth["ring"])
    rpm = float(np.mean(record.speed_rpm))
    if not rpm > 0:
        raise ValueError("the record's mean speed is not positive")
    if record.torque_nm is not None:
        tq = float(np.mean(record.torque_nm))
    elif torque is not None:
        tq = float(torque)
    else:
        raise ValueError("the record has no torque_nm column: give the torque")
    w_in = rpm * math.pi / 30
    sun_speed, sun_torque = input_to_sun(model, w_in, tq)
    # measured: the base angle from the measured speed
    per_input = order_base_speed(model, input_to_sun(model, 1.0, 0.0)[0])
    w_base = np.asarray(record.speed_rpm, dtype=float) * math.pi / 30 * per_input
    fs = record.sample_rate
    ang = np.concatenate([[0.0], np.cumsum(0.5 * (w_base[1:] + w_base[:-1]) / fs)])
    whole = int(ang[-1] / (2 * math.pi)) - 2
    if whole < 1:
        raise ValueError(
            f"the record holds {ang[-1] / (2 * math.pi):.2f} revolutions of the "
            f"{'carrier' if model.reaction_member == 'ring' else 'ring'}; give at least 3"
        )
    revs = min(whole, revolutions)
    spr = fs * 2 * math.pi / float(np.mean(w_base))
    points = default_points_per_revolution(z, spr)
    tr = OrderTracker(z, revolutions=revs, points_per_revolution=points)
    tr.push(record.acceleration[None, :], ang)
    revs = min(revs, tr.completed)
    m_avg = tr.average()[0]
    # predicted, at the record's rate, one sensor
    settings = settings_from_config(cfg, [sensor_deg] if sensor_deg is not None else None)
    settings = replace(
        settings,
        sample_rate=fs,
        angles=settings.angles[:1],
        directions=settings.directions[:1],
    )
    profile = None
    start = (sun_speed, sun_torque)  # the inputs of the warm-up
    if float(np.ptp(record.speed_rpm)) > STATIONARY_SPREAD * rpm:
        profile = _input_profile(model, record, tq)
        start = (float(profile[1][0]), float(profile[2][0]))
        pred_revs = revs
    else:
        # as many revolutions as the record holds, so that both spectra have one resolution
        pred_revs = max(revs, int(math.ceil(ang[-1] / (2 * math.pi))))
    pred = predict(model, *start, settings, pred_revs, progress, points, profile=profile)
    p_avg = pred.average[0]
    orders_m, amps_m = _orders(m_avg, z, full=True)
    orders_p, amps_p = _orders(p_avg, z, full=True)
    floor_line = 2.0 * float(np.median(amps_m[1 : 4 * z] ** 2 / 2.0))
    fam_m = sideband_families(orders_m, amps_m, z, model.n_planets, harmonics=3)
    fam_p = sideband_families(orders_p, amps_p, z, model.n_planets, harmonics=3)
    families = []
    for fm_, fp_ in zip(fam_m, fam_p):
        nlines = len(fm_["sidebands"])
        r = _energy_db(
            fm_["sideband_energy_m2_s4"], fp_["sideband_energy_m2_s4"], nlines * floor_line
        )
        families.append(
            {
                "family": f"mesh {fm_['harmonic']}" if fm_["harmonic"] else "low orders",
                "kind": "orders",
                "harmonic": fm_["harmonic"],
                "order": fm_["order"],
                "measured_energy_m2_s4": fm_["sideband_energy_m2_s4"],
                "predicted_energy_m2_s4": fp_["sideband_energy_m2_s4"],
                "measured_mesh_energy_m2_s4": fm_["mesh_energy_m2_s4"],
                "predicted_mesh_energy_m2_s4": fp_["mesh_energy_m2_s4"],
                "residual_db": r,
                "flagged": abs(r) > threshold_db,
            }
        )
    # the whole-record spectra and the fault lines of every member
    x_m = record.acceleration
    n_spec = min(x_m.size, pred.samples.shape[1])
    f_m, a_m = amplitude_spectrum(x_m[-n_spec:], fs)
    f_p, a_p = amplitude_spectrum(pred.samples[0][-n_spec:], fs)
    band = (f_m > 0) & (f_m < 0.4 * fs)
    floor_bin = 2.0 * float(np.median(a_m[band] ** 2 / 2.0)) if band.any() else 0.0
    mesh_hz = model.toothed_mesh_frequency(sun_speed)
    fhz = fault_frequencies(model, sun_speed)
    for member in ("sun", "planet", "ring"):
        lines = fault_lines(mesh_hz, fhz[member], top_hz=0.4 * fs)
        em = _fault_energy(f_m, a_m, lines)
        ep = _fault_energy(f_p, a_p, lines)
        r = _energy_db(em, ep, len(lines) * floor_bin * 3)
        families.append(
            {
                "family": f"{member} fault lines",
                "kind": "fault",
                "harmonic": None,
                "order": None,
                "fault_hz": fhz[member],
                "measured_energy_m2_s4": em,
                "predicted_energy_m2_s4": ep,
                "residual_db": r,
                "flagged": abs(r) > threshold_db,
            }
        )
    ind_m = indicators(x_m, m_avg, z)
    ind_p = indicators(pred.samples[0], p_avg, z)
    # the whole record: mean squares, the floor being the measured noise over the band
    e_m, e_p = ind_m["rms_m_s2"] ** 2, ind_p["rms_m_s2"] ** 2
    r = _energy_db(e_m, e_p, 0.0) if e_m > 0 and e_p > 0 else math.nan
    families.insert(
        0,
        {
            "family": "overall",
            "kind": "record",
            "harmonic": None,
            "order": None,
            "measured_energy_m2_s4": e_m,
            "predicted_energy_m2_s4": e_p,
            "residual_db": r,
            "flagged": bool(abs(r) > threshold_db) if math.isfinite(r) else False,
        },
    )
    top = min(4 * z, int(orders_m[-1]), int(orders_p[-1]))
    flagged = [f["family"] for f in families if f["flagged"]]
    doc: dict[str, Any] = {
        "config": name or cfg.name,
        "measured_file": record.source,
        "rpm": rpm,
        "torque_nm": tq,
        "speed_spread_rpm": float(np.ptp(record.speed_rpm)),
        "prediction_inputs": "mean" if profile is None else "record",
        "sample_rate_hz": fs,
        "revolutions": revs,
        "sensor_angle_deg": math.degrees(settings.angles[0]),
        "mesh_order": float(z),
        "mesh_hz": mesh_hz,
        "fault_frequencies_hz": fhz,
        "threshold_db": threshold_db,
        "noise_floor_m2_s4_per_order": floor_line,
        "flagged": bool(flagged),
        "summary": ("families departing from the prediction: " + ", ".join(flagged))
        if flagged
        else "no family departs from the prediction by more than the threshold",
        "measured": {
            "file": record.source,
            "indicators": ind_m,
            "peaks": spectrum_peaks(f_m, a_m, PEAKS),
        },
        "predicted": {"indicators": ind_p, "peaks": spectrum_peaks(f_p, a_p, PEAKS)},
        "orders": [
            {
                "order": k,
                "measured_m_s2": float(amps_m[k]),
                "predicted_m_s2": float(amps_p[k]),
            }
            for k in range(top + 1)
        ],
        "families": families,
    }
    measured = {"average": m_avg, "samples": x_m, "freq": f_m, "amp": a_m}
    return doc, pred, measured
