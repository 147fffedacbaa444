"""The topic map: which topics and channels of a bag hold the state and the motion.

Built from command-line flags or from a TOML file (``TopicMap.from_toml``)::

    # topics.toml
    scan_topic = "/front_scan"       # LaserScan holding the state (auto when exactly one)
    odom_topic = "/odom"             # segment steps from odometry ...
    # cmd_vel_topic = "/cmd_vel"     # ... or from velocity commands
    channels = "0:726:6"             # beam indices "0,90,180", ranges "a:b:step", or "deg:-90,0,90"
    scale = 1000.0                   # multiply ranges (m) by this (1000 = the paper's mm)
    ros_distro = "humble"            # typestore for bags without embedded definitions

    [segmentation]                   # optional; defaults shown
    still_speed = 0.01               # m/s: below this (and still_turn_rate) the robot is stationary
    still_turn_rate = 0.02           # rad/s
    max_step_s = 0.0                 # > 0: split long motions into pieces of at most this duration
    min_motion = 0.0005              # drop steps that move less (m, rad) and count them

    [snap]                           # optional: snap segmented steps to a discrete action set
    actions = [{name = "F", vec = [0.15, 0.0]}, {name = "B", vec = [-0.15, 0.0]}]
    reverse = {F = "B", B = "F"}
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from revtool.errors import LogError, StepTableError, UsageError
from revtool.steptable import ActionSet

ROS_DISTROS = ("noetic", "foxy", "galactic", "humble", "iron", "jazzy", "kilted", "lyrical")


@dataclass(frozen=True)
class TopicMap:
    """Which topics/channels to read (see the module docstring); every field optional."""

    scan_topic: str | None = None
    odom_topic: str | None = None
    cmd_vel_topic: str | None = None
    channels: str | None = None
    scale: float | None = None
    snap_actions: ActionSet | None = None
    ros_distro: str = "humble"
    still_speed: float = 0.01
    still_turn_rate: float = 0.02
    max_step_s: float = 0.0
    min_motion: float = 0.0005

    def __post_init__(self) -> None:
        if self.ros_distro not in ROS_DISTROS:
            raise UsageError(f"--ros-distro: unknown ROS distribution {self.ros_distro!r} (choose from {', '.join(ROS_DISTROS)})")
        if self.odom_topic and self.cmd_vel_topic:
            raise UsageError("give --odom-topic or --cmd-vel-topic, not both")
        if self.scale is not None and not (math.isfinite(self.scale) and self.scale > 0):
            raise UsageError(f"scale must be a positive number, got {self.scale}")
        for name in ("still_speed", "still_turn_rate", "max_step_s", "min_motion"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise UsageError(f"segmentation.{name} must be >= 0, got {v}")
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
        """Read a topic map file; unknown keys and wrong types are errors naming the key."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise LogError(f"{path}: topic map not found") from None
        except (OSError, UnicodeDecodeError) as err:
            raise LogError(f"{path}: cannot read topic map ({err})") from err
        except tomllib.TOMLDecodeError as err:
            raise LogError(f"{path}: invalid TOML ({err})") from err
        known = {f.name for f in fields(cls)} - {"snap_actions", "still_speed", "still_turn_rate", "max_step_s", "min_motion"}
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key == "segmentation":
                if not isinstance(value, dict):
                    raise LogError(f"{path}: [segmentation] must be a table")
                for k, v in value.items():
                    if k not in ("still_speed", "still_turn_rate", "max_step_s", "min_motion"):
                        raise LogError(f"{path}: unknown key segmentation.{k}")
                    if not isinstance(v, int | float) or isinstance(v, bool):
                        raise LogError(f"{path}: segmentation.{k} must be a number, got {v!r}")
                    kwargs[k] = float(v)
            elif key == "snap":
                try:
                    kwargs["snap_actions"] = ActionSet.from_dict(value)
                except StepTableError as err:
                    raise LogError(f"{path}: [snap]: {err}") from err
                except AttributeError:
                    raise LogError(f"{path}: [snap] must be a table with 'actions'") from None
            elif key in known:
                if key == "scale":
                    if not isinstance(value, int | float) or isinstance(value, bool):
                        raise LogError(f"{path}: scale must be a number, got {value!r}")
                    value = float(value)
                elif not isinstance(value, str):
                    raise LogError(f"{path}: {key} must be a string, got {value!r}")
                kwargs[key] = value
            else:
                raise LogError(f"{path}: unknown key {key!r} (known: {', '.join(sorted(known | {'segmentation', 'snap'}))})")
        try:
            return cls(**kwargs)
        except UsageError as err:
            raise LogError(f"{path}: {err}") from err


def parse_channels(spec: str, n_beams: int | None, angle_min: float = 0.0, angle_increment: float = 1.0) -> tuple[np.ndarray, tuple[str, ...]]:
    """Resolve a channel spec to beam indices and channel names.

    ``"0,90,180"`` beam indices; ``"0:421:10"`` a Python-style range (start:stop[:step]);
    ``"deg:-90,0,90"`` angles in degrees, each mapped to the nearest beam. With
    ``n_beams=None`` only the syntax is checked.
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
            if len(parts) not in (2, 3):
                raise bad
            if n_beams is None:
                return np.zeros(0, np.int64), ()
            idx = np.arange(n_beams)[slice(*parts)]
            names = tuple(f"beam{i}" for i in idx)
            if len(idx) == 0:
                raise UsageError(f"--channels: {spec!r} selects no beam of {n_beams}")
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


__all__ = ["ROS_DISTROS", "TopicMap", "parse_channels"]
