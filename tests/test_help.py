"""Help that reads well (issue 30 item 4), per command: one-sentence summaries in
``revtool --help``; piped help not hard-wrapped (one line per paragraph); on a terminal the
terminal's width; examples never wrapped inside a command; no ``<bool>`` metavar on flags;
every bad option value — fixed or registry-backed — exits 2 with click's "Invalid value for
'--x'" message listing the valid values."""

from __future__ import annotations

import inspect
import re

import pytest

from revtool.cli import COMMANDS, command_doc, first_sentence, split_examples

NAMES = list(COMMANDS)


def _examples(name: str) -> list[str]:
    """The example command lines of a command's docstring."""
    _, examples = split_examples(command_doc(COMMANDS[name]))
    return [line.strip() for line in examples.splitlines() if line.strip().startswith("revtool ")]


def _paragraphs(name: str) -> list[str]:
    """The prose paragraphs of a command's description, each joined into one line."""
    body, _ = split_examples(command_doc(COMMANDS[name]))
    return [" ".join(p.split()) for p in inspect.cleandoc(body).split("\n\n") if p and not p.startswith((" ", "\b"))]


def test_revtool_help_lists_each_command_with_one_sentence_on_one_line(cli):
    code, out, _ = cli("--help")
    assert code == 0
    for name in NAMES:
        lines = [line for line in out.splitlines() if re.match(rf"^\s+{re.escape(name)}\s{{2,}}\S", line)]
        assert len(lines) == 1, (name, out)
        summary = lines[0].split(None, 1)[1].strip()
        assert summary == first_sentence(command_doc(COMMANDS[name])), name
        assert summary.endswith(".") and first_sentence(summary) == summary  # one whole sentence
        assert len(summary) <= 160, summary


@pytest.mark.parametrize("name", NAMES)
def test_piped_help_is_not_hard_wrapped_and_keeps_examples_whole(cli, name):
    code, out, _ = cli(name, "--help")  # the test's stdout is not a terminal: the piped form
    assert code == 0
    assert "<bool>" not in out
    lines = out.splitlines()
    for para in _paragraphs(name):
        assert para in lines or "  " + para in lines, (name, para)  # the paragraph is one line
    examples = _examples(name)
    assert examples, f"{name}: no examples"
    for ex in examples:
        assert "  " + ex in lines, (name, ex)
    after = out[out.index("Examples:"):].splitlines()
    for i, line in enumerate(after):  # no command continues on the next line
        if line.strip().startswith("revtool "):
            assert i + 1 == len(after) or not after[i + 1].strip().startswith("-"), (name, line)


@pytest.mark.parametrize("name", NAMES)
def test_terminal_help_uses_the_terminals_width_and_keeps_examples_whole(cli, name, monkeypatch):
    import revtool.cli

    monkeypatch.setattr(revtool.cli, "_piped", lambda: False)
    monkeypatch.setenv("COLUMNS", "100")
    code, out, _ = cli(name, "--help")
    assert code == 0
    assert "<bool>" not in out and "╭─ Options" in out
    plain = re.sub(r"\x1b\[[0-9;]*m", "", out)
    examples = _examples(name)
    lines = plain.splitlines()
    for ex in examples:
        assert any(line.strip() == ex for line in lines), (name, ex)  # printed whole, never re-wrapped
    others = [line for line in lines if line.strip() not in examples]
    assert max(len(line.rstrip()) for line in others) <= 100
    # the description is reflowed to the width, not kept at the docstring's line breaks
    first = _paragraphs(name)[0]
    if len(first) < 90:
        assert any(line.strip() == first for line in lines), (name, first)


@pytest.mark.parametrize("name", NAMES)
def test_every_named_value_option_refuses_a_bad_value_with_exit_2(cli, name):
    """issue 26 item 5 (the CLI-validation work), checked per command here too."""
    from test_hostile_cli_round2 import _choices, _command, one_error_line

    for param in _command(name).params:
        choices = _choices(param)
        if choices is None or not getattr(param, "opts", None):
            continue
        code, _, err = cli(name, param.opts[0], "no-such-value")
        line = one_error_line(code, err, expect=2)
        shown = " / ".join(f"'{o}'" for o in param.opts)
        assert line.startswith(f"error: Invalid value for {shown}: "), line
        assert all(repr(c) in line for c in choices), (name, param.opts[0], line)


def test_first_sentence_keeps_abbreviations():
    assert first_sentence("A run (App. B test 3, Fig. 4.4, e.g. 5). More.") == "A run (App. B test 3, Fig. 4.4, e.g. 5)."
    assert first_sentence("One\nline. Two.") == "One line."
