"""`revtool inspect LOG...`: what is in a log or bag."""

from __future__ import annotations

from typing import Annotated, Any

import typer

from revtool.cli.common import (
    ChannelsOpt,
    CmdVelTopicOpt,
    ExecutorOpt,
    JsonOpt,
    LogsArg,
    OdomTopicOpt,
    QuietOpt,
    RosDistroOpt,
    SchedulerOpt,
    TopicMapOpt,
    WorkersOpt,
    emit_json,
    out_console,
    progress_bar,
    topic_map_from_options,
)


def _render(s: dict[str, Any]) -> None:
    from rich.table import Table

    from revtool.logs.messages import TREATMENTS

    c = out_console
    c.print(f"[bold]{s['path']}[/bold]  format [cyan]{s['format']}[/cyan]  {s['messages']} messages  {s['duration_s']:.1f} s")
    c.print(f"  sha256 {s['sha256']}")
    tab = Table(show_edge=False, pad_edge=False, box=None)
    for col in ("topic", "type", "count", "beams/scan"):
        tab.add_column(col, justify="right" if col in ("count", "beams/scan") else "left")
    for t in s["topics"]:
        sc = s["scans"].get(t["topic"], {})
        tab.add_row(t["topic"], t["type"], str(t["count"]), str(sc.get("beams", "")) if sc else "")
    c.print(tab)
    for topic, sc in s["scans"].items():
        if "error" in sc:
            c.print(f"  {topic}: [red]{sc['error']}[/red]")
        elif sc.get("beams") is not None:
            c.print(
                f"  {topic}: {sc['beams']} beams over [{sc['angle_min_deg']:.1f}°, {sc['angle_max_deg']:.1f}°], "
                f"range [{sc['range_min']:g}, {sc['range_max']:g}] m; NaN {sc['nan']}, +inf {sc['pos_inf']}, "
                f"-inf {sc['neg_inf']}, above range_max {sc['above_range_max']}"
                + (f", negative {sc['negative']}" if sc.get("negative") else "")
            )
    for w in s.get("warnings") or ():
        c.print(f"  [yellow]warning:[/yellow] {w}")
    if s["run_info"]:
        r = s["run_info"]
        c.print(f"  run: scenario {r.get('scenario')}, seed {r.get('seed')}, pattern {r.get('pattern')}, {r.get('steps')} steps")
    st = s["steps"]
    if st is None:
        c.print(f"  steps: none ({s['steps_note']})")
        c.print(f"  verdict: {s['verdict']['line']}")
        return
    how = f"segmented from {st['source']}" if st["segmented"] else f"from {st['source']}"
    c.print(f"  steps: [bold]{st['count']}[/bold] {how}, state {st['channels']} channels of {st['scan_topic']} ×{st['scale']:g}, {st['episodes']} episode(s)")
    if st["actions"]:
        c.print("  actions: " + ", ".join(f"{k} {v}" for k, v in st["actions"].items()) + (f"  (reverse pairs: {', '.join(f'{a}->{b}' for a, b in st['reverse'].items())})" if st["reverse"] else ""))
    if st["m_trans"]:
        mt, mr = st["m_trans"], st["m_rot"]
        c.print(f"  m_trans \\[m]: min {mt['min']:.3f}, mean {mt['mean']:.3f}, max {mt['max']:.3f};  m_rot \\[rad]: min {mr['min']:.3f}, mean {mr['mean']:.3f}, max {mr['max']:.3f}")
    auto = st.get("auto_actions")
    if auto and auto.get("actions"):
        c.print(f"  automatic actions: {auto['k']} clusters of the steps' \\[m_trans, m_rot] (k-means, silhouette); reverse pairs "
                + (", ".join(f"{a}->{b}" for a, b in auto["reverse"].items()) or "none found")
                + (f"; unpaired: {', '.join(f'{a} ({why})' for a, why in auto['unpaired'].items())}" if auto.get("unpaired") else ""))
    elif auto:
        c.print(f"  automatic actions: none ({auto.get('reason')})")
    if st["collision_known"] or st["collisions"] is not None:
        c.print(f"  collisions: {st['collisions']} — labels: {st['collision_labels']}")
    else:
        c.print(f"  collisions: unknown — labels: {st['collision_labels'] or 'none'}")
    extra = {k: st[k] for k in TREATMENTS if st.get(k)}
    if extra:
        c.print("  treatment: " + ", ".join(f"{k} {v}" for k, v in extra.items()))
    v = s["verdict"]
    cands = ", ".join(f"{k} {n}" for k, n in v["candidates"].items())
    c.print(f"  reversal candidates (consecutive steps whose motions cancel): {v['candidates_total']}" + (f" ({cands})" if cands else ""))
    c.print(f"  verdict: [bold]{v['line']}[/bold]")


def command(
    logs: LogsArg,
    json_out: JsonOpt = False,
    quiet: QuietOpt = False,
    scan_topic: Annotated[str | None, typer.Option("--state-topic", "--scan-topic", help="Topic holding the state: a LaserScan or a PointCloud2 (--scan-topic: its older name).", show_default=False)] = None,
    odom_topic: OdomTopicOpt = None,
    cmd_vel_topic: CmdVelTopicOpt = None,
    channels: ChannelsOpt = None,
    topic_map: TopicMapOpt = None,
    ros_distro: RosDistroOpt = "humble",
    workers: WorkersOpt = 1,
    executor: ExecutorOpt = "local",
    scheduler: SchedulerOpt = None,
) -> None:
    """Show what is in logs or bags: format, topics, scans and steps.

    Per log: format, duration, topics with types and counts, beams per scan, and the steps
    (actions with counts, collisions) when there are any.

    Reads revtool MCAP logs, ROS 2 bag directories (.db3 or .mcap storage), single .mcap
    files and ROS 1 .bag files. Nothing is written.

    Examples:

      revtool inspect runs/khepera.mcap

      revtool inspect bags/aces3_db3 --json

      revtool inspect scans_demo.bag --scan-topic /front_scan

      revtool inspect turtlebot3.bag --cmd-vel-topic /cmd_vel --topic-map topics.toml

      revtool inspect runs/*.mcap -j 2 --json
    """
    from revtool.app.inspect import inspect_log
    from revtool.core.parallel import parallel_map

    tm = topic_map_from_options(topic_map, scan_topic, odom_topic, cmd_vel_topic, channels, ros_distro)
    with progress_bar("inspecting", quiet=quiet or json_out, total=len(logs), quiet_notes=quiet) as bar:
        summaries = parallel_map(inspect_log, logs, tm, workers=workers, executor=executor, scheduler=scheduler, on_done=bar)
    if json_out:
        emit_json({"logs": summaries})
        return
    for s in summaries:
        _render(s)
