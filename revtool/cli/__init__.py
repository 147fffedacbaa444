"""The ``revtool`` command line: one module per command, errors as one ``error:`` line.

``main`` is the console-script entry point. A :class:`revtool.errors.RevtoolError` (or a
simulator error from :mod:`sim_logger`) becomes ``error: <message>`` on stderr with exit 1
(bad input) or 2 (usage). Anything else is a bug and is reported as such; ``--debug`` or
``REVTOOL_DEBUG=1`` shows the traceback instead.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from typing import Annotated

import typer

try:  # typer >= 0.22 vendors click
    from typer._click import exceptions as click_exc
except ImportError:  # pragma: no cover - older typer with click installed
    from click import exceptions as click_exc  # type: ignore[no-redef]

from revtool import __version__
from revtool.errors import RevtoolError

app = typer.Typer(
    name="revtool",
    help="Reversibility-based robot safety: learn from robot logs which actions can be undone.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version_callback(value: bool) -> None:
    if value:
        typer.echo(f"revtool {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version_callback, is_eager=True, help="Print the version and exit."),
    ] = False,
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks (also REVTOOL_DEBUG=1).")] = False,
) -> None:
    """Reversibility-based robot safety: "don't do things you can't undo".

    Examples:

      revtool demo -o demo-report

      revtool collect --scenario khepera-triangle-v1 --pattern pairs --steps 5200 --seed 1 -o runs/k.mcap

      revtool inspect runs/k.mcap
    """


def _register() -> None:
    from revtool.cli import (
        collect,
        coverage,
        cycles,
        demo,
        evaluate,
        export,
        identify_pairs,
        inspect,
        learn,
    )

    app.command("collect")(collect.command)
    app.command("inspect")(inspect.command)
    app.command("learn")(learn.command)
    app.command("identify-pairs")(identify_pairs.command)
    app.command("evaluate")(evaluate.command)
    app.command("export")(export.command)
    app.command("cycles")(cycles.command)
    app.command("coverage")(coverage.command)
    app.command("demo")(demo.command)


_register()


def _error(message: str, code: int) -> int:
    sys.stderr.write(f"error: {message}\n")
    sys.stderr.flush()
    return code


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; return (and, as a script, exit with) the exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    debug = os.environ.get("REVTOOL_DEBUG", "") not in ("", "0") or "--debug" in args
    from sim_logger.errors import SimError

    try:
        result = app(args=args, prog_name="revtool", standalone_mode=False)
        code = int(result) if isinstance(result, int) else 0
        if code == 130:  # typer turns Ctrl-C / SIGTERM (KeyboardInterrupt) into a silent exit 130
            code = _error("interrupted", 130)
    except typer.Exit as exc:
        code = exc.exit_code
    except click_exc.UsageError as exc:
        if debug:
            raise
        hint = f" (see 'revtool {exc.ctx.command_path.split(' ', 1)[-1]} --help')" if exc.ctx and " " in exc.ctx.command_path else ""
        code = _error(f"{exc.format_message()}{hint}", 2)
    except typer.Abort:
        code = _error("interrupted", 130)
    except KeyboardInterrupt:
        code = _error("interrupted", 130)
    except RevtoolError as exc:
        if debug:
            raise
        code = _error(str(exc), exc.exit_code)
    except SimError as exc:
        if debug:
            raise
        code = _error(str(exc), exc.exit_code)
    except click_exc.ClickException as exc:
        if debug:
            raise
        code = _error(exc.format_message(), exc.exit_code)
    except BrokenPipeError:
        code = 0
    except Exception as exc:  # a bug: say so in one line, unless debugging
        if debug:
            raise
        code = _error(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for a traceback; please report it)", 3)
    if argv is None:
        sys.exit(code)
    return code
