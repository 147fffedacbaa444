"""The reading layer: the only place revtool opens logs (rosbags ``AnyReader``).

``read_steps(paths, topic_map)`` turns revtool MCAP logs, ROS 2 bags (.db3/.mcap) and
ROS 1 bags into one :class:`revtool.core.steptable.StepTable`. A robot log's automatic
action set and reverse pairs are derived after reading, by :mod:`revtool.pairs.auto_actions`;
what is in a log, ``revtool inspect``, is :func:`revtool.app.inspect.inspect_log`. See docs/logs.md.
"""

from revtool.logs.reader import detect_format, open_log
from revtool.logs.steps import read_steps
from revtool.logs.topicmap import ROS_DISTROS, TopicMap, parse_channels

__all__ = ["ROS_DISTROS", "TopicMap", "detect_format", "open_log", "parse_channels", "read_steps"]
