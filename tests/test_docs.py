"""Tests of README.md and docs/: the README's shape, links that land, names that exist, the
project's own words, and every number the pages quote from the report checked against
``reports/paper/results.json``.

A page quotes a result as ``31.66<!--results:PATH-->``: the number, then an HTML comment (hidden
when the page is rendered) with the path of the value in results.json, its keys joined by
``/`` (list items by index). ``PATH*100`` scales the value, and ``{PATH}/{PATH}`` (any
arithmetic on braced paths) combines values. The number must be the value rounded to the
digits written: ``31.66`` matches 31.664…, ``13268`` matches 13267.9, ``3.1e-8`` matches
3.11e-8.
"""

from __future__ import annotations

import ast
import importlib
import json
import operator
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"
DOCS = REPO / "docs"
RESULTS = REPO / "reports" / "paper" / "results.json"
QUICK_START = ('python -m pip install . && flnn-sym report',
               'python -m pip install ".[test]" && python -m pytest')
"""The README's two set-up commands; ``.ci/run`` runs the second one verbatim."""
TOPICS = ("paper.md", "report.md", "verification.md", "certified-design.md", "simulation.md",
          "embedded-c.md", "scenarios.md", "bad-input-and-caches.md")
"""One page per topic; docs/README.md indexes each."""
FORBIDDEN = re.compile(r"SPEC(?:\.md)?\b|\bthe issue\b|\bissue's\b|\bhelpers?\b|\baudit\w*|"
                       r"\bsessions?\b|\btasks?\b|/work/|\.\./shared", flags=re.IGNORECASE)
"""Words about how the software was made, and references to files outside the repository."""
REPO_ROOTS = ("flnn_sym/", "tests/", "reports/", "derivations/", "docs/", ".ci/")
QUOTE = re.compile(r"(?P<number>[−-]?\d[\d,]*(?:\.\d+)?(?:e[−-]?\d+)?)<!--results:(?P<expr>.*?)-->",
                   flags=re.DOTALL)


def pages() -> dict[str, str]:
    """README.md and every page of docs/, by path relative to the repository."""
    found = {"README.md": README.read_text(encoding="utf-8")}
    for page in sorted(DOCS.glob("*.md")):
        found[f"docs/{page.name}"] = page.read_text(encoding="utf-8")
    return found


def _prose(text: str) -> str:
    """``text`` without its fenced code blocks."""
    return re.sub(r"^```.*?^```", "", text, flags=re.MULTILINE | re.DOTALL)


# --------------------------------------------------------------------------- quoted numbers
def resolve(results: dict, path: str):
    """The value at ``path`` (keys joined by ``/``, list items by index) of ``results``."""
    value = results
    for key in path.strip().split("/"):
        if isinstance(value, list):
            value = value[int(key)]
        else:
            value = value[key]
    return value


_OPERATORS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
              ast.Div: operator.truediv, ast.USub: operator.neg}


