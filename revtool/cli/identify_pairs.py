"""`revtool identify-pairs`: which actions undo which, from a log alone (SPEC §7)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from revtool.atomic import atomic_path, check_writable
from revtool.cli.common import (
    ChannelsOpt,
    CmdVelTopicOpt,
    ForceOpt,
    JsonOpt,
    LogsArg,
    OdomTopicOpt,
    QuietOpt,
    RosDistroOpt,
    ScaleOpt,
    ScanTopicOpt,
    TopicMapOpt,
    _to_jsonable,
    emit_json,
    info,
    out_console,
    progress_bar,
    topic_map_from_options,
)
from revtool.errors import UsageError
from revtool.pairs import DISTANCES, MODES, SETS, PairParams, PairsResult, identify_pairs

OutputOpt = Annotated[Path, typer.Option("--output", "-o", help="Output folder (plots, pairs.csv, summary.json, reverse_pairs.json).", show_default=False)]
EpsTOpt = Annotated[float | None, typer.Option("--eps-t", help="Threshold on d_rev for TT pairs (default: automatic).", show_default=False)]
EpsROpt = Annotated[float | None, typer.Option("--eps-r", help="Threshold on d_rev for RR and RT-TR pairs (default: automatic).", show_default=False)]
DistanceOpt = Annotated[str, typer.Option("--distance", help=f"d_rev between states: {', '.join(DISTANCES)}.")]
ModeOpt = Annotated[str, typer.Option("--mode", help=f"Analysis: {', '.join(MODES)} (auto: discrete when every step has a discrete action).")]
TransTolOpt = Annotated[float, typer.Option("--trans-tol", help="|m_trans| at or below this (m) counts as zero when sorting steps into T/R.")]
RotTolOpt = Annotated[float, typer.Option("--rot-tol", help="|m_rot| at or below this (rad) counts as zero when sorting steps into T/R.")]


def command(
    logs: LogsArg,
    output: OutputOpt,
    eps_t: EpsTOpt = None,
    eps_r: EpsROpt = None,
    distance: DistanceOpt = "manhattan",
    mode: ModeOpt = "auto",
    trans_tol: TransTolOpt = 1e-6,
    rot_tol: RotTolOpt = 1e-6,
    topic_map: TopicMapOpt = None,
    scan_topic: ScanTopicOpt = None,
    odom_topic: OdomTopicOpt = None,
    cmd_vel_topic: CmdVelTopicOpt = None,
    channels: ChannelsOpt = None,
    scale: ScaleOpt = None,
    ros_distro: RosDistroOpt = "humble",
    json_out: JsonOpt = False,
    quiet: QuietOpt = False,
    force: ForceOpt = False,
) -> None:
    """Identify reverse-action pairs (TT / RR / RT-TR) with automatic thresholds.

    Continuous actions (thesis §4.1.2): d_rev of single actions (Fig. 4.7) and of
    consecutive pairs p, q against d_act(0, p+q) = |p_t+q_t| + |p_r+q_r| (Figs. 4.8-4.10);
    thresholds from the noise floor near p+q = 0 (paper: eps_revT = 10, eps_revR = 100);
    rules "q = slope*p + intercept" with Spearman rho and R², or "no rule". Discrete actions:
    each action's reverse = the action minimising median d_rev after it.

    Writes into DIR: fig4.7_single_actions.png, fig4.8_TT.png, fig4.9_RR.png,
    fig4.10_RT-TR.png (or discrete_pairs.png), pairs.csv, summary.json and
    reverse_pairs.json (for `revtool learn --pairs`).

    Examples:

      revtool identify-pairs runs/scitos-continuous.mcap -o pairs/

      revtool identify-pairs runs/k.mcap -o pairs-k/ --json --force

      revtool identify-pairs run.mcap -o p/ --eps-t 10 --eps-r 100

      revtool identify-pairs real.bag -o p/ --odom-topic /odom --channels 0:726:2
    """
    params = PairParams(distance=distance, mode=mode, eps_t=eps_t, eps_r=eps_r, trans_tol=trans_tol, rot_tol=rot_tol)
    try:
        params.validate()
    except Exception as err:
        raise UsageError(str(err)) from err
    check_writable(output, force=force)
    from revtool.logs import read_steps

    tmap = topic_map_from_options(topic_map, scan_topic, odom_topic, cmd_vel_topic, channels, ros_distro, scale)
    source = ", ".join(str(p) for p in logs)
    with progress_bar("reading", quiet=quiet) as bar:
        table = read_steps(logs, tmap, on_progress=bar)
    with progress_bar("pairs", quiet=quiet) as bar:
        result = identify_pairs(table, params, source=source, on_progress=bar)
    summary = dict(result.summary)
    summary["logs"] = [str(p) for p in logs]
    with atomic_path(output, force=force) as tmp:
        tmp.mkdir()
        files = write_outputs(result, tmp, summary)
    summary["output"] = str(output)
    summary["files"] = files
    if json_out:
        emit_json(summary)
    else:
        _print_summary(result, output, quiet=quiet)


def write_outputs(result: PairsResult, folder: Path, summary: dict[str, Any]) -> list[str]:
    """Plots, pairs.csv, summary.json and reverse_pairs.json into ``folder``; returns file names."""
    files = _plots(result, folder)
    _write_csv(result, folder / "pairs.csv")
    (folder / "reverse_pairs.json").write_text(json.dumps(result.reverse_pairs.to_dict(), indent=2) + "\n", encoding="utf-8")
    files += ["pairs.csv", "reverse_pairs.json", "summary.json"]
    (folder / "summary.json").write_text(json.dumps(_to_jsonable({**summary, "files": files}), indent=2) + "\n", encoding="utf-8")
    return files


def _write_csv(result: PairsResult, path: Path) -> None:
    pt = result.pairs
    names = np.array(["TT", "RR", "RT-TR"], dtype=object)
    set_name = np.where(pt.set >= 0, names[np.clip(pt.set, 0, 2)], np.where(pt.set == -2, "discrete", "other"))
    cols = [
        pt.step.tolist(), (pt.step + 1).tolist(), pt.episode.tolist(), set_name.tolist(), pt.p_name.tolist(), pt.q_name.tolist(),
        [f"{v:.9g}" for v in pt.p[:, 0]], [f"{v:.9g}" for v in pt.p[:, 1]],
        [f"{v:.9g}" for v in pt.q[:, 0]], [f"{v:.9g}" for v in pt.q[:, 1]],
        [f"{v:.9g}" for v in pt.d_act], [f"{v:.9g}" for v in pt.d_rev],
        pt.informative.astype(int).tolist(), pt.identified.astype(int).tolist(),
    ]  # fmt: skip
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["step_p", "step_q", "episode", "set", "p_name", "q_name", "p_trans", "p_rot", "q_trans", "q_rot",
                    "d_act", "d_rev", "informative", "identified"])  # fmt: skip
        w.writerows(zip(*cols, strict=True))


def _plots(result: PairsResult, folder: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files: list[str] = []
    d = result.distance
    thr = {k: r.threshold for k, r in result.sets.items()}

    # Fig. 4.7: single actions.
    s = result.single
    fig, ax = plt.subplots(figsize=(7, 4.5))
    if result.mode == "continuous":
        for kind, label, marker, color in ((1, "translation (x = m_trans, m)", "D", "0.6"), (2, "rotation (x = m_rot, rad)", "^", "k")):
            m = s.kind == kind
            ax.scatter(s.component[m], s.d_rev[m], s=8, marker=marker, c=color, label=label, rasterized=True)
        for key, ls in (("TT", "--"), ("RR", ":")):
            t = thr.get(key)
            if t is not None and math.isfinite(t.value):
                ax.axhline(t.value, ls=ls, c="tab:red", lw=1, label=f"ε from {key} = {t.value:.3g}")
        ax.set_xlabel("non-zero action component: m_trans [m] / m_rot [rad]")
    else:
        names = result.discrete["names"]
        ids = np.asarray(result.discrete["single_ids"])
        data = [s.d_rev[(ids == i) & np.isfinite(s.d_rev)] for i in range(len(names))]
        ax.boxplot([x if len(x) else [np.nan] for x in data], tick_labels=list(names))
        ax.set_xlabel("action")
    ax.set_ylabel(f"d_rev(s_after, s_before)  [{d}]")
    ax.set_title("Single actions (cf. thesis Fig. 4.7)")
    if result.mode == "continuous":
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(folder / "fig4.7_single_actions.png", dpi=110)
    plt.close(fig)
    files.append("fig4.7_single_actions.png")

    if result.mode == "continuous":
        pt = result.pairs
        for code, (name, fname) in enumerate(zip(SETS, ("fig4.8_TT.png", "fig4.9_RR.png", "fig4.10_RT-TR.png"), strict=True)):
            r = result.sets[name]
            m = pt.set == code
            fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5), gridspec_kw={"width_ratios": [3, 2]})
            inf_m = m & pt.informative
            a1.scatter(pt.d_act[m & ~pt.informative], pt.d_rev[m & ~pt.informative], s=6, c="0.8", label="p or q without effect", rasterized=True)
            a1.scatter(pt.d_act[inf_m & ~pt.identified], pt.d_rev[inf_m & ~pt.identified], s=6, c="0.35", label="pairs", rasterized=True)
            a1.scatter(pt.d_act[m & pt.identified], pt.d_rev[m & pt.identified], s=10, c="tab:blue", label=f"identified ({r.n_identified})")
            if math.isfinite(r.threshold.value):
                a1.axhline(r.threshold.value, c="tab:red", lw=1.2, label=f"ε {r.threshold.method} = {r.threshold.value:.3g}")
            if math.isfinite(r.threshold.paper):
                a1.axhline(r.threshold.paper, c="tab:orange", lw=1, ls="--", label=f"paper ε = {r.threshold.paper:.3g}")
            a1.set_xlabel("d_act(0, p+q) = |p_trans+q_trans| + |p_rot+q_rot|")
            a1.set_ylabel(f"d_rev(s_final, s_init)  [{d}]")
            dep = r.dependence
            a1.set_title(f"{name}: Spearman ρ = {dep.rho:.2f} [{dep.lo:.2f}, {dep.hi:.2f}], n = {r.n}", fontsize=10)
            a1.legend(fontsize=7)
            ident = m & pt.identified
            pc = np.where(np.abs(pt.p[:, 1]) > 0, pt.p[:, 1], pt.p[:, 0])
            qc = np.where(np.abs(pt.q[:, 1]) > 0, pt.q[:, 1], pt.q[:, 0])
            a2.scatter(pc[ident], qc[ident], s=10, c="tab:blue")
            if r.fit is not None and ident.any():
                xs = np.linspace(pc[ident].min(), pc[ident].max(), 2)
                a2.plot(xs, r.fit.slope * xs + r.fit.intercept, c="tab:red", lw=1.2,
                        label=f"q = {r.fit.slope:.3f}·p {r.fit.intercept:+.4f}, R² = {r.fit.r2:.3f}")  # fmt: skip
                a2.legend(fontsize=7)
            unit = {"TT": ("p_trans [m]", "q_trans [m]"), "RR": ("p_rot [rad]", "q_rot [rad]")}.get(name, ("p (non-zero component)", "q (non-zero component)"))
            a2.set_xlabel(unit[0])
            a2.set_ylabel(unit[1])
            a2.set_title(r.words if r.rule else "no rule", fontsize=9)
            fig.suptitle(f"Consecutive pairs {name} (cf. thesis Fig. {('4.8', '4.9', '4.10')[code]})", fontsize=11)
            fig.tight_layout()
            fig.savefig(folder / fname, dpi=110)
            plt.close(fig)
            files.append(fname)
    else:
        med = result.discrete["median"]
        names = result.discrete["names"]
        fig, ax = plt.subplots(figsize=(5.5, 4.5))
        im = ax.imshow(med, cmap="viridis")
        ax.set_xticks(range(len(names)), labels=names)
        ax.set_yticks(range(len(names)), labels=names)
        ax.set_xlabel("q (second action)")
        ax.set_ylabel("p (first action)")
        for i in range(len(names)):
            for j in range(len(names)):
                if np.isfinite(med[i, j]):
                    mark = " *" if result.reverse_pairs.reverse.get(names[i]) == names[j] else ""
                    ax.text(j, i, f"{med[i, j]:.3g}{mark}", ha="center", va="center", fontsize=8, color="w")
        fig.colorbar(im, ax=ax, label=f"median d_rev(s_final, s_init) [{d}]")
        ax.set_title("Discrete pairs (* = identified reverse)")
        fig.tight_layout()
        fig.savefig(folder / "discrete_pairs.png", dpi=110)
        plt.close(fig)
        files.append("discrete_pairs.png")
    return files


def _print_summary(result: PairsResult, output: Path, *, quiet: bool) -> None:
    from rich import box
    from rich.table import Table

    sm = result.summary
    if result.mode == "continuous":
        tab = Table(title=f"reverse-action pairs ({sm['pairs_analysed']} pairs, d_rev = {result.distance})", box=box.SIMPLE)
        for col in ("set", "pairs", "ε", "paper ε", "identified", "Spearman ρ", "slope", "R²", "rule"):
            tab.add_column(col)
        for name, r in result.sets.items():
            dep, fit = r.dependence, r.fit
            tab.add_row(
                name, str(r.n), f"{r.threshold.value:.4g}", f"{r.threshold.paper:.4g}", str(r.n_identified),
                f"{dep.rho:.2f}", "-" if fit is None else f"{fit.slope:.3f}",
                "-" if fit is None else f"{fit.r2:.2f}", "yes" if r.rule else "no",
            )  # fmt: skip
        out_console.print(tab)
        for name, r in result.sets.items():
            dep = r.dependence
            ci = f"ρ = {dep.rho:.3f}, {PairParams().confidence:.0%} CI [{dep.lo:.3f}, {dep.hi:.3f}]"
            out_console.print(f"{name}: {r.words}" + (f" ({ci})" if r.rule else f" ({r.reason})"), markup=False)
        info(f"wrote {output}/", quiet=quiet)
        return
    else:
        tab = Table(title=f"reverse actions ({sm['pairs_analysed']} pairs, d_rev = {result.distance})")
        for col in ("action", "reverse", "score", "runner-up", "note"):
            tab.add_column(col)
        for name, a in sm["per_action"].items():
            score = a.get("score")
            tab.add_row(name, str(a.get("reverse") or "-"), "-" if score is None else f"{score:.3f}", str(a.get("runner_up", "-")), a.get("reason", ""))
    out_console.print(tab)
    info(f"wrote {output}/", quiet=quiet)


__all__ = ["command", "write_outputs"]
