"""The ``revtool`` command line: one module per command, errors as one ``error:`` line.

``main`` is the console-script entry point. A :class:`revtool.core.errors.RevtoolError` (or a
simulator error from :mod:`sim_logger`) becomes ``error: <message>`` on stderr with exit 1
(bad input) or 2 (usage), always on one line (control characters in a file name are
escaped). Anything else is a bug and is reported as such; ``--debug`` (anywhere on the
command line) or ``REVTOOL_DEBUG=1`` shows the traceback instead. SIGINT and SIGTERM stop
every command the same way: ``error: interrupted``, exit 130 (:mod:`revtool.core.interrupts`).
"""

from __future__ import annotations

# First, before the imports below (typer, rich: most of a second on a busy machine): Ctrl-C or
# SIGTERM while they load ends the process with "error: interrupted" instead of a traceback.
from revtool.core import interrupts as _interrupts

_handlers_before_import = _interrupts.exit_while_importing()

import contextlib  # noqa: E402
import errno  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
from collections.abc import Iterator, Sequence  # noqa: E402
from typing import Annotated, Any  # noqa: E402

from revtool.core.deferred_imports import defer_rich_help_imports  # noqa: E402

defer_rich_help_imports()  # typer's help imports rich.markdown and rich.traceback, which revtool does not use

import typer  # noqa: E402
import typer._click as click  # noqa: E402  (typer >= 0.29 vendors click)
from typer._click import exceptions as click_exc  # noqa: E402
from typer.core import TyperCommand, TyperGroup  # noqa: E402

from revtool import __version__  # noqa: E402
from revtool.core.errors import RevtoolError  # noqa: E402

COMMANDS: dict[str, str] = {
    "collect": "collect",
    "inspect": "inspect",
    "learn": "learn",
    "identify-pairs": "identify_pairs",
    "evaluate": "evaluate",
    "export": "export",
    "cycles": "cycles",
    "coverage": "coverage",
    "shield": "shield",
    "demo": "demo",
}
"""The commands, in ``--help`` order: name -> module in :mod:`revtool.cli` defining ``command``.

A module is imported only when its command runs or shows its own ``--help``: ``revtool --help``
lists the commands from their docstrings, read from the source without importing it. A new
command is one module plus one line here.
"""


def command_doc(module: str) -> str:
    """The docstring of ``command`` in ``revtool/cli/<module>.py``, read without importing it."""
    import ast
    from pathlib import Path

    source = (Path(__file__).parent / f"{module}.py").read_text(encoding="utf-8")
    # Parse only the function's head up to the end of its docstring (a tenth of the module):
    # a function whose body is its docstring is valid Python. The whole module if that fails.
    start = source.find("\ndef command(")
    opening = source.find('"""', start)
    closing = source.find('"""', opening + 3)
    if min(start, opening, closing) >= 0:
        try:
            head = ast.parse(source[start + 1:closing + 3])
        except SyntaxError:
            pass
        else:
            node = head.body[0]
            if isinstance(node, ast.FunctionDef) and (doc := ast.get_docstring(node)) is not None:
                return doc
    tree = ast.parse(source)
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == "command":
            return ast.get_docstring(node) or ""
    raise LookupError(f"revtool/cli/{module}.py defines no function 'command'")


# ----------------------------------------------------------------------------- help
# How every --help reads (issue 30 item 4, tests/test_help.py): a command's summary in
# `revtool --help` is the first sentence of its docstring; piped (stdout not a terminal), the
# help is click's plain text with no width limit — one line per paragraph, for grep and for
# pagers that wrap themselves —, on a terminal typer's panels at the terminal's width; the
# examples (the docstring from "Examples:" on) are printed as written, after the options,
# never re-wrapped, so a copied line is a whole command; flags show no "<bool>" metavar.

PIPED_WIDTH = 100_000
"""The plain help's width when piped: paragraphs are never hard-wrapped."""


def first_sentence(doc: str) -> str:
    """The first sentence of a docstring's first paragraph, on one line.

    >>> first_sentence("Cover the 5 × 4 m area under each governor (Fig. 4.12). Writes into OUT.")
    'Cover the 5 × 4 m area under each governor (Fig. 4.12).'
    """
    import re

    para = " ".join(doc.strip().split("\n\n", 1)[0].split())
    m = re.search(r"(?<!\be\.g)(?<!\bi\.e)(?<!\bFig)(?<!\bApp)(?<!\bvs)\.(?=\s+[A-Z(]|$)", para)
    return para[: m.end()] if m else para


def split_examples(doc: str) -> tuple[str, str]:
    """``(description, examples)``: the docstring up to "Examples:" and from it on."""
    import inspect

    text = inspect.cleandoc(doc)
    at = text.find("\nExamples:")
    return (text, "") if at < 0 else (text[:at].rstrip(), text[at + 1:].rstrip())


def reflow(text: str) -> str:
    """Each prose paragraph on one line (typer's panels keep single newlines; the console then
    wraps at the terminal's width); indented paragraphs (commands, tables) stay as written.

    >>> reflow("One\\nparagraph.\\n\\n  revtool x\\n  revtool y")
    'One paragraph.\\n\\n  revtool x\\n  revtool y'
    """
    paras = text.split("\n\n")
    return "\n\n".join(p if p.startswith((" ", "\b")) else " ".join(p.split()) for p in paras)


