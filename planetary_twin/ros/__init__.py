"""ROS 2 layer of the twin: node, message encoding and MCAP recording.

The model (planetary_twin.*) never imports this package.
"""