def _arithmetic(node):
    if isinstance(node, ast.Expression):
        return _arithmetic(node.body)
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
        return float(node.value)
    if isinstance(node, ast.BinOp) and type(node.op) in _OPERATORS:
        return _OPERATORS[type(node.op)](_arithmetic(node.left), _arithmetic(node.right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _OPERATORS:
        return _OPERATORS[type(node.op)](_arithmetic(node.operand))
    raise ValueError(f"not arithmetic: {ast.dump(node)}")


def evaluate(results: dict, expr: str) -> float:
    """The value a quote's expression names: ``PATH``, ``PATH*k`` or arithmetic on
    ``{PATH}``."""
    expr = expr.strip()
    if "{" not in expr:
        path, _, factor = expr.partition("*")
        return float(resolve(results, path)) * (float(factor) if factor else 1.0)
    numeric = re.sub(r"\{([^}]*)\}", lambda m: repr(float(resolve(results, m.group(1)))), expr)
    return _arithmetic(ast.parse(numeric, mode="eval"))


def written_as(number: str, value: float) -> bool:
    """Whether ``number`` is ``value`` rounded to the digits ``number`` shows."""
    literal = number.replace("−", "-").replace(",", "")
    mantissa, _, exponent = literal.partition("e")
    decimals = len(mantissa.partition(".")[2])
    if exponent:
        shown, _, power = f"{value:.{decimals}e}".partition("e")
        return shown == mantissa and int(power) == int(exponent)
    return f"{value:.{decimals}f}" == literal


def quoted_numbers(text: str) -> list[tuple[str, str]]:
    """(number, expression) of every quote of a result in ``text``."""
    return [(m.group("number"), m.group("expr")) for m in QUOTE.finditer(text)]


def mismatches(text: str, results: dict) -> list[str]:
    """Every quote of ``text`` whose number is not the result it names, or that names none."""
    wrong = []
    for number, expr in quoted_numbers(text):
        try:
            value = evaluate(results, expr)
        except (KeyError, IndexError, ValueError, TypeError) as error:
            wrong.append(f"{number} <- {expr}: no such result ({error!r})")
            continue
        if not written_as(number, value):
            wrong.append(f"{number} <- {expr}: the result is {value!r}")
    return wrong


@pytest.fixture(scope="module")
def results() -> dict:
    return json.loads(RESULTS.read_text(encoding="utf-8"))


@pytest.mark.fast
@pytest.mark.parametrize("name", sorted(pages()))
def test_quoted_numbers_are_the_reports_results(name, results):
    """Each number a page quotes from the report is the value of results.json, to the digits
    written (run `flnn-sym report`, then correct the page, when this fails)."""
    wrong = mismatches(pages()[name], results)
    assert not wrong, f"{name}: " + "; ".join(wrong)


@pytest.mark.fast
def test_pages_on_results_quote_them():
    """The pages that report the default scenario's results quote them from results.json."""
    for name in ("verification.md", "simulation.md", "certified-design.md", "embedded-c.md"):
        assert len(quoted_numbers(pages()[f"docs/{name}"])) >= 5, name


@pytest.mark.fast
def test_the_quote_check_catches_a_wrong_number():
    results = {"a": {"b": [1.0, 31.664443], "c": 12.2335, "d": 0.054876}, "g": 0.04998}
    good = ("31.66<!--results:a/b/1--> 31.7<!--results:a/b/1--> 31.664443<!--results:a/b/1--> "
            "5.0<!--results:g*100--> % 223<!--results:{a/c}/{a/d}--> 3.166e1<!--results:a/b/1-->")
    assert mismatches(good, results) == [] and len(quoted_numbers(good)) == 6
    for wrong in ("31.67<!--results:a/b/1-->", "33<!--results:a/b/1-->",
                  "31.66<!--results:a/b/0-->", "31.66<!--results:a/missing-->",
                  "5.1<!--results:g*100-->", "224<!--results:{a/c}/{a/d}-->",
                  "3.167e1<!--results:a/b/1-->", "31.66<!--results:__import__('os')-->"):
        assert mismatches(wrong, results), wrong


# --------------------------------------------------------------------------- the README
@pytest.mark.fast
def test_readme_is_short_and_starts_with_the_two_commands():
    text = README.read_text(encoding="utf-8")
    lines = text.splitlines()
    assert len(lines) < 150, f"README.md has {len(lines)} lines"
    assert lines[0].startswith("# ") and lines[1] == ""
    assert lines[2:8] == ["## Quick start", "", "```sh", *QUICK_START, "```"], lines[2:8]


@pytest.mark.fast
def test_ci_runs_the_readmes_second_command():
    run = (REPO / ".ci" / "run").read_text(encoding="utf-8")
    assert QUICK_START[1] in run.splitlines()


@pytest.mark.fast
def test_readme_names_every_command():
    from flnn_sym.cli import build_parser

    table = README.read_text(encoding="utf-8").split("## Commands")[1]
    parser = build_parser()
    commands = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name in commands.choices:
        assert f"`flnn-sym {name}" in table, name


# --------------------------------------------------------------------------- every page
@pytest.mark.fast
def test_docs_index_lists_every_page():
    index = (DOCS / "README.md").read_text(encoding="utf-8")
    present = {p.name for p in DOCS.glob("*.md")} - {"README.md"}
    assert set(TOPICS) <= present, set(TOPICS) - present
    for name in present:
        assert f"]({name})" in index, f"docs/README.md does not link {name}"


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


@pytest.mark.fast
@pytest.mark.parametrize("name", sorted(pages()))
def test_links_land(name):
    """Every relative link points at a file of the repository (and an anchor at a heading of
    it); none points outside the repository."""
    text = _prose(pages()[name])
    here = (REPO / name).parent
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        assert not target.startswith(("/", "~", "file:")), f"{name}: {target}"
        if re.match(r"[a-z]+:", target):
            continue
        path, _, anchor = target.partition("#")
        file = (here / path).resolve() if path else REPO / name
        assert file.exists(), f"{name}: link to a missing file {target}"
        assert REPO in file.parents or file == REPO, f"{name}: {target} is outside the repository"
        if anchor and file.suffix == ".md":
            headings = re.findall(r"^#+ (.+)$", file.read_text(encoding="utf-8"), re.MULTILINE)
            assert anchor in {_slug(h) for h in headings}, f"{name}: no heading #{anchor}"


@pytest.mark.fast
@pytest.mark.parametrize("name", sorted(pages()))
def test_named_paths_exist(name):
    """A path of the repository named in code font (`flnn_sym/tune/tuned/`) exists."""
    for token in re.findall(r"`([^`\n]+)`", pages()[name]):
        word = token.split()[0] if token.split() else ""
        if word.startswith(REPO_ROOTS) and not re.search(r"[<>*{}]|DIR", word):
            assert (REPO / word).exists(), f"{name}: `{word}` does not exist"


@pytest.mark.parametrize("name", sorted(pages()))
def test_named_python_objects_exist(name):
    """Every ``flnn_sym.module.name`` in code font is importable (a renamed function shows up
    here instead of in a reader's traceback)."""
    for dotted in sorted(set(re.findall(r"`(flnn_sym(?:\.\w+)+)`", pages()[name]))):
        parts = dotted.split(".")
        for split in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:split]))
            except ModuleNotFoundError:
                continue
            for attribute in parts[split:]:
                assert hasattr(obj, attribute), f"{name}: `{dotted}` does not exist"
                obj = getattr(obj, attribute)
            break


