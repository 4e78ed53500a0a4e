# Parameters of the planetary_twin node (ros2 run planetary_twin node --ros-args
#   --params-file config/node_params.yaml). Every parameter with its default;
# see docs/node.md. Doubles are written with a decimal point: a double parameter
# given an integer is refused. Keyed /** so that it applies to every node that
# reads it, whatever its namespace and name (a fleet: /gb0/planetary_twin, ...).
/**:
  ros__parameters:
    # Gearbox YAML config; empty = the bundled default config
    config_file: ""
    # Mesh geometry hypothesis: constant | varying
    geometry: "varying"
    # Time steps per mesh period where the mesh excites the highest modes (middle speeds); 96 = the studies' accuracy (DLR within 1 %) at three times the cost
    excited_steps_per_mesh_period: 32.0
    # Fox-Goodwin (Newmark beta = 1/12) steps per period of the highest mode, used where they are fewer than excited_steps_per_mesh_period gives (high speeds: from about 2370 rpm on the default gearbox); 0 = off (generalized-alpha everywhere), else at least 3.5 (stability)
    fox_goodwin_steps_per_mode_period: 4.5
    # Least time steps per mesh period where the mesh harmonics are far below the highest modes (f_max / f_mesh >= 48: below about 350 rpm on the default gearbox), rising to 24 at f_max / f_mesh = 36; 0 = 24 everywhere (the studies' steps), else at least 4
    low_speed_steps_per_mesh_period: 16.0
    # Speed of the input member (sun, or carrier for input_member: carrier); type input_speed_type (std_msgs/Float64 [rad/s] by default)
    input_speed_topic: "input_speed"
    # Torque on the input member (sun, or carrier for input_member: carrier); type input_torque_type (std_msgs/Float64 [N·m] by default)
    input_torque_topic: "input_torque"
    # Message type of input_speed_topic: std_msgs/msg/Float64, std_msgs/msg/Float32, sensor_msgs/msg/JointState, geometry_msgs/msg/TwistStamped, geometry_msgs/msg/WrenchStamped, geometry_msgs/msg/Twist, geometry_msgs/msg/Wrench
    input_speed_type: "std_msgs/msg/Float64"
    # Field path of the speed in its message (e.g. velocity[0] or twist.angular.z); empty = data of a std_msgs number; with input_speed_joint the array alone
    input_speed_field: ""
    # JointState: the joint (name) whose input_speed_field entry is the speed; empty = index in the field path
    input_speed_joint: ""
    # Unit of the speed values: rad/s, rpm, hz
    input_speed_unit: "rad/s"
    # Message type of input_torque_topic: std_msgs/msg/Float64, std_msgs/msg/Float32, sensor_msgs/msg/JointState, geometry_msgs/msg/TwistStamped, geometry_msgs/msg/WrenchStamped, geometry_msgs/msg/Twist, geometry_msgs/msg/Wrench
    input_torque_type: "std_msgs/msg/Float64"
    # Field path of the torque in its message (e.g. effort[0] or wrench.torque.z); empty = data of a std_msgs number; with input_torque_joint the array alone
    input_torque_field: ""
    # JointState: the joint (name) whose input_torque_field entry is the torque; empty = index in the field path
    input_torque_joint: ""
    # Unit of the torque values: N.m, kN.m (N.m = newton metres)
    input_torque_unit: "N.m"
    # Stamp input samples with their receive time even when their messages carry a header stamp (false: the header stamp is the sample time, as in the replay)
    use_receive_time: false
    # Rate the speed input is published at [Hz]; 0 = unknown. Samples missing against it are counted as lost in the inputs diagnostic
    input_speed_rate_hz: 0.0
    # Rate the torque input is published at [Hz]; 0 = unknown. Samples missing against it are counted as lost in the inputs diagnostic
    input_torque_rate_hz: 0.0
    # Share of an input's samples provably lost in a diagnostics period (sequence gaps, samples missing against input_*_rate_hz) above which inputs is WARN [-]
    input_loss_warn: 0.01
    # Instantaneous mesh deflections, rates and forces (sensor_msgs/JointState)
    mesh_forces_topic: "mesh_forces"
    # Window max/min dynamic load ratio and max force (sensor_msgs/JointState)
    mesh_forces_max_topic: "mesh_forces/max"
    # Window planet load shares and Kgamma (sensor_msgs/JointState)
    load_sharing_topic: "load_sharing"
    # diagnostic_msgs/DiagnosticArray output
    diagnostics_topic: "/diagnostics"
    # hardware_id of the diagnostic statuses; empty = the gearbox config's name
    hardware_id: ""
    # Period of the /diagnostics reports on the node clock, independent of the statistics window [s]
    diagnostics_period_s: 1.0
    # Rate of mesh_forces, on the node clock [Hz]
    output_rate_hz: 100.0
    # Length of the statistics windows (max, load sharing, diagnostics) [s]
    statistics_window_s: 1.0
    # Share of the wall time between two output ticks (at least one output period, at most 0.5 s) the model may compute per tick [-]
    max_compute_fraction: 0.8
    # When the model cannot keep up, skip ahead to the latest input and count the skipped model time as lag; false: simulate everything even if the twin falls behind the clock (deterministic, for tests)
    skip_ahead: true
    # Largest accepted input speed [rad/s]; at this default, 1.5 x the config's rated input speed when it has one
    max_speed_rad_s: 3000.0
    # Largest accepted input torque [N·m]; at this default, 2 x the config's rated input torque when it has one
    max_torque_nm: 5000.0
    # An input silent for longer than this is STALE in diagnostics [s]
    staleness_timeout_s: 0.5
    # Kgamma at or above which load sharing is WARN [-]
    kgamma_warn: 1.15
    # Kgamma at or above which load sharing is ERROR [-]
    kgamma_error: 1.3
    # Max dynamic load ratio at or above which dynamic load is WARN [-]
    max_dlr_warn: 1.5
    # Max dynamic load ratio at or above which dynamic load is ERROR [-]
    max_dlr_error: 2.0
    # Below this mean input torque load sharing and dynamic load are not graded [N·m]
    min_alarm_torque_nm: 1.0
    # MCAP file (path ending in .mcap) or rosbag2 bag directory (any other path, must not exist) to record inputs and outputs to; empty = no recording
    recording_path: ""
    # Start a new MCAP file beyond this size [MB] (bag directory only); 0 = never
    recording_split_size_mb: 0.0
    # Start a new MCAP file after this duration [s] (bag directory only); 0 = never
    recording_split_duration_s: 0.0
    # MCAP chunk compression: none | zstd | lz4
    recording_compression: "none"
    # Accumulate tooth stresses, fatigue damage and remaining life per gear and mode (the life topic and diagnostic; docs/fatigue.md)
    life_enabled: true
    # Accumulated damage, damage rate and remaining life per gear and mode (sensor_msgs/JointState)
    life_topic: "life"
    # JSON file keeping the accumulated damage across restarts (written atomically each window, reloaded at start, refused for another gearbox config); empty = none
    life_state_file: ""
    # Design life of the gears [h]
    design_life_h: 20000.0
    # Design life consumed per hour of operation (worst gear and mode) at or above which life is WARN [-]
    life_warn: 1.0
    # Design life consumed per hour of operation at or above which life is ERROR [-]
    life_error: 3.0
    # Measured planet loads, sensor_msgs/JointState with one effort per planet (names planet_1..N or empty); empty = no calibration
    planet_loads_topic: ""
    # Running estimate of the planet errors, its sigma and the adopted errors (sensor_msgs/JointState [m]); <topic>/adopted records each adoption
    calibration_topic: "calibration"
    # JSON file keeping the adopted planet errors across restarts (written atomically at each adoption, reloaded at start); empty = none
    calibration_state_file: ""
    # Noise of one measured share; 0 = pooled from the spread within the torque bins
    calibration_noise_share: 0.0
    # Width of the sun-torque bins the load samples are averaged in [N·m]
    calibration_torque_bin_nm: 25.0
    # Shortest time between two fits of the running estimate [s] (at window closes)
    calibration_period_s: 10.0
    # A combination of the errors resolved worse than this is not determined [um]
    calibration_max_sigma_um: 50.0
    # RMS residual of the measured shares against the twin over a window at or above which calibration is WARN [-]
    calibration_residual_warn: 0.02
    # RMS residual at or above which calibration is ERROR [-]
    calibration_residual_error: 0.05
    # Predict the accelerometer signal at the config's vibration sensors and publish it in blocks, its order spectrum and indicators per window (docs/vibration.md); with vibration_measured_type, compare a measured accelerometer
    vibration_enabled: false
    # Prefix of the vibration topics: <prefix>/signal, /orders, /indicators, /measured/orders, /measured/indicators, /residual
    vibration_topic_prefix: "vibration"
    # Whole order-base revolutions (carrier for a fixed ring) in the synchronous average
    vibration_revolutions: 8
    # Length of the vibration/signal blocks on the node clock (the sensor model and the order tracking run once per block) [s]
    vibration_block_s: 0.25
    # Measured accelerometer input: none | imu (sensor_msgs/Imu, one sample per message) | block (std_msgs/Float64MultiArray sample blocks, the vibration/signal layout)
    vibration_measured_type: "none"
    # Topic of the measured accelerometer (remap it here)
    vibration_measured_topic: "accelerometer"
    # Axis of the Imu's linear_acceleration that is the measured signal: x | y | z
    vibration_measured_axis: "x"
    # Index of the predicted sensor (config vibration.sensors) the measured accelerometer stands for
    vibration_measured_sensor: 0
    # Excess of the measured sideband energy around the first three mesh harmonics over the predicted one at or above which vibration is WARN [dB]
    vibration_sideband_warn_db: 6.0
    # Excess of the measured over the predicted sideband energy at or above which vibration is ERROR [dB]
    vibration_sideband_error_db: 12.0
    # Noise floor per order line added to the measured and predicted energies before their ratio [m/s^2]
    vibration_noise_floor_m_s2: 0.01
