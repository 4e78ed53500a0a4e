"""ROS 2 layer of the twin: node, message encoding, MCAP recording, bag player, demo.

Only :mod:`~planetary_twin.ros.node`, :mod:`~planetary_twin.ros.player` and
:mod:`~planetary_twin.ros.demo` import rclpy at module level. The message encoding
(``messages``, ``cdr``), the recording (``recorder``, ``recording``, ``recovery``) and
``demo_report`` import without it (only ``cdr.serialize`` and
``McapRecorder.write_message``, which take rclpy messages, import it when called).
The model (planetary_twin.*) never imports this package.
"""
