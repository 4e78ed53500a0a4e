"""The node's parameters: names, defaults, ranges, descriptions and checks (no rclpy).

:data:`PARAMETERS` is the single table from which the node declares its parameters
and docs/node.md lists them. :func:`check` holds the rules that a range cannot
express (choices, warn below error); it returns the reason of a refusal or "".
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from planetary_twin.bag.input_decoder import (
    FLOAT64,
    LIVE_TYPES,
    SPEED_UNITS,
    TORQUE_UNITS,
    InputDecoder,
    InputFormat,
    InputFormatError,
)
from planetary_twin.dynamics.options import (
    MIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD,
    MIN_LOW_SPEED_STEPS_PER_MESH_PERIOD,
)
from planetary_twin.twin.inputs import DEFAULT_LIMITS
from planetary_twin.twin.messages import OUTPUT_TOPICS
from planetary_twin.twin.pipeline import (
    TWIN_EXCITED_STEPS_PER_MESH_PERIOD,
    TWIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD,
    TWIN_LOW_SPEED_STEPS_PER_MESH_PERIOD,
)

GEOMETRIES = ("constant", "varying")
COMPRESSIONS = ("none", "zstd", "lz4")
MEASURED_TYPES = ("none", "imu", "block")
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Param:
    """One parameter.

    Attributes
    ----------
    name : str
        Parameter name.
    default : bool, int, float or str
        Default value; its Python type is the parameter type.
    description : str
        What it means, with its unit.
    low, high : float or int, optional
        Inclusive range (FloatingPointRange / IntegerRange).
    read_only : bool
        True when the value can only be set at start-up.
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False