def _piped() -> bool:
    try:
        return not sys.stdout.isatty()
    except (AttributeError, ValueError):  # a closed or replaced stdout
        return True


class _ReadableHelp:
    """``format_help`` for revtool's commands and group (see the comment above)."""

    help: str | None
    params: list[click.Parameter]

    def format_help(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        for param in [*self.params, *filter(None, [ctx.command.get_help_option(ctx)])]:
            if getattr(param, "is_flag", False) and param.metavar is None:
                param.metavar = ""  # no "<bool>" beside a flag
        saved = self.help
        body, examples = split_examples(saved or "")
        self.help = body if _piped() else reflow(body)
        try:
            if _piped():
                plain = click.HelpFormatter(width=PIPED_WIDTH, max_width=PIPED_WIDTH)
                click.Command.format_help(self, ctx, plain)  # type: ignore[arg-type]
                formatter.write(plain.getvalue())
                if examples:
                    formatter.write("\n" + examples + "\n")
            else:
                super().format_help(ctx, formatter)  # type: ignore[misc]  # typer's panels, printed at once
                if examples:
                    click.echo("\n" + "\n".join(" " + line if line else line for line in examples.splitlines()) + "\n")
        finally:
            self.help = saved


class _Command(_ReadableHelp, TyperCommand):
    """A revtool command (its help as :class:`_ReadableHelp` says)."""


class _Unloaded(TyperCommand):
    """Stands for a command in ``revtool --help`` until it is run (then its module is imported)."""

    def __init__(self, name: str, module: str) -> None:
        doc = command_doc(module)
        super().__init__(name=name, help=doc, short_help=first_sentence(doc), callback=None)
        self.module = module

    def load(self) -> click.Command:
        import importlib

        from typer.main import get_command_from_info
        from typer.models import CommandInfo

        mod = importlib.import_module(f"revtool.cli.{self.module}")
        info = CommandInfo(name=self.name, callback=mod.command, cls=_Command)
        return get_command_from_info(info, pretty_exceptions_short=app.pretty_exceptions_short,
                                     rich_markup_mode=app.rich_markup_mode)


class _LazyGroup(_ReadableHelp, TyperGroup):
    """The root group: every command of :data:`COMMANDS`, imported when resolved."""

    def __init__(self, **attrs: Any) -> None:
        super().__init__(**attrs)
        for name, module in COMMANDS.items():
            self.commands.setdefault(name, _Unloaded(name, module))

    def resolve_command(self, ctx: click.Context, args: list[str]) -> tuple[str | None, click.Command | None, list[str]]:
        name, cmd, rest = super().resolve_command(ctx, args)
        if isinstance(cmd, _Unloaded) and name is not None:
            cmd = self.commands[name] = cmd.load()
        return name, cmd, rest


app = typer.Typer(
    name="revtool",
    help="Reversibility-based robot safety: learn from robot logs which actions can be undone.",
    cls=_LazyGroup,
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
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks (also REVTOOL_DEBUG=1); accepted anywhere on the line.")] = False,
) -> None:
    """Reversibility-based robot safety: "don't do things you can't undo".

    Examples:

      revtool demo -o demo-report

      revtool collect --scenario khepera-triangle-v1 --pattern pairs --steps 5200 --seed 1 -o runs/k.mcap

      revtool inspect runs/k.mcap
    """


if not os.path.basename(sys.argv[0] if sys.argv else "").startswith("revtool"):
    # Imported (tests, a program): give the importer its handlers back. As the console
    # script, the exit-at-once handlers stay until main() installs its own: a signal between
    # the import and main() must not find Python's defaults (a traceback, a death by SIGINT).
    _interrupts.restore(_handlers_before_import)


def one_line(message: str) -> str:
    """``message`` on one line: newlines and other control characters (from file names) escaped."""
    if message.isprintable():
        return message
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in message)


_reported = [False]  # an error line was written during this run


def _error(message: str, code: int) -> int:
    _reported[0] = True
    sys.stderr.write(f"error: {one_line(message)}\n")
    sys.stderr.flush()
    return code


def _split_debug(args: list[str]) -> tuple[list[str], bool]:
    """Remove ``--debug`` wherever it is (before a ``--``); say whether it was there."""
    end = args.index("--") if "--" in args else len(args)
    kept = [a for a in args[:end] if a != "--debug"] + args[end:]
    return kept, len(kept) != len(args)


class _NotRaised(Exception):
    """Matches nothing: stands for SimError while :mod:`sim_logger` is not imported."""


