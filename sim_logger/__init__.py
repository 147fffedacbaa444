"""sim_logger: a 2D-physics robot simulator and its ROS 2 MCAP logger.

Independent of revtool (it never imports it): a researcher can drive the simulator or
write logs without the analysis package.
"""

__all__: list[str] = []
