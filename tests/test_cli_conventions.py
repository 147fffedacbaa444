"""CLI conventions shared by every command (docs/design.md, 'CLI conventions')."""

from __future__ import annotations

from revtool import __version__
from revtool.cli import COMMANDS as CLI_COMMANDS

COMMANDS = list(CLI_COMMANDS)  # read from the CLI's registry, so a new command is checked too


def test_version(cli):
    code, out, _ = cli("--version")
    assert code == 0
    assert out.strip() == f"revtool {__version__}"


def test_unknown_command_is_one_error_line(cli):
    code, _, err = cli("no-such-command")
    assert code == 2
    assert err.startswith("error: ")
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_shell_completion_is_not_offered(cli):
    """No --install-completion / --show-completion in help (typer's would fail for a lazy group)."""
    code, out, _ = cli("--help")
    assert code == 0 and "completion" not in out
    code, _, err = cli("--install-completion")
    assert code == 2 and err.startswith("error: No such option: --install-completion")


def test_piped_output_is_not_hard_wrapped(cli, tmp_path):
    """A long line stays one line when stdout is not a terminal (rich would wrap at 80)."""
    from revtool.cli.common import PIPE_WIDTH, PipeConsole

    log = tmp_path / ("a-long-folder-name-" * 4) / "k.mcap"
    code, _, err = cli("collect", "--scenario", "khepera-triangle-v1", "--steps", "5", "-o", str(log), "-q")
    assert code == 0, err
    code, out, _ = cli("inspect", str(log))
    assert code == 0
    first = out.splitlines()[0]
    assert len(first) > 100 and first.startswith(str(log)) and first.endswith(" s")  # path, messages, duration
    # On a terminal the width is the terminal's, so tables fit it.
    import io

    tty = PipeConsole(file=io.StringIO(), force_terminal=True)
    assert tty.is_terminal and tty.width < PIPE_WIDTH
    assert PipeConsole(file=io.StringIO()).width == PIPE_WIDTH


def test_fixed_choices_are_the_library_sets():
    """Each Literal-typed option lists exactly what the library accepts (issue 19)."""
    from typing import get_args

    from revtool.app import export
    from revtool.cli import collect, common, coverage, evaluate, identify_pairs, learn, shield
    from revtool.cli import export as export_cli
    from revtool.core import distances
    from revtool.core.parallel import EXECUTORS
    from revtool.coverage import GOVERNORS, WORLDS
    from revtool.coverage.benchmark import CONTACTS
    from revtool.coverage.planner import PLANNERS
    from revtool.coverage.undo import UNDO_MODES
    from revtool.evaluation.from_logs import BANDS
    from revtool.logs.topicmap import ROS_DISTROS
    from revtool.pairs.params import DISTANCES, MODES
    from revtool.reversibility.params import PREDICTORS
    from revtool.shield.wrapper import PROBES, REPLACEMENTS
    from sim_logger.robot_style import STYLE_PATTERNS

    pairs = [
        (collect.Pattern, STYLE_PATTERNS), (common.ModelDistance, distances.MODEL_DISTANCES),
        (identify_pairs.PairDistance, DISTANCES), (identify_pairs.PairMode, MODES), (learn.Predictor, PREDICTORS),
        (evaluate.Band, BANDS),
        (export_cli.Format, export.FORMATS), (coverage.World, WORLDS), (coverage.Undo, UNDO_MODES), (coverage.Contact, CONTACTS),
        (coverage.Planner, PLANNERS), (common.RosDistro, ROS_DISTROS),
        (common.Executor, EXECUTORS), (shield.Replacement, REPLACEMENTS), (shield.Probe, PROBES),
    ]  # fmt: skip
    for alias, library in pairs:
        assert sorted(get_args(alias)) == sorted(library), alias
    assert coverage.GOVERNORS == GOVERNORS


def _options(command: str) -> dict[str, object]:
    import typer

    from revtool.cli import app

    group = typer.main.get_command(app)
    ctx = typer.Context(group)
    cmd = group.resolve_command(ctx, [command])[1]  # loads the command's module
    return {opt: p for p in cmd.params for opt in getattr(p, "opts", [])}


def test_fixed_choice_options_show_their_values_in_help(cli, monkeypatch):
    monkeypatch.setenv("COLUMNS", "400")  # typer's help box: one row per option
    for command, flag, values in [("collect", "--pattern", "pairs|model-pairs|continuous|random|teleop"),
                                  ("learn", "--distance", "euclidean|sqeuclidean|manhattan|scaled"),
                                  ("identify-pairs", "--mode", "auto|continuous|discrete"),
                                  ("export", "--format", "json|npz"), ("coverage", "--world", "sim|kinematic|model"),
                                  ("evaluate", "--bands", "auto|none|simulated|preloaded")]:  # fmt: skip
        code, out, _ = cli(command, "--help")
        assert code == 0 and values in out.replace(" ", ""), (command, flag)


def test_one_workers_flag_with_one_meaning():
    """Every command with --workers spells it -j and its help opens with the same meaning."""
    from revtool.cli import COMMANDS
    from revtool.cli.common import WORKERS_MEANING

    having = []
    for command in COMMANDS:
        opts = _options(command)
        if "--workers" in opts:
            having.append(command)
            param = opts["--workers"]
            assert "-j" in param.opts and param.help.startswith(WORKERS_MEANING + ". Jobs: "), command
        assert "-w" not in opts, command
    assert set(having) == {"collect", "inspect", "learn", "identify-pairs", "evaluate", "cycles", "coverage", "shield", "demo"}
