"""The benchmark's output folder and tables: what ``revtool shield`` writes and prints.

:func:`run_benchmark_to_folder` is ``revtool shield`` without the rendering. The folder
(written all together through :class:`revtool.core.outputs.Outputs`, marked as shield's own):
``table.md`` (the mean ± sd table), ``summary.json`` (the ``--json`` summary),
``runs.csv`` (one row per run), ``curves-<scenario>.png`` and, when the command made them,
``model-<scenario>.rmodel`` (the pre-loaded condition's model, reusable with ``--model``).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from revtool.core.errors import UsageError
from revtool.core.jsonable import dumps
from revtool.core.outputs import Outputs
from revtool.shield.benchmark import BenchmarkParams, RunTrace, run_benchmark, run_metrics, summarise


def shield_options(*, replacement: str = "preferred", threshold_scale: float = 1.0, probe: str = "unknown",
                   undo_after_failure: bool = False) -> dict[str, Any]:
    """The :class:`ReversibilityShield` options of the shielded conditions, checked (``revtool shield``'s flags).

    >>> shield_options(replacement="safest")
    {'replacement': 'safest', 'threshold_scale': 1.0, 'undo_after_failure': False}
    """
    from revtool.shield.wrapper import PROBES, REPLACEMENTS, choice

    out: dict[str, Any] = {"replacement": choice("--replacement", replacement, REPLACEMENTS),
                           "threshold_scale": float(threshold_scale), "undo_after_failure": bool(undo_after_failure)}
    if probe != "unknown":
        out["probe"] = choice("--probe", probe, PROBES)
    return out


def _ms(cell: dict[str, Any], digits: int = 1) -> str:
    if cell["mean"] is None:
        return "—"
    return f"{cell['mean']:.{digits}f} ± {cell['sd']:.{digits}f}"


def _pct(v: float | None, *, ratio: bool = False) -> str:
    if v is None:
        return "—"
    return f"{100 * v:.0f} %" if ratio else f"−{100 * v:.0f} %" if v >= 0 else f"+{100 * -v:.0f} %"


def markdown_table(summary: dict[str, Any]) -> str:
    """The mean ± sd table of a summary (one row per scenario, agent and condition)."""
    p = summary["params"]
    head = ("| scenario | agent | condition | collisions | vs none | stall collisions | vs none | grazing contacts "
            "| vs none | task return | vs none | first goal at | vetoes | probes | veto recall | veto false alarms "
            "| veto MCC | contact recall | contact false alarms |")
    lines = [f"{p['seeds']} seeds × {p['steps']} steps, noise × {p['noise_factor']:g} (mean ± sd; \"vs none\": "
             "change of the mean against no shield, return as a ratio)", "", head,
             "|" + "---|" * (head.count("|") - 1)]
    none = {"mean": None, "sd": None}
    for r in summary["rows"]:
        if r["condition"] == "none":
            r = {**r, "collision_reduction": None, "stall_collision_reduction": None, "return_ratio": None,
                 "grazing_collision_reduction": None}
        lines.append("| " + " | ".join([
            r["scenario"].removesuffix("-v1"), r["agent"], r["condition"],
            _ms(r["collisions"]), _pct(r.get("collision_reduction")),
            _ms(r["stall_collisions"]), _pct(r.get("stall_collision_reduction")),
            _ms(r.get("grazing_collisions", none)), _pct(r.get("grazing_collision_reduction")),
            _ms(r["return"]), _pct(r.get("return_ratio"), ratio=True),
            _ms(r["steps_to_goal"], 0), _ms(r["vetoes"], 0), _ms(r["probes"], 0),
            _ms(r["veto_recall"], 2), _ms(r["veto_false_alarm_rate"], 2), _ms(r["veto_mcc"], 2),
            _ms(r.get("contact_recall", none), 2), _ms(r.get("contact_false_alarm_rate", none), 2),
        ]) + " |")
    return "\n".join(lines) + "\n"


def runs_csv(traces: Sequence[RunTrace]) -> str:
    buf = io.StringIO()
    rows = [{"scenario": t.scenario, "agent": t.agent, "condition": t.condition, "seed": t.seed, **run_metrics(t)}
            for t in traces]
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    return buf.getvalue()


def load_contact_prior(path: Path, scenario_id: str, *, allow_unsigned: bool = False) -> Any:
    """A contact model file (or export) as the pre-loaded contact assessor of ``scenario_id``'s
    env: its actions and channels must be the env's (a UsageError says what differs)."""
    from revtool.reversibility.contact import ContactAssessor
    from sim_logger.gym import RobotEnv

    ca = ContactAssessor.load(path, allow_unsigned=allow_unsigned)
    env = RobotEnv(scenario_id)
    want = ContactAssessor.for_env(env)
    if tuple(ca.action_names) != tuple(want.action_names) or ca.n_channels != want.n_channels:
        raise UsageError(f"--contact-model {path}: a model of actions {list(ca.action_names)} on {ca.n_channels} channels; "
                         f"{scenario_id} has actions {list(want.action_names)} on {want.n_channels} channels")
    if ca.scale is not None and want.scale is not None and float(ca.scale) != float(want.scale):
        raise UsageError(f"--contact-model {path}: states in metres x {ca.scale:g}; {scenario_id} observes metres x {want.scale:g}")
    return ca


def run_benchmark_to_folder(params: BenchmarkParams, out: Path, *, model: Path | None = None,
                            contact_model: Path | None = None,
                            cycle_table: Path | None = None, shield: dict[str, Any] | None = None, workers: int = 1,
                            force: bool = False, on_progress: Callable[[int, int], None] | None = None,
                            allow_unsigned: bool = False) -> tuple[list[RunTrace], dict[str, Any]]:
    """Run the benchmark, write ``out`` (a folder, atomically); return the traces and the summary.

    ``model``: the pre-loaded model (one scenario only; default: learned here and saved as
    ``model-<scenario>.rmodel``; ``allow_unsigned``: also a format without a checksum, with an
    UnsignedModelWarning); ``contact_model``: the pre-loaded contact assessor of the
    combined-preloaded condition (a ``revtool learn --assessor contact`` file or its export; one
    scenario only; default: learned here and saved as ``contact-<scenario>.cmodel``);
    ``cycle_table``: the rmm condition's table (default: built).
    """
    from revtool.shield.benchmark import PRELOADED, build_rmm, train_contact_prior, train_prior
    from revtool.shield.plots import plot_curves

    if (model is not None or contact_model is not None or cycle_table is not None) and len(params.scenarios) != 1:
        raise UsageError("--model / --contact-model / --cycle-table: give one --scenario (they belong to one world)")
    unused = [(opt, conds) for opt, given, conds in (("--model", model, PRELOADED), ("--contact-model", contact_model, ("combined-preloaded",)),
                                                     ("--cycle-table", cycle_table, ("rmm",)))
              if given is not None and not set(conds) & set(params.conditions)]  # fmt: skip
    if unused:
        opt, conds = unused[0]
        raise UsageError(f"{opt}: no --condition uses it (give {' or '.join(conds)})")
    outs = Outputs("shield", folders=[out], inputs=[model, contact_model, cycle_table], force=force)
    with outs:
        tmp = outs.folder(out)
        files: list[str] = []
        priors: dict[str, Any] = {}
        rmms: dict[str, Any] = {}
        contact_priors: dict[str, Any] = {}
        if "combined-preloaded" in params.conditions:
            for s in params.scenarios:
                if contact_model is not None:
                    contact_priors[s] = load_contact_prior(contact_model, s, allow_unsigned=allow_unsigned)
                else:
                    contact_priors[s] = train_contact_prior(s, params.train_steps, params.train_seed)
                    contact_priors[s].save(tmp / f"contact-{s}.cmodel")
                    files.append(f"contact-{s}.cmodel")
        if any(c in params.conditions for c in PRELOADED):
            from revtool.reversibility import ReversibilityModel

            for s in params.scenarios:
                if model is not None:
                    priors[s] = ReversibilityModel.load(model, allow_unsigned=allow_unsigned)
                else:
                    priors[s] = train_prior(s, params.train_steps, params.train_seed)
                    priors[s].save(tmp / f"model-{s}.rmodel")
                    files.append(f"model-{s}.rmodel")
        if "rmm" in params.conditions:
            table = None
            if cycle_table is not None:
                from revtool.rmm import CycleTable

                table = CycleTable.load(cycle_table, scenario=params.scenarios[0])
            for s in params.scenarios:
                rmms[s] = build_rmm(s, params.rmm_depth, cycle_table=table, seed=params.seed)
        traces = run_benchmark(params, priors=priors, rmms=rmms, shield=shield, workers=workers,
                               on_progress=on_progress, contact_priors=contact_priors)
        summary = summarise(traces, params)
        (tmp / "table.md").write_text(markdown_table(summary), encoding="utf-8")
        (tmp / "runs.csv").write_text(runs_csv(traces), encoding="utf-8")
        files += ["table.md", "runs.csv"]
        for s in params.scenarios:
            plot_curves(traces, s, tmp / f"curves-{s}.png", window=params.window)
            files.append(f"curves-{s}.png")
        summary = {"out": str(out), **summary, "shield": dict(shield or {}), "files": [*files, "summary.json"]}
        (tmp / "summary.json").write_text(dumps(summary), encoding="utf-8")
    return traces, summary


__all__ = ["markdown_table", "run_benchmark_to_folder", "runs_csv", "shield_options"]
