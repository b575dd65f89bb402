"""Every ``virtual-lab …`` command the README and docs/*.md show is checked against the real
command line (issue 13 item 20), so the docs cannot drift from the behaviour:

* a synopsis (placeholders such as ``FILE`` or ``DIR``, ``[optional]`` parts, ``a|b`` choices,
  ``…``) must name an existing subcommand, and every ``--option`` in it must be an option of that
  subcommand (with the choices shown, when it lists them);
* a concrete example (no placeholder) must parse with the real parser; the cheap ones run (in a
  scratch folder) and must exit 0; the others are listed in :data:`NOT_RUN` with the reason, so a
  new example is either run or explicitly marked.

The README's ``curve`` and ``contact`` examples are also compared with their printed output line
by line in tests/integration/test_cli_curve.py.
"""

from __future__ import annotations

import argparse
import re
import shlex
from pathlib import Path

import pytest

from virtual_lab.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: concrete examples not run here, with the reason (a prefix of the example is enough)
NOT_RUN = {
    "virtual-lab study": "a study takes minutes; tests/unit/studies run tiny configurations",
    "virtual-lab reduce run.h5": "needs a run file; tests/unit/reduction/test_reduction_cli.py reduces them",
    "virtual-lab run protocols/tti_1966_repetitive.protocol":
        "the main job (about ten seconds with its report); tests/integration/test_run.py runs short protocols",
}
#: examples the docs give as *not* (yet) available: they must indeed fail to parse
NOT_AVAILABLE = {
    "virtual-lab curve --array dem": "docs/dem.md 'Not done': the DEM specimen through `curve`",
}
#: commands cheap enough to run for every example (read-only, a second or less)
RUN = ("curve", "contact", "protocol show", "demo", "--help", "--version")

PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_-]*(\.[a-z0-9]+)?$|^[A-Z]+-OPTIONS$|…|\.\.\.|<[A-Za-z][A-Za-z0-9_-]*>")


def _blocks(text: str):
    """Command lines of fenced code blocks (``$ `` prompts and ``\\`` continuations handled)."""
    for block in re.findall(r"^```[a-z]*\n(.*?)^```", text, re.S | re.M):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.strip().removeprefix("$ ")
            at = line.find("virtual-lab ")
            if at == 0 or (at > 0 and line[:at].rstrip().endswith("&&")):
                yield line[at:]


def _spans(text: str):
    """Inline code spans that start with ``virtual-lab``."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    for span in re.findall(r"`(virtual-lab(?: [^`]*)?)`", text):  # not the messages "virtual-lab: error: ..."
        yield span.replace("\\|", "|")


def examples():
    found = []
    for path in DOCS:
        text = path.read_text(encoding="utf-8")
        for example in [*_blocks(text), *_spans(text)]:
            example = " ".join(example.split())
            if example not in [e for _, e in found]:
                found.append((path.relative_to(ROOT).as_posix(), example))
    return found


EXAMPLES = examples()


def _tokens(example: str) -> list[str]:
    return shlex.split(example.split(" && ")[0])[1:]


def is_synopsis(example: str) -> bool:
    text = example.split(" && ")[0]
    return any(c in text for c in "[]|…") or any(PLACEHOLDER.search(t) for t in _tokens(example))


def _subcommand(tokens: list[str]):
    """(the parser of the subcommand the tokens name, its name, the rest of the tokens)."""
    parser, names = build_parser(), []
    while tokens:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs or tokens[0] not in subs[0].choices:
            break
        parser = subs[0].choices[tokens[0]]
        names.append(tokens.pop(0))
    return parser, " ".join(names), tokens


def test_the_docs_show_examples_of_every_command():
    named = {_subcommand(_tokens(e))[1] for _, e in EXAMPLES}
    assert {"run", "record", "plot", "reduce", "report", "study", "demo", "curve", "contact", "protocol show",
            "packing make"} <= named, named


@pytest.mark.parametrize("where, example", EXAMPLES, ids=[e[:60] for _, e in EXAMPLES])
def test_docs_example(where, example, tmp_path, monkeypatch, capsys):
    tokens = _tokens(example)
    parser, name, rest = _subcommand(list(tokens))
    first = rest[0] if rest else ""
    if not tokens:
        return  # the program's name
    if not name and first not in ("--help", "--version", "COMMAND"):
        pytest.fail(f"{where}: `{example}` names no subcommand of virtual-lab")
    if not rest:
        return  # a command named in the text (``virtual-lab reduce``): it exists
    if any(example.startswith(prefix) for prefix in NOT_AVAILABLE):
        with pytest.raises(SystemExit):
            build_parser().parse_args([t for t in tokens if not PLACEHOLDER.search(t) and t not in "[]"])
        return
    if is_synopsis(example):
        options = {s: a for a in parser._actions for s in a.option_strings}
        words = re.findall(r"(--[a-z][a-z0-9-]*)(?:[ =]([a-z0-9|-]+\|[a-z0-9|-]+))?", example.split(" && ")[0])
        for option, choices in words:
            assert option in options, f"{where}: `{example}`: virtual-lab {name} has no option {option}"
            if choices and options[option].choices:
                shown = set(choices.split("|"))
                assert shown <= set(options[option].choices), f"{where}: `{example}`: {option} {choices}"
        return
    try:
        build_parser().parse_args(tokens)
    except SystemExit as exc:
        if exc.code != 0:
            pytest.fail(f"{where}: `{example}` does not parse: {capsys.readouterr().err.strip()}")
        return  # --help, --version
    reason = next((why for prefix, why in NOT_RUN.items() if example.startswith(prefix)), None)
    if reason is not None:
        pytest.skip(f"not run: {reason}")
    assert name in RUN or first in RUN, f"{where}: `{example}`: run it here (RUN) or say why not (NOT_RUN)"
    monkeypatch.chdir(ROOT if name in ("curve", "contact", "protocol show") else tmp_path)
    assert main(tokens) == 0, capsys.readouterr().err


def _leaf_parsers(parser=None, name=""):
    parser = parser or build_parser()
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield name, parser
        return
    for sub, child in subs[0].choices.items():
        yield from _leaf_parsers(child, f"{name} {sub}".strip())


def test_the_readme_says_which_commands_take_format():
    """The README used to say every command takes ``--format table|csv|json``; it names them now,
    with their choices, and the parser must agree (and give --format to no other command)."""
    text = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    claim = text[text.index("The commands that print results take `--format`:"):text.index("Bad input gives")]
    said = {}
    for names, choices in re.findall(r"((?:`[a-z ]+`(?:, | and )?)+) `([a-z|]+)`", claim):
        for name in re.findall(r"`([a-z ]+)`", names):
            said[name] = tuple(choices.split("|"))
    actual = {name: next(a.choices for a in p._actions if "--format" in a.option_strings)
              for name, p in _leaf_parsers() if any("--format" in a.option_strings for a in p._actions)}
    assert {k: tuple(v) for k, v in actual.items()} == said


def test_every_command_that_writes_takes_overwrite():
    """docs/reliability.md "Output files": one policy, so every --out has its --overwrite."""
    for name, parser in _leaf_parsers():
        opts = {s for a in parser._actions for s in a.option_strings}
        if "--out" in opts:
            assert "--overwrite" in opts, name
