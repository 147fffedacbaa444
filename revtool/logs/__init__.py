"""The reading layer: the only place revtool opens logs (rosbags ``AnyReader``).

``read_steps(paths, topic_map)`` turns revtool MCAP logs, ROS 2 bags (.db3/.mcap) and
ROS 1 bags into one :class:`revtool.core.steptable.StepTable`; ``inspect_log(path)`` says what
is in a log. See docs/logs.md.
"""

from revtool.logs.inspect import inspect_log
from revtool.logs.reader import detect_format, open_log
from revtool.logs.steps import read_steps
from revtool.logs.topicmap import ROS_DISTROS, TopicMap, parse_channels

__all__ = ["ROS_DISTROS", "TopicMap", "detect_format", "inspect_log", "open_log", "parse_channels", "read_steps"]