PARAMETERS = (
    Param(
        "config_file",
        "",
        "Gearbox YAML config; empty = the bundled default config",
        read_only=True,
    ),
    Param("geometry", "varying", "Mesh geometry hypothesis: constant | varying", read_only=True),
    Param(
        "excited_steps_per_mesh_period",
        TWIN_EXCITED_STEPS_PER_MESH_PERIOD,
        "Time steps per mesh period where the mesh excites the highest modes (middle "
        "speeds); 96 = the studies' accuracy (DLR within 1 %) at three times the cost",
        24.0,
        192.0,
        read_only=True,
    ),
    Param(
        "fox_goodwin_steps_per_mode_period",
        TWIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD,
        "Fox-Goodwin (Newmark beta = 1/12) steps per period of the highest mode, used where "
        "they are fewer than excited_steps_per_mesh_period gives (high speeds: from about 2370 "
        "rpm on the default gearbox); 0 = off (generalized-alpha everywhere), else at least 3.5 "
        "(stability)",
        0.0,
        64.0,
        read_only=True,
    ),
    Param(
        "low_speed_steps_per_mesh_period",
        TWIN_LOW_SPEED_STEPS_PER_MESH_PERIOD,
        "Least time steps per mesh period where the mesh harmonics are far below the highest "
        "modes (f_max / f_mesh >= 48: below about 350 rpm on the default gearbox), rising to "
        "24 at f_max / f_mesh = 36; 0 = 24 everywhere (the studies' steps), else at least 4",
        0.0,
        24.0,
        read_only=True,
    ),
    Param(
        "input_speed_topic",
        "input_speed",
        "Speed of the input member (sun, or carrier for input_member: carrier); "
        "type input_speed_type (std_msgs/Float64 [rad/s] by default)",
        read_only=True,
    ),
    Param(
        "input_torque_topic",
        "input_torque",
        "Torque on the input member (sun, or carrier for input_member: carrier); "
        "type input_torque_type (std_msgs/Float64 [N·m] by default)",
        read_only=True,
    ),
    *(
        param
        for channel, example, si in (
            ("speed", "velocity[0] or twist.angular.z", "rad/s"),
            ("torque", "effort[0] or wrench.torque.z", "N.m"),
        )
        for param in (
            Param(
                f"input_{channel}_type",
                FLOAT64,
                f"Message type of input_{channel}_topic: {', '.join(LIVE_TYPES)}",
                read_only=True,
            ),
            Param(
                f"input_{channel}_field",
                "",
                f"Field path of the {channel} in its message (e.g. {example}); empty = "
                f"data of a std_msgs number; with input_{channel}_joint the array alone",
                read_only=True,
            ),
            Param(
                f"input_{channel}_joint",
                "",
                f"JointState: the joint (name) whose input_{channel}_field entry is the "
                f"{channel}; empty = index in the field path",
                read_only=True,
            ),
            Param(
                f"input_{channel}_unit",
                si,
                f"Unit of the {channel} values: "
                + ", ".join(SPEED_UNITS if channel == "speed" else TORQUE_UNITS)
                + ("" if channel == "speed" else " (N.m = newton metres)"),
                read_only=True,
            ),
        )
    ),
    Param(
        "use_receive_time",
        False,
        "Stamp input samples with their receive time even when their messages carry a "
        "header stamp (false: the header stamp is the sample time, as in the replay)",
        read_only=True,
    ),
    *(
        Param(
            f"input_{channel}_rate_hz",
            0.0,
            f"Rate the {channel} input is published at [Hz]; 0 = unknown. Samples missing "
            "against it are counted as lost in the inputs diagnostic",
            0.0,
            1.0e5,
        )
        for channel in ("speed", "torque")
    ),
    Param(
        "input_loss_warn",
        0.01,
        "Share of an input's samples provably lost in a diagnostics period (sequence "
        "gaps, samples missing against input_*_rate_hz) above which inputs is WARN [-]",
        0.0,
        1.0,
    ),
    Param(
        "mesh_forces_topic",
        OUTPUT_TOPICS["mesh_forces"].topic,
        "Instantaneous mesh deflections, rates and forces (sensor_msgs/JointState)",
        read_only=True,
    ),
    Param(
        "mesh_forces_max_topic",
        OUTPUT_TOPICS["mesh_forces_max"].topic,
        "Window max/min dynamic load ratio and max force (sensor_msgs/JointState)",
        read_only=True,
    ),
    Param(
        "load_sharing_topic",
        OUTPUT_TOPICS["load_sharing"].topic,
        "Window planet load shares and Kgamma (sensor_msgs/JointState)",
        read_only=True,
    ),
    Param(
        "diagnostics_topic",
        OUTPUT_TOPICS["diagnostics"].topic,
        "diagnostic_msgs/DiagnosticArray output",
        read_only=True,
    ),
    Param(
        "hardware_id",
        "",
        "hardware_id of the diagnostic statuses; empty = the gearbox config's name",
        read_only=True,
    ),
    Param(
        "diagnostics_period_s",
        1.0,
        "Period of the /diagnostics reports on the node clock, independent of the "
        "statistics window [s]",
        0.01,
        60.0,
    ),
    Param("output_rate_hz", 100.0, "Rate of mesh_forces, on the node clock [Hz]", 1.0, 1000.0),
    Param(
        "statistics_window_s",
        1.0,
        "Length of the statistics windows (max, load sharing, diagnostics) [s]",
        0.01,
        3600.0,
    ),
    Param(
        "max_compute_fraction",
        0.8,
        "Share of the wall time between two output ticks (at least one output period, "
        "at most 0.5 s) the model may compute per tick [-]",
        0.05,
        1.0,
    ),
    Param(
        "skip_ahead",
        True,
        "When the model cannot keep up, skip ahead to the latest input and count the "
        "skipped model time as lag; false: simulate everything even if the twin falls "
        "behind the clock (deterministic, for tests)",
    ),
    Param(
        "max_speed_rad_s",
        DEFAULT_LIMITS[0],
        "Largest accepted input speed [rad/s]; at this default, 1.5 x the config's rated "
        "input speed when it has one",
        0.0,
        1.0e5,
    ),
    Param(
        "max_torque_nm",
        DEFAULT_LIMITS[1],
        "Largest accepted input torque [N·m]; at this default, 2 x the config's rated "
        "input torque when it has one",
        0.0,
        1.0e7,
    ),
    Param(
        "staleness_timeout_s",
        0.5,
        "An input silent for longer than this is STALE in diagnostics [s]",
        0.001,
        3600.0,
    ),
    Param("kgamma_warn", 1.15, "Kgamma at or above which load sharing is WARN [-]", 1.0, 100.0),
    Param("kgamma_error", 1.3, "Kgamma at or above which load sharing is ERROR [-]", 1.0, 100.0),
    Param(
        "max_dlr_warn",
        1.5,
        "Max dynamic load ratio at or above which dynamic load is WARN [-]",
        0.0,
        1000.0,
    ),
    Param(
        "max_dlr_error",
        2.0,
        "Max dynamic load ratio at or above which dynamic load is ERROR [-]",
        0.0,
        1000.0,
    ),
    Param(
        "min_alarm_torque_nm",
        1.0,
        "Below this mean input torque load sharing and dynamic load are not graded [N·m]",
        0.0,
        1.0e7,
    ),
    Param(
        "recording_path",
        "",
        "MCAP file (path ending in .mcap) or rosbag2 bag directory (any other path, must "
        "not exist) to record inputs and outputs to; empty = no recording",
        read_only=True,
    ),
    Param(
        "recording_split_size_mb",
        0.0,
        "Start a new MCAP file beyond this size [MB] (bag directory only); 0 = never",
        0.0,
        1.0e6,
        True,
    ),
    Param(
        "recording_split_duration_s",
        0.0,
        "Start a new MCAP file after this duration [s] (bag directory only); 0 = never",
        0.0,
        1.0e6,
        True,
    ),
    Param(
        "recording_compression",
        "none",
        "MCAP chunk compression: none | zstd | lz4",
        read_only=True,
    ),
    Param(
        "life_enabled",
        True,
        "Accumulate tooth stresses, fatigue damage and remaining life per gear and mode "
        "(the life topic and diagnostic; docs/fatigue.md)",
        read_only=True,
    ),
    Param(
        "life_topic",
        OUTPUT_TOPICS["life"].topic,
        "Accumulated damage, damage rate and remaining life per gear and mode "
        "(sensor_msgs/JointState)",
        read_only=True,
    ),
    Param(
        "life_state_file",
        "",
        "JSON file keeping the accumulated damage across restarts (written atomically "
        "each window, reloaded at start, refused for another gearbox config); empty = none",
        read_only=True,
    ),
    Param("design_life_h", 20000.0, "Design life of the gears [h]", 1.0, 1.0e7),
    Param(
        "life_warn",
        1.0,
        "Design life consumed per hour of operation (worst gear and mode) at or above "
        "which life is WARN [-]",
        0.0,
        1.0e6,
    ),
    Param(
        "life_error",
        3.0,
        "Design life consumed per hour of operation at or above which life is ERROR [-]",
        0.0,
        1.0e6,
    ),
    # the live calibration of the planet position errors (docs/calibration.md)
    Param(
        "planet_loads_topic",
        "",
        "Measured planet loads, sensor_msgs/JointState with one effort per planet (names "
        "planet_1..N or empty); empty = no calibration",
        read_only=True,
    ),
    Param(
        "calibration_topic",
        OUTPUT_TOPICS["calibration"].topic,
        "Running estimate of the planet errors, its sigma and the adopted errors "
        "(sensor_msgs/JointState [m]); <topic>/adopted records each adoption",
        read_only=True,
    ),
    Param(
        "calibration_state_file",
        "",
        "JSON file keeping the adopted planet errors across restarts (written atomically "
        "at each adoption, reloaded at start); empty = none",
        read_only=True,
    ),
    Param(
        "calibration_noise_share",
        0.0,
        "Noise of one measured share; 0 = pooled from the spread within the torque bins",
        0.0,
        0.5,
        read_only=True,
    ),
    Param(
        "calibration_torque_bin_nm",
        25.0,
        "Width of the sun-torque bins the load samples are averaged in [N·m]",
        0.1,
        1.0e5,
        read_only=True,
    ),
    Param(
        "calibration_period_s",
        10.0,
        "Shortest time between two fits of the running estimate [s] (at window closes)",
        0.0,
        1.0e5,
        read_only=True,
    ),
    Param(
        "calibration_max_sigma_um",
        50.0,
        "A combination of the errors resolved worse than this is not determined [um]",
        0.001,
        1.0e4,
        read_only=True,
    ),
    Param(
        "calibration_residual_warn",
        0.02,
        "RMS residual of the measured shares against the twin over a window at or above "
        "which calibration is WARN [-]",
        0.0,
        1.0,
        read_only=True,
    ),
    Param(
        "calibration_residual_error",
        0.05,
        "RMS residual at or above which calibration is ERROR [-]",
        0.0,
        1.0,
        read_only=True,
    ),
    Param(
        "vibration_enabled",
        False,
        "Predict the accelerometer signal at the config's vibration sensors and publish it "
        "in blocks, its order spectrum and indicators per window (docs/vibration.md); with "
        "vibration_measured_type, compare a measured accelerometer",
        read_only=True,
    ),
    Param(
        "vibration_topic_prefix",
        "vibration",
        "Prefix of the vibration topics: <prefix>/signal, /orders, /indicators, "
        "/measured/orders, /measured/indicators, /residual",
        read_only=True,
    ),
    Param(
        "vibration_revolutions",
        8,
        "Whole order-base revolutions (carrier for a fixed ring) in the synchronous average",
        1,
        1000,
        read_only=True,
    ),
    Param(
        "vibration_block_s",
        0.25,
        "Length of the vibration/signal blocks on the node clock (the sensor model and "
        "the order tracking run once per block) [s]",
        0.01,
        10.0,
        read_only=True,
    ),
    Param(
        "vibration_measured_type",
        "none",
        "Measured accelerometer input: none | imu (sensor_msgs/Imu, one sample per message) "
        "| block (std_msgs/Float64MultiArray sample blocks, the vibration/signal layout)",
        read_only=True,
    ),
    Param(
        "vibration_measured_topic",
        "accelerometer",
        "Topic of the measured accelerometer (remap it here)",
        read_only=True,
    ),
    Param(
        "vibration_measured_axis",
        "x",
        "Axis of the Imu's linear_acceleration that is the measured signal: x | y | z",
        read_only=True,
    ),
    Param(
        "vibration_measured_sensor",
        0,
        "Index of the predicted sensor (config vibration.sensors) the measured "
        "accelerometer stands for",
        0,
        63,
        read_only=True,
    ),
    Param(
        "vibration_sideband_warn_db",
        6.0,
        "Excess of the measured sideband energy around the first three mesh harmonics over "
        "the predicted one at or above which vibration is WARN [dB]",
        0.0,
        100.0,
    ),
    Param(
        "vibration_sideband_error_db",
        12.0,
        "Excess of the measured over the predicted sideband energy at or above which "
        "vibration is ERROR [dB]",
        0.0,
        100.0,
    ),
    Param(
        "vibration_noise_floor_m_s2",
        0.01,
        "Noise floor per order line added to the measured and predicted energies before "
        "their ratio [m/s^2]",
        1e-9,
        1e3,
    ),
)

