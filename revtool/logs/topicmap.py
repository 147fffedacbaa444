"""The topic map: which topics and channels of a bag hold the state and the motion.

Built from command-line flags or from a TOML file (``TopicMap.from_toml``)::

    # topics.toml
    state_topic = "/front_scan"      # LaserScan or PointCloud2 holding the state (auto when exactly one; alias scan_topic)
    odom_topic = "/odom"             # segment steps from odometry ...
    # cmd_vel_topic = "/cmd_vel"     # ... or from velocity commands
    channels = "0:726:6"             # beam indices "0,90,180", ranges "a:b:step", or "deg:-90,0,90"
    scale = 1000.0                   # multiply ranges (m) by this (1000 = the paper's mm)
    ros_distro = "humble"            # typestore for bags without embedded definitions

    bumper_topic = "/hazard_detection"  # collision labels from a bumper (auto: a HazardDetectionVector topic)
    collision_labels = "auto"        # "auto" (bumper, else stalls), "bumper", "stall" or "none"

    [segmentation]                   # optional; defaults shown
    still_speed = 0.01               # m/s: below this (and still_turn_rate) the robot is stationary
    still_turn_rate = 0.02           # rad/s
    max_step_s = 4.0                 # > 0: cut longer steps into pieces of at most this duration
    min_piece_s = 0.3                # a change of the kind of motion shorter than this is no new step
    min_motion = 0.0005              # drop steps that move less (m, rad) and count them

    [snap]                           # optional; default: actions = "auto"
    actions = "auto"                 # cluster the steps into an action set, find its reverse pairs
    # actions = "none"               # keep the measured actions (no discrete action set)
    # actions = [{name = "F", vec = [0.15, 0.0]}, {name = "B", vec = [-0.15, 0.0]}]   # snap to these
    # reverse = {F = "B", B = "F"}
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from revtool.core.errors import LogError, RevtoolError, StepTableError, UsageError
from revtool.core.steptable import ActionSet

SEGMENTATION_KEYS = ("still_speed", "still_turn_rate", "max_step_s", "min_piece_s", "min_motion")
SNAP_MODES = ("auto", "none")
COLLISION_LABELS = ("auto", "bumper", "stall", "none")
ROS_DISTROS = ("noetic", "foxy", "galactic", "humble", "iron", "jazzy", "kilted", "lyrical")
MIN_SCALE, MAX_SCALE = 1e-6, 1e6  # the state scale's range (sim_logger.scenario's sensors.scale too)
MIN_STEP_S = 0.01  # s: the shortest piece segmentation.max_step_s may ask for


@dataclass(frozen=True)
class TopicMap:
    """Which topics/channels to read (see the module docstring); every field optional.

    >>> tm = TopicMap(scan_topic="/front_scan", channels="0:720:90")
    >>> tm.merged(odom_topic="/odom").odom_topic, tm.scan_topic
    ('/odom', '/front_scan')
    """

    scan_topic: str | None = None
    odom_topic: str | None = None
    cmd_vel_topic: str | None = None
    channels: str | None = None
    scale: float | None = None
    snap_actions: ActionSet | str = "auto"  # an action set to snap to, "auto" (cluster) or "none"
    ros_distro: str = "humble"
    bumper_topic: str | None = None
    collision_labels: str = "auto"
    still_speed: float = 0.01
    still_turn_rate: float = 0.02
    max_step_s: float = 4.0
    min_piece_s: float = 0.3
    min_motion: float = 0.0005

    def __post_init__(self) -> None:
        if self.ros_distro not in ROS_DISTROS:
            raise UsageError(f"--ros-distro: unknown ROS distribution {self.ros_distro!r} (choose from {', '.join(ROS_DISTROS)})")
        if self.odom_topic and self.cmd_vel_topic:
            raise UsageError("give --odom-topic or --cmd-vel-topic, not both")
        if self.scale is not None:
            check_scale(self.scale, "--scale", UsageError)
        if isinstance(self.snap_actions, str) and self.snap_actions not in SNAP_MODES:
            raise UsageError(f"snap.actions must be {' or '.join(repr(m) for m in SNAP_MODES)} or a list of actions, got {self.snap_actions!r}")
        if self.collision_labels not in COLLISION_LABELS:
            raise UsageError(f"collision_labels must be one of {', '.join(COLLISION_LABELS)}, got {self.collision_labels!r}")
        for name in SEGMENTATION_KEYS:
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise UsageError(f"segmentation.{name} must be >= 0, got {v}")
        if 0 < self.max_step_s < MIN_STEP_S:
            raise UsageError(f"segmentation.max_step_s must be 0 (no splitting) or at least {MIN_STEP_S} s, got {self.max_step_s}")
        if isinstance(self.snap_actions, ActionSet) and not self.snap_actions.actions:
            raise UsageError("snap.actions: at least one action is needed to snap steps to")
        if self.channels is not None:
            parse_channels(self.channels, None)  # syntax check now, resolution per bag

    @property
    def segments(self) -> bool:
        """True when the map asks for steps segmented from odometry / cmd_vel."""
        return bool(self.odom_topic or self.cmd_vel_topic)

    def merged(self, **overrides: Any) -> TopicMap:
        """A copy with the non-None ``overrides`` applied (flags override a TOML file).

        A motion topic given as a flag replaces the file's other motion topic.
        """
        given = {k: v for k, v in overrides.items() if v is not None}
        if given.get("cmd_vel_topic") and "odom_topic" not in given:
            given["odom_topic"] = None
        if given.get("odom_topic") and "cmd_vel_topic" not in given:
            given["cmd_vel_topic"] = None
        return replace(self, **given)

    @classmethod
    def from_toml(cls, path: Path | str) -> TopicMap:
        """Read a topic map file (:func:`topic_map_schema`): unknown keys, wrong types and
        out-of-range values are errors naming the file, the table and the key — before any
        log is opened, so a setting is never blamed on a bag."""
        from revtool.core.schema import check

        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise LogError(f"{path}: topic map not found") from None
        except (OSError, UnicodeDecodeError) as err:
            raise LogError(f"{path}: cannot read topic map ({err})") from err
        except tomllib.TOMLDecodeError as err:
            raise LogError(f"{path}: invalid TOML ({err})") from err
        f = check(topic_map_schema(), data, str(path), LogError)
        kwargs: dict[str, Any] = {k: getattr(f, k) for k in ("scan_topic", "odom_topic", "cmd_vel_topic", "channels",
                                                              "scale", "ros_distro", "bumper_topic", "collision_labels")}
        if f.state_topic is not None:
            if f.scan_topic is not None and f.scan_topic != f.state_topic:
                raise LogError(f"{path}: state_topic = {f.state_topic!r} and scan_topic = {f.scan_topic!r}: give one "
                               "(scan_topic is another name for state_topic)")
            kwargs["scan_topic"] = f.state_topic
        if f.segmentation is not None:
            kwargs.update(f.segmentation.model_dump())
        try:
            if f.snap is not None and isinstance(f.snap.actions, str):
                if f.snap.reverse:
                    raise UsageError(f"[snap]: reverse pairs need a list of actions, not actions = {f.snap.actions!r}")
                kwargs["snap_actions"] = f.snap.actions
            elif f.snap is not None:
                kwargs["snap_actions"] = ActionSet.from_dict(f.snap.model_dump())
            return cls(**kwargs)
        except (UsageError, StepTableError) as err:
            raise LogError(f"{path}: {err}") from err


@functools.cache
def topic_map_schema() -> Any:
    """The topic-map file's tables (:mod:`revtool.core.schema`; built on first use, so that
    reading a log without a topic-map file imports no schema code)."""
    from typing import Annotated, Literal

    from pydantic import Field, field_validator

    from revtool.core.schema import NonNegative, Table

    class Segmentation(Table):
        still_speed: NonNegative = 0.01
        still_turn_rate: NonNegative = 0.02
        max_step_s: NonNegative = 4.0
        min_piece_s: NonNegative = 0.3
        min_motion: NonNegative = 0.0005

    class SnapAction(Table):
        name: Annotated[str, Field(min_length=1)]
        vec: Annotated[list[float], Field(min_length=2, max_length=2)]

    class Snap(Table):
        # A list of actions to snap to, or "auto" / "none" (kept as the string).
        actions: Annotated[list[SnapAction], Field(min_length=1)]
        reverse: dict[str, str] = {}  # noqa: RUF012 - pydantic copies defaults

        @field_validator("actions", mode="wrap")
        @classmethod
        def _mode(cls, value: Any, handler: Any) -> Any:
            if isinstance(value, str):
                if value not in SNAP_MODES:
                    raise ValueError(f"expected {' or '.join(repr(m) for m in SNAP_MODES)} or a list of actions")
                return value
            return handler(value)

    class TopicMapFile(Table):
        state_topic: str | None = None
        scan_topic: str | None = None  # the same key, by its older name
        odom_topic: str | None = None
        cmd_vel_topic: str | None = None
        channels: str | None = None
        scale: float | None = None
        ros_distro: str = "humble"
        bumper_topic: str | None = None
        collision_labels: Literal["auto", "bumper", "stall", "none"] = "auto"
        segmentation: Segmentation | None = None
        snap: Snap | None = None

    return TopicMapFile


def check_scale(value: Any, where: str, error: type[RevtoolError]) -> float:
    """The one check of a state scale (``--scale``, a topic map's ``scale``, a log's run-info
    ``state.scale``): a number in [MIN_SCALE, MAX_SCALE], so that no reading overflows."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not (MIN_SCALE <= float(value) <= MAX_SCALE):
        raise error(f"{where}: expected a number in [{MIN_SCALE:g}, {MAX_SCALE:g}] (readings in metres are multiplied "
                    f"by it), got {value!r}")
    return float(value)


