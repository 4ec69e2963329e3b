"""The command's help: every option of every subcommand says what it does,
and what it is when not given (its default, shown in --help)."""

import argparse

import pytest

from gplvm_ik.cli import build_parser


def _subcommands():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sorted(sub.choices.items())


def _options(parser):
    """(action, its help as --help shows it) for every option but --help."""
    formatter = parser._get_formatter()
    return [(a, formatter._expand_help(a) if a.help else "") for a in parser._actions
            if a.option_strings and not isinstance(a, argparse._HelpAction)]


def _in_a_required_choice(parser, action) -> bool:
    return any(action in g._group_actions for g in parser._mutually_exclusive_groups if g.required)


SUBCOMMANDS = _subcommands()


def test_the_walk_sees_every_subcommand_and_their_options():
    assert [name for name, _ in SUBCOMMANDS] == sorted(["demo", "train", "select", "solve", "evaluate", "batch",
                                                        "pose"])
    assert sum(len(_options(p)) for _, p in SUBCOMMANDS) > 80


@pytest.mark.parametrize("name, parser", SUBCOMMANDS, ids=[n for n, _ in SUBCOMMANDS])
def test_every_option_has_help_and_shows_its_default(name, parser):
    for action, text in _options(parser):
        option = f"{name} {action.option_strings[0]}"
        assert text.strip(), f"{option} has no help"
        if action.nargs == 0 or action.required or _in_a_required_choice(parser, action):
            continue  # a flag (off unless given), or one that must be given
        if action.default is None:
            assert "default" in text, f"{option}: its help does not say what happens without it: {text!r}"
        else:
            assert f"default {action.default}" in text, f"{option} does not show its default {action.default!r}: " \
                                                         f"{text!r}"


@pytest.mark.parametrize("option", ["--latent-dim", "--max-iters", "--seed", "--max-train-frames", "--model",
                                    "--quiet"])
def test_the_options_the_issue_found_bare_are_explained(option):
    for name, parser in SUBCOMMANDS:
        for action, text in _options(parser):
            if option in action.option_strings:
                assert len(text) > 20, f"{name} {option}: {text!r}"


def test_help_prints_the_defaults():
    text = dict(SUBCOMMANDS)["train"].format_help()
    assert "(default 300)" in " ".join(text.split())  # --max-iters, as shown
    assert "(default 2, the paper's)" in " ".join(text.split())  # --latent-dim
