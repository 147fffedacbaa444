"""`revtool export MODEL --format json|npz -o PATH`: portable forms of a model file (docs/export.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import typer

from revtool.cli.common import AllowUnsignedOpt, ForceOpt, JsonOpt, QuietOpt, emit_json, info

Format = Literal["json", "npz"]  # revtool.app.export.FORMATS


def command(
    model: Annotated[Path, typer.Argument(help="Model file (reversibility model, contact model, Q table, cycle table).", show_default=False)],
    fmt: Annotated[Format, typer.Option("--format", "-f", help="json (one document) or npz (numpy arrays).")] = "json",
    output: Annotated[Path | None, typer.Option("--output", "-o", help="File to write (default: MODEL with the format's suffix).", show_default=False)] = None,
    json_out: JsonOpt = False,
    quiet: QuietOpt = False,
    force: ForceOpt = False,
    allow_unsigned: AllowUnsignedOpt = False,
) -> None:
    """Export a model file as JSON or npz for a C++/ROS node.

    Works for every revtool model-file kind (reversibility, contact,
    qtable, cycle-table): the manifest is kept whole and every array is written
    (npz: plain arrays plus a uint8 __manifest__ holding JSON). Schema:
    docs/export.md. Python robots read every form with
    revtool.runtime.load(path).assess(state, action). A model file of
    format 1.0.0 (no manifest checksum) is refused unless --allow-unsigned.

    Examples:

      revtool export k.rmodel --format json -o k.json

      revtool export k.rmodel --format npz -o k.npz --json
    """
    from revtool.app.export import export_model
    from revtool.core.outputs import Outputs

    out = output if output is not None else model.with_suffix(f".{fmt}")
    outs = Outputs("export", files=[out], inputs=[model], force=force)
    with outs:
        summary = {**export_model(model, fmt, outs.file(out), allow_unsigned=allow_unsigned), "output": str(out)}
    if json_out:
        emit_json(summary)
    else:
        info(f"wrote {out} ({summary['kind']}, {fmt}, {summary['bytes']} bytes)", quiet=quiet)