def _sim_error() -> type[Exception]:
    """``sim_logger.errors.SimError`` if the simulator was imported (only then can one be raised).

    Looked up when an exception is matched, so ``revtool --help`` does not import the simulator.
    """
    mod = sys.modules.get("sim_logger.errors")
    return mod.SimError if mod is not None else _NotRaised


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; return (and, as a script, exit with) the exit code."""
    _reported[0] = False
    code = 0
    # As the console script, from the command's end to the process's (sys.exit, atexit,
    # finalizers) a signal exits 130 with the one error line, instead of killing the
    # interpreter without a word (Python's own handlers are never put back).
    then_exit = (lambda: not _reported[0]) if argv is None else None
    try:
        with _interrupts.handled(then_exit=then_exit):
            try:
                args, debug_flag = _split_debug(list(sys.argv[1:] if argv is None else argv))
                debug = os.environ.get("REVTOOL_DEBUG", "") not in ("", "0") or debug_flag
                code = _run(args, debug)
                _interrupts.pause_point("finished")
            except KeyboardInterrupt:  # while loading a command's modules, in an error handler, after the command
                code = _interrupted()
    except KeyboardInterrupt:  # as the handlers were put back: the command's own error line stands
        code = code if _reported[0] else _interrupted()
    if argv is None:
        sys.exit(code)
    return code


def _interrupted() -> int:
    """Stop the workers, write ``error: interrupted`` (once), return 130. A second signal
    meanwhile exits at once, with the line if it was not written yet (a hung worker pool
    cannot keep the command alive); in-process callers get their handlers back from handled()."""
    first = not _reported[0]
    _interrupts.exit_on_signal(message=first)
    try:
        _interrupts.stop_workers()
    finally:
        if first:
            sys.stderr.write("error: interrupted\n")
            sys.stderr.flush()
        _reported[0] = True
        _interrupts.exit_on_signal(message=False)
    return _interrupts.EXIT_INTERRUPTED


def _run(args: list[str], debug: bool) -> int:
    try:
        with _user_warnings():
            result = app(args=args, prog_name="revtool", standalone_mode=False)
        code = int(result) if isinstance(result, int) else 0
        if code == 130:  # typer turns Ctrl-C / SIGTERM (KeyboardInterrupt) into a silent exit 130
            code = _interrupted()
        elif _interrupts.stop_requested() and not _reported[0]:  # swallowed on the way (a C callback)
            code = _interrupted()
    except typer.Exit as exc:
        code = exc.exit_code
    except click_exc.NoArgsIsHelpError as exc:  # `revtool` alone: the help is the answer (exit 2, like click)
        message = exc.format_message()
        if message.strip():
            sys.stderr.write(message.rstrip("\n") + "\n")
        code = 2
    except click_exc.UsageError as exc:
        if debug:
            raise
        hint = f" (see 'revtool {exc.ctx.command_path.split(' ', 1)[-1]} --help')" if exc.ctx and " " in exc.ctx.command_path else ""
        code = _error(f"{exc.format_message()}{hint}", 2)
    except typer.Abort:
        code = _interrupted()
    except KeyboardInterrupt:
        code = _interrupted()
    except Exception as exc:
        if _interrupts.stop_requested():
            # A stop signal can surface as another exception (a thread joined while it was
            # being started, a killed worker's error): after an interrupt, report the interrupt.
            return _interrupted()
        if debug and not isinstance(exc, BrokenPipeError):
            raise
        code = _failed(exc)
    return code


@contextlib.contextmanager
def _user_warnings() -> Iterator[None]:
    """Each warning the user must read — a :class:`revtool.core.errors.LogWarning` (a log read
    with a documented treatment) or an :class:`~revtool.core.errors.UnsignedModelWarning` (a file
    read with ``--allow-unsigned``) — becomes one ``warning: ...`` line on stderr (whitespace
    folded, control characters escaped), even with ``--quiet``; other warnings are shown as before."""
    import warnings

    from revtool.core.errors import LogWarning, UnsignedModelWarning

    shown = (LogWarning, UnsignedModelWarning)
    with warnings.catch_warnings():  # restores showwarning and the filters on the way out
        show = warnings.showwarning

        def showwarning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                        file: Any = None, line: str | None = None) -> None:  # fmt: skip
            if issubclass(category, shown):
                text = " ".join(str(message).split())
                text = text if text.isprintable() else text.encode("unicode_escape").decode("ascii")
                sys.stderr.write(f"warning: {text}\n")
                sys.stderr.flush()
            else:
                show(message, category, filename, lineno, file, line)

        for category in shown:
            warnings.simplefilter("always", category)
        warnings.showwarning = showwarning
        yield


def _failed(exc: Exception) -> int:
    """The one ``error:`` line (and exit code) for an exception that ended a command."""
    if isinstance(exc, RevtoolError):
        return _error(str(exc), exc.exit_code)
    if isinstance(exc, _sim_error()):
        return _error(str(exc), int(getattr(exc, "exit_code", 1)))
    if isinstance(exc, click_exc.ClickException):
        return _error(exc.format_message(), exc.exit_code)
    if isinstance(exc, BrokenPipeError):
        return 0
    if isinstance(exc, OSError) and exc.errno == errno.ENAMETOOLONG:  # a path given on the command line
        from revtool.core.outputs import shortened

        return _error(f"{shortened(exc.filename or '?')}: file name too long", 1)
    # a bug: say so in one line, unless debugging
    return _error(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for a traceback; please report it)", 3)
