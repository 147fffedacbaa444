"""One simulated run: scenario + pattern + steps + seed -> one MCAP log (docs/design.md, 'Data contract').

``run("khepera-triangle-v1", "pairs", 5200, seed=1, out_path="k.mcap")`` executes the
pattern in a fresh :class:`sim_logger.world.World` and writes every topic of
docs/logs.md "Log schema written by sim_logger" through :class:`sim_logger.mcap_log.RunLogWriter`:

- ``/revtool/run`` (and MCAP metadata ``revtool/run_info``): the run info JSON;
- ``/tf_static`` once: ``map -> odom`` (the start pose, where the wheel odometry begins)
  and ``base_link -> <the scenario's sensors.frame_id>`` (the sensor's mount);
- at each step boundary (N steps -> N+1 boundaries): ``/scan``, ``/odom`` (wheel
  odometry, odom frame starting at 0), ``/ground_truth`` (simulator pose, map frame), ``/tf``
  (odom -> base_link) and, in the coverage room, ``/revtool/object`` (map frame);
- per step ``/revtool/action`` (log time = step end) and ``/cmd_vel`` at each change of
  the velocity command during the motion.

Seeding: the world's noise generator is ``SeedSequence(seed)`` and the pattern's is its
first spawned child, so the same seed gives the same bytes in any process, and changing
the noise does not change the action sequence.

A file is written under a temporary name unique to the process (``.<name>.XXXX.part``
beside it, or ``part_path``) and put in place only when complete: with ``os.link``, which
fails if the name exists meanwhile (so a concurrent run is never clobbered), or with
``os.replace`` under ``force``. An error or interrupt (KeyboardInterrupt included) removes
this run's temporary and no other.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import IO, Any

import numpy as np

from revtool.core.publish import THROUGH, NotWritableError, publish, refusal, target_kind
from sim_logger.errors import SimError
from sim_logger.mcap_log import RunLogWriter, robot_static_transforms
from sim_logger.patterns import Chooser, ModelBytes, make_pattern
from sim_logger.scenario import Scenario, load_scenario
from sim_logger.world import REWARD_DEFINITIONS, World

VERSION = "0.1.0"
STYLES = ("revtool", "robot")


@dataclass(frozen=True)
class RunSummary:
    """What one run wrote (``seconds`` is wall time, not in the file)."""

    path: str
    scenario: str
    pattern: str
    seed: int
    steps: int
    collisions: int
    stalls: int
    physics_steps: int
    sim_seconds: float
    seconds: float
    sha256: str
    scan_beams: int
    scan_finite_fraction: float  # fraction of readings with a return (not +inf)
    scan_mean: float  # over finite readings, metres
    scan_min: float
    scan_max: float
    object_displacement: float  # total path of the movable object (coverage room), metres

    @property
    def collision_rate(self) -> float:
        return self.collisions / self.steps if self.steps else 0.0

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["collision_rate"] = self.collision_rate
        return d


class _ScanStats:
    """Statistics of the finite readings of every scan, a block of scans per numpy pass.

    Scans are copied into a preallocated float64 block of :attr:`BLOCK` rows; each full block
    is reduced at once: the count of finite readings (not +inf, not NaN), their sum (the
    block with non-finite readings set to 0, summed by numpy per row, the row sums then
    summed and added to the running total block by block), their minimum and maximum. The
    sum may differ in the last bits from adding the scans' finite readings one by one; it
    is deterministic (the same scans give the same numbers in any process).
    """

    BLOCK = 512

    def __init__(self) -> None:
        self._block: np.ndarray | None = None
        self._rows = 0
        self.n_finite = 0
        self.sum = 0.0
        self.min, self.max = math.inf, -math.inf

    def add(self, ranges: np.ndarray) -> None:
        block = self._block
        if block is None:
            block = self._block = np.empty((self.BLOCK, ranges.shape[0]), np.float64)
        block[self._rows] = ranges
        self._rows += 1
        if self._rows == self.BLOCK:
            self.flush()

    def flush(self) -> None:
        if not self._rows or self._block is None:
            return
        b = self._block[: self._rows]
        self._rows = 0
        fin = np.isfinite(b)
        count = int(np.count_nonzero(fin))
        if not count:
            return
        self.n_finite += count
        self.sum += float(np.where(fin, b, 0.0).sum(axis=1).sum())
        self.min = min(self.min, float(np.where(fin, b, math.inf).min()))
        self.max = max(self.max, float(np.where(fin, b, -math.inf).max()))


def run_info(scenario: Scenario, pattern: str, steps: int, seed: int, model: Any = None, state_type: str = "laserscan") -> dict[str, Any]:
    """The run info JSON of docs/logs.md for a run (``state_type``: a key of
    :data:`sim_logger.mcap_log.STATE_TYPES`, the message the state is logged as)."""
    from sim_logger.mcap_log import CLOUD_Z_BAND, STATE_TYPES

    if state_type not in STATE_TYPES:
        raise SimError(f"state_type: must be one of {', '.join(STATE_TYPES)}, got {state_type!r}")
    sc = scenario
    se = sc.sensors
    info: dict[str, Any] = {
        "format": "revtool-run",
        "version": 1,
        "scenario": sc.id,
        "scenario_description": sc.description,
        "seed": int(seed),
        "pattern": pattern,
        "steps": int(steps),
        "episodes": 1,
        "sim_logger_version": VERSION,
        "robot": sc.robot.name,
        "actions": [{"name": a.name, "vec": [a.trans, a.rot]} for a in sc.actions],
        "reverse": dict(sc.reverse),
        "state": {
            "topic": "/scan",
            "channels": [f"s{i}" for i in range(len(se.angles))],
            "angles_deg": [round(math.degrees(a), 9) for a in se.angles],
            "scale": se.scale,
            "unit": se.unit,
            "range_min": se.range_min,
            "range_max": se.range_max,
        },
        "reward": "appB",
        "reward_definitions": REWARD_DEFINITIONS,
        "collision": "ground truth: an obstacle (wall, furniture, movable object) resisted the commanded "
                     "motion during the step; for evaluation only",
        "noise": sc.noise.to_dict(),
        "physics": {"engine": "pymunk", "dt": sc.physics.dt, "stall_fraction": sc.physics.stall_fraction,
                    "timeout_factor": sc.physics.timeout_factor},
    }
    if state_type != "laserscan":
        info["state"].update(type=STATE_TYPES[state_type][0], topic=STATE_TYPES[state_type][1],
                             z_min=CLOUD_Z_BAND[0], z_max=CLOUD_Z_BAND[1])
    if sc.object is not None:
        info["object"] = {"topic": "/revtool/object", "radius": sc.object.radius, "mass": sc.object.mass,
                          "friction_coefficient": sc.object.friction_coefficient}
    if sc.area is not None:
        info["area"] = asdict(sc.area)
    if model is not None:
        if callable(model):
            info["model"] = {"chooser": getattr(model, "__name__", "callable")}
        else:
            mb = model if isinstance(model, ModelBytes) else ModelBytes.read(model)
            info["model"] = {"file": mb.name, "sha256": hashlib.sha256(mb.data).hexdigest()}
    return info


def _validate(steps: int, seed: int) -> None:
    if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps <= 0:
        raise SimError(f"steps: must be a positive integer, got {steps!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise SimError(f"seed: must be a non-negative integer, got {seed!r}")


def run(
    scenario: Scenario | str | Path,
    pattern: str,
    steps: int,
    seed: int,
    out_path: str | Path | IO[bytes],
    *,
    model: str | Path | ModelBytes | Chooser | None = None,
    noise: dict[str, float] | None = None,
    force: bool = False,
    on_progress: Callable[[int, int], None] | None = None,
    progress_every: int = 100,
    part_path: str | Path | None = None,
    style: str = "revtool",
    robot_style: Any = None,
    reference: str | Path | IO[bytes] | None = None,
    state_type: str = "laserscan",
) -> RunSummary:
    """Simulate ``steps`` actions of ``pattern`` and write one MCAP log to ``out_path``.

    ``out_path`` is a file path (written atomically via a unique temporary, or ``part_path``
    when given — it must be on the same filesystem; an existing file is an error unless
    ``force``) or a binary stream. ``noise`` overrides scenario noise keys (as in the
    scenario's ``[noise]`` table). ``model`` feeds ``model-pairs``.
    ``style="robot"`` records the run the way a ROS robot logs it (:mod:`sim_logger.robot_style`,
    parameters ``robot_style``; ``reference``: the same run also as a revtool log there).
    ``state_type="pointcloud2"`` logs each scan as a ``sensor_msgs/PointCloud2`` on ``/points``
    (:meth:`sim_logger.mcap_log.RunLogWriter.cloud`) instead of a LaserScan on ``/scan``.
    """
    if style not in STYLES:
        raise SimError(f"style: must be one of {', '.join(STYLES)}, got {style!r}")
    t_wall = time.perf_counter()
    sc = load_scenario(scenario)
    if noise:
        sc = sc.with_noise(**noise)
    _validate(steps, seed)
    world = World(sc, seed=int(seed))
    pattern_rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(int(seed)).spawn(1)[0]))
    pat = make_pattern(pattern, sc, pattern_rng, model=model, own_rng=True) if style == "revtool" else None
    info = run_info(sc, pattern, int(steps), int(seed), model, state_type)

    final: Path | None = None
    if isinstance(out_path, str | Path):
        final = Path(out_path)
        kind = target_kind(final)
        why = refusal(final, kind)
        if why is not None:
            raise SimError(why)
        if kind == "file" and not force:  # a character device or FIFO is written through: nothing replaced
            raise SimError(f"{final}: already exists (use --force to overwrite)")
        if not final.parent.is_dir():
            raise SimError(f"{final.parent}: no such directory")
        # Written through (a device, FIFO, /dev/stdout): the temporary is not beside it (/dev is no place for one).
        target: Path | IO[bytes] = Path(part_path) if part_path is not None else _unique_part(final, aside=kind == THROUGH)
    else:
        target = out_path

    se = sc.sensors
    collisions = stalls = physics_steps = 0
    stats = _ScanStats()
    obj_path = 0.0

    try:
        if style == "robot":
            from sim_logger.robot_style import record

            robot = record(sc, pattern, int(steps), int(seed), target, info, style=robot_style, reference=reference,
                           model=model, on_progress=on_progress, progress_every=progress_every)
            collisions, stalls, physics_steps = robot["collisions"], robot["stalls"], robot["physics_steps"]
        else:
            assert pat is not None
            frames = robot_static_transforms(world.pose, se.frame_id, se.origin)  # odometry starts at the start pose
            # Each step boundary writes /scan, /odom, /ground_truth, /tf and, in the coverage room,
            # /revtool/object: the poses execute() returns (the same values as world.pose and
            # world.object_position read back from pymunk) and the odometry, a plain attribute.
            scan_args = (se.angle_min, se.angle_increment, se.range_min, se.range_max)
            with RunLogWriter(target, info, scan_frame=se.frame_id, static_transforms=frames) as log:
                ranges = world.scan()
                log.boundary(0, ranges, *scan_args, world.odom_pose, world.pose, world.object_position)
                stats.add(ranges)
                for i in range(int(steps)):
                    r = world.execute(pat.next_action(world))
                    log.cmd_vels(r.cmd_vel)
                    # episode, step, action, action_id, action_vec, achieved_delta, odom_delta, collision, ...
                    log.action(r.t_start_ns, r.t_end_ns, 0, i, r.action, r.action_id, r.command, r.achieved_delta,
                               r.odom_delta, r.collision, r.stalled, r.completed, r.reward)  # fmt: skip
                    ranges = world.scan()
                    log.boundary(r.t_end_ns, ranges, *scan_args, world.odom_pose, r.pose_after, r.object_after)
                    stats.add(ranges)
                    collisions += r.collision
                    stalls += r.stalled
                    physics_steps += r.physics_steps
                    obj_path += r.object_displacement
                    if on_progress is not None and ((i + 1) % progress_every == 0 or i + 1 == steps):
                        on_progress(i + 1, int(steps))
        digest = ""
        if final is not None:
            assert isinstance(target, Path)
            with target.open("rb") as fh:  # hashed before it is in place: these bytes, whoever comes next
                digest = hashlib.file_digest(fh, "sha256").hexdigest()
            try:
                publish(target, final, force=force)
            except FileExistsError:
                raise SimError(f"{final}: already exists (written by another process meanwhile?; use --force to overwrite)") from None
            except NotWritableError as err:
                raise SimError(err.strerror or str(err)) from None
    except BaseException:
        if isinstance(target, Path):
            target.unlink(missing_ok=True)
        raise
    stats.flush()
    n_finite, sum_finite, smin, smax = stats.n_finite, stats.sum, stats.min, stats.max
    total = int(steps + 1) * len(se.angles)
    summary = RunSummary(
        path=str(final) if final is not None else "",
        scenario=sc.id,
        pattern=pattern,
        seed=int(seed),
        steps=int(steps),
        collisions=int(collisions),
        stalls=int(stalls),
        physics_steps=int(physics_steps),
        sim_seconds=world.t_ns / 1e9,
        seconds=time.perf_counter() - t_wall,
        sha256=digest,
        scan_beams=len(se.angles),
        scan_finite_fraction=n_finite / total if total else 0.0,
        scan_mean=sum_finite / n_finite if n_finite else math.nan,
        scan_min=smin if n_finite else math.nan,
        scan_max=smax if n_finite else math.nan,
        object_displacement=obj_path,
    )
    if style == "robot":  # the robot-style recorder keeps its own clock and scan statistics
        keys = ("sim_seconds", "scan_finite_fraction", "scan_mean", "scan_min", "scan_max")
        summary = replace(summary, **{k: robot[k] for k in keys})
    return summary


def _unique_part(final: Path, *, aside: bool = False) -> Path:
    where = Path(tempfile.gettempdir()) if aside else final.parent
    try:
        fd, name = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".part", dir=where)
    except OSError as err:
        raise SimError(f"{where}: cannot write there ({err.strerror or err})") from err
    os.close(fd)
    return Path(name)


def run_bytes(scenario: Scenario | str | Path, pattern: str, steps: int, seed: int, **kwargs: Any
              ) -> tuple[RunSummary, bytes]:
    """Like :func:`run`, but return the log's bytes instead of writing a file (for remote workers)."""
    import dataclasses
    import io

    buf = io.BytesIO()
    summary = run(scenario, pattern, steps, seed, buf, **kwargs)
    data = buf.getvalue()
    return dataclasses.replace(summary, sha256=hashlib.sha256(data).hexdigest()), data


# Measured on the built-in scenarios (zstd chunks, 100 and 400 steps of each pattern): a log
# takes about 310 + 3.5 x beams bytes per step after a ~30 kB head; these round up.
_BYTES_HEAD = 40_000
_BYTES_PER_STEP = 330.0
_BYTES_PER_BEAM_STEP = 3.7


# Robot-style logs (sim_logger.robot_style) are written per simulated second: about 5.5 kB of
# commands, odometry, tf, hazards and ground truth plus ten scans; an action (or a teleop
# segment) with its pause takes 1.1-1.5 s, so 2 s per step rounds up.
_ROBOT_BYTES_PER_S = 6_000.0
_ROBOT_SCANS_PER_S = 10.0
_ROBOT_S_PER_STEP = 2.0


def estimated_bytes(scenario: Scenario | str | Path, steps: int, style: str = "revtool") -> int:
    """About how many bytes a run of ``steps`` actions writes (an upper estimate, within ~10 %
    for revtool logs; robot-style logs are rounded up more)."""
    beams = len(load_scenario(scenario).sensors.angles)
    if style == "robot":
        per_s = _ROBOT_BYTES_PER_S + _ROBOT_SCANS_PER_S * _BYTES_PER_BEAM_STEP * beams
        return int(_BYTES_HEAD + steps * _ROBOT_S_PER_STEP * per_s)
    return int(_BYTES_HEAD + steps * (_BYTES_PER_STEP + _BYTES_PER_BEAM_STEP * beams))


def default_filename(scenario_id: str, pattern: str, seed: int) -> str:
    """``<scenario>-<pattern>-s<seed>.mcap``: the name of a run inside an output directory."""
    return f"{scenario_id}-{pattern}-s{seed}.mcap"


__all__ = ["STYLES", "VERSION", "RunSummary", "default_filename", "estimated_bytes", "run", "run_bytes", "run_info"]
