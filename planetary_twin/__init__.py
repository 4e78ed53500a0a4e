"""Physics-based digital twin of a planetary gearbox (Gu & Velex 2012) with a ROS 2 node."""

__version__ = "0.1.0"