BY_NAME = {p.name: p for p in PARAMETERS}


def check(values: Mapping[str, Any]) -> str:
    """Return why a complete set of parameter values is invalid, or "" if it is valid.

    Parameters
    ----------
    values : mapping
        Parameter name -> value, all parameters of :data:`PARAMETERS`.
    """
    fg = values["fox_goodwin_steps_per_mode_period"]
    if 0 < fg < MIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD:
        return (
            f"fox_goodwin_steps_per_mode_period must be 0 (off) or at least "
            f"{MIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD:g} (stability), not {fg:g}"
        )
    low = values["low_speed_steps_per_mesh_period"]
    if 0 < low < MIN_LOW_SPEED_STEPS_PER_MESH_PERIOD:
        return (
            f"low_speed_steps_per_mesh_period must be 0 (off) or at least "
            f"{MIN_LOW_SPEED_STEPS_PER_MESH_PERIOD:g}, not {low:g}"
        )
    if values["geometry"] not in GEOMETRIES:
        return f"geometry must be one of {', '.join(GEOMETRIES)}, not {values['geometry']!r}"
    if values["vibration_measured_type"] not in MEASURED_TYPES:
        return (
            f"vibration_measured_type must be one of {', '.join(MEASURED_TYPES)}, "
            f"not {values['vibration_measured_type']!r}"
        )
    if values["vibration_measured_axis"] not in AXES:
        return (
            f"vibration_measured_axis must be one of {', '.join(AXES)}, "
            f"not {values['vibration_measured_axis']!r}"
        )
    if values["recording_compression"] not in COMPRESSIONS:
        return (
            f"recording_compression must be one of {', '.join(COMPRESSIONS)}, "
            f"not {values['recording_compression']!r}"
        )
    for low, high in (
        ("kgamma_warn", "kgamma_error"),
        ("max_dlr_warn", "max_dlr_error"),
        ("life_warn", "life_error"),
        ("calibration_residual_warn", "calibration_residual_error"),
        ("vibration_sideband_warn_db", "vibration_sideband_error_db"),
    ):
        if values[low] > values[high]:
            return f"{low} ({values[low]:g}) must not exceed {high} ({values[high]:g})"
    for key in (
        "input_speed_topic",
        "input_torque_topic",
        "mesh_forces_topic",
        "mesh_forces_max_topic",
        "load_sharing_topic",
        "diagnostics_topic",
        "life_topic",
        "calibration_topic",
        "vibration_topic_prefix",
        "vibration_measured_topic",
    ):
        if not values[key]:
            return f"{key} must not be empty"
    if (
        values["input_speed_topic"] == values["input_torque_topic"]
        and values["input_speed_type"] != values["input_torque_type"]
    ):
        return (
            "input_speed_type and input_torque_type must be the same when both inputs "
            f"come from one topic ({values['input_speed_topic']})"
        )
    for channel in ("speed", "torque"):
        fmt = input_format(values, channel)
        if fmt.msgtype not in LIVE_TYPES:
            return (
                f"input_{channel}_type must be one of {', '.join(LIVE_TYPES)}, not {fmt.msgtype!r}"
            )
        try:
            InputDecoder(channel, fmt, prefix="input_")
        except InputFormatError as exc:
            return str(exc)
    return ""


def input_format(values: Mapping[str, Any], channel: str) -> InputFormat:
    """The input format of ``channel`` ("speed", "torque") from the parameter values."""
    return InputFormat(
        values[f"input_{channel}_type"],
        values[f"input_{channel}_field"] or None,
        values[f"input_{channel}_joint"] or None,
        values[f"input_{channel}_unit"],
    )