def parse_channels(spec: str, n_beams: int | None, angle_min: float = 0.0, angle_increment: float = 1.0) -> tuple[np.ndarray, tuple[str, ...]]:
    """Resolve a channel spec to beam indices and channel names.

    ``"0,90,180"`` beam indices; ``"0:421:10"`` a range start:stop[:step] (stop excluded,
    empty start/stop = the scan's first/last beam); ``"deg:-90,0,90"`` angles in degrees,
    each mapped to the nearest beam. Anything outside the scan is an error, in every form
    (a range is not clipped). With ``n_beams=None`` only the syntax is checked.

    >>> idx, names = parse_channels("0:421:140", 421)
    >>> idx.tolist(), names
    ([0, 140, 280, 420], ('beam0', 'beam140', 'beam280', 'beam420'))
    """
    text = spec.strip()
    bad = UsageError(f"--channels: cannot parse {spec!r} (use '0,90,180', '0:421:10' or 'deg:-90,0,90')")
    try:
        if text.startswith("deg:"):
            degs = [float(x) for x in text[4:].split(",") if x.strip()]
            if not degs:
                raise bad
            if n_beams is None:
                return np.zeros(0, np.int64), ()
            idx = np.rint((np.radians(degs) - angle_min) / angle_increment).astype(np.int64)
            names = tuple(f"{d:g}deg" for d in degs)
        elif ":" in text:
            parts = [int(x) if x.strip() else None for x in text.split(":")]
            if len(parts) not in (2, 3) or any(p is not None and p < 0 for p in parts) or (len(parts) == 3 and parts[2] == 0):
                raise UsageError(f"--channels: {spec!r}: a range is start:stop[:step] with start, stop >= 0 and step >= 1")
            if n_beams is None:
                return np.zeros(0, np.int64), ()
            start, stop = parts[0] or 0, n_beams if parts[1] is None else parts[1]
            if stop > n_beams or start >= stop:
                # Not clipped like a Python slice: a range reaching past the scan is an error,
                # as a beam index or an angle outside the scan is.
                raise UsageError(f"--channels: {spec!r} selects beams {start}..{stop - 1}, outside 0..{n_beams - 1} "
                                 f"of this scan" if stop > n_beams else f"--channels: {spec!r} selects no beam of {n_beams}")
            idx = np.arange(start, stop, parts[2] if len(parts) == 3 and parts[2] is not None else 1)
            names = tuple(f"beam{i}" for i in idx)
        else:
            idx = np.array([int(x) for x in text.split(",") if x.strip()], np.int64)
            if len(idx) == 0:
                raise bad
            if n_beams is None:
                return np.zeros(0, np.int64), ()
            names = tuple(f"beam{i}" for i in idx)
    except ValueError:
        raise bad from None
    if n_beams is not None and (idx.min() < 0 or idx.max() >= n_beams):
        raise UsageError(f"--channels: {spec!r} selects beams outside 0..{n_beams - 1} of this scan")
    return idx, names


__all__ = ["COLLISION_LABELS", "MAX_SCALE", "MIN_SCALE", "ROS_DISTROS", "SEGMENTATION_KEYS", "SNAP_MODES", "TopicMap", "check_scale", "parse_channels", "topic_map_schema"]