@pytest.mark.fast
@pytest.mark.parametrize("name", sorted(pages()))
def test_pages_speak_of_the_project(name):
    """No page says how the software was made or cites a file outside the repository."""
    found = sorted({m.group(0) for m in FORBIDDEN.finditer(pages()[name])})
    assert not found, f"{name}: {found}"


@pytest.mark.fast
def test_forbidden_words_are_caught():
    for text in ("as SPEC.md says", "the issue's goal", "a helper session", "the audit's point",
                 "see /work/shared/paper", "the task"):
        assert FORBIDDEN.search(text), text
    assert not FORBIDDEN.search("the specification of the scenario, its sessile arm")


@pytest.mark.fast
@pytest.mark.parametrize("name", sorted(pages()))
def test_named_commands_and_options_exist(name):
    """Every `flnn-sym COMMAND --option` in code font is a command and an option of it, and
    every `flnn-sym bench --only NAME` a bench entry."""
    import argparse

    from benchmarks.bench import BENCHES
    from flnn_sym.cli import build_parser

    def subparsers(parser):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                return action.choices
        return {}

    top = build_parser()
    for span in re.findall(r"`(flnn-sym(?: [^`\n]*)?)`", pages()[name]):
        words = span.split()[1:]
        parser, path = top, []
        while words and words[0] in subparsers(parser):
            parser = subparsers(parser)[words[0]]
            path.append(words.pop(0))
        options = {s for a in parser._actions for s in a.option_strings}
        for word in words:
            option = word.strip("[]").split("=")[0]
            if option.startswith("--"):
                assert option in options, f"{name}: `{span}`: no option {option}"
        if path == ["bench"] and "--only" in words:
            entry = words[words.index("--only") + 1]
            assert entry.isupper() or entry in BENCHES, f"{name}: no bench entry {entry}"
