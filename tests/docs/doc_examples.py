"""Run the examples of README.md and docs/*.md with Sybil, in a scratch copy of the project.

Three kinds of fenced block are examples:

- ```` ```console ````: lines starting with `$ ` are commands (a trailing `\\` continues one
  on the next line, a here-document `<<'EOF'` up to its `EOF`); the lines after a command,
  up to the next `$ `, are its expected output
  (stdout and stderr together, as a terminal shows them). Numbers are compared within
  `rtol` (default 1e-3) and `atol` (default 0), which the fence may set:
  ```` ```console rtol=0.05 ````. `...` alone on a line stands for any number of lines,
  within a line for any text. A command must exit with status 0.
- ```` ```bash ````: the block is one bash script (`set -e`); it must exit with status 0.
- ```` ```python ````: executed in the page's namespace (Sybil's Python parser; `>>>` lines
  are doctests with ELLIPSIS and NORMALIZE_WHITESPACE).

Every page runs in its own temporary directory holding a copy of the project's data files
(every tracked file except Python sources, so `ssp/parameters/...` and `tests/c_host/...`
resolve as in a clone) and, for every page but the README, a copy of the session's built
`dist/`. `sma-cosim` is `python3 -m harness.cli` with the working tree on PYTHONPATH, so the
examples check this tree's code, not an installed copy. `<!-- skip: next "reason" -->`
(Sybil's skip directive) skips the next block, with its reason in the test report.
"""

from __future__ import annotations

import doctest
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from sybil import Document, Example, Region, Sybil
from sybil.example import SybilFailure
from sybil.parsers.markdown import PythonCodeBlockParser, SkipParser
from sybil.parsers.markdown.lexers import FencedCodeBlockLexer

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
# The pages in three test files of about equal cost (pytest-xdist gives each file to one
# worker: `--dist loadfile`); a test checks that every page is in exactly one group.
PAGE_GROUPS = {
    "start": [
        "README.md",
        "docs/index.md",
        "docs/fmus.md",
        "docs/bench.md",
        "docs/model.md",
        "docs/report.md",
        "docs/references.md",
        "docs/guarantees.md",
    ],
    "loops": ["docs/controllers.md", "docs/loops.md", "docs/sweeps.md", "docs/actuator.md"],
    "tools": [
        "docs/interop.md",
        "docs/calibration.md",
        "docs/development.md",
    ],
}
# caches that Python and the tools keep in the tree whoever runs them
_CACHES = ("__pycache__/", ".pytest_cache/", ".ruff_cache/", ".hypothesis/")
DEFAULT_RTOL = 1e-3
COMMAND_TIMEOUT = 600  # s: a hung example fails instead of hanging the suite

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_HEREDOC = re.compile(r"<<-?\s*'?(\w+)'?")


# -- output comparison ---------------------------------------------------------------------


def _line_pattern(expected: str) -> tuple[re.Pattern, list[float]]:
    """A regex for one expected line: numbers become groups (compared with a tolerance),
    runs of whitespace match any whitespace, `...` any text."""
    pattern, numbers, pos = [], [], 0
    text = " ".join(expected.split())
    for match in re.finditer(rf"\.\.\.|{_NUMBER}| ", text):
        pattern.append(re.escape(text[pos : match.start()]))
        token = match.group()
        if token == "...":
            pattern.append(".*?")
        elif token == " ":
            pattern.append(r"\s+")
        else:
            pattern.append(f"({_NUMBER})")
            numbers.append(float(token))
        pos = match.end()
    pattern.append(re.escape(text[pos:]))
    return re.compile("".join(pattern)), numbers


def line_matches(expected: str, actual: str, rtol: float, atol: float) -> bool:
    pattern, numbers = _line_pattern(expected)
    match = pattern.fullmatch(actual.strip())
    if match is None:
        return False
    return all(
        abs(float(got) - want) <= atol + rtol * abs(want)
        for got, want in zip(match.groups(), numbers, strict=True)
    )


def output_matches(expected: list[str], actual: list[str], rtol: float, atol: float) -> bool:
    """Line by line; an expected `...` line matches any run of actual lines."""
    if not expected:
        return not actual
    if expected[0].strip() == "...":
        return any(
            output_matches(expected[1:], actual[skip:], rtol, atol)
            for skip in range(len(actual) + 1)
        )
    return (
        bool(actual)
        and line_matches(expected[0], actual[0], rtol, atol)
        and output_matches(expected[1:], actual[1:], rtol, atol)
    )


def _lines(text: str) -> list[str]:
    lines = [line.rstrip() for line in text.splitlines()]
    while lines and not lines[-1]:
        lines.pop()
    return lines


# -- the shell: one environment per page ---------------------------------------------------


@dataclass
class Shell:
    """Where a page's commands run and what they cost."""

    cwd: Path
    env: dict[str, str]
    cpu_s: float = 0.0
    commands: list[str] = field(default_factory=list)

    def run(self, script: str) -> subprocess.CompletedProcess:
        before = os.times()
        result = subprocess.run(
            ["bash", "-e", "-c", script],
            cwd=self.cwd,
            env=self.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            timeout=COMMAND_TIMEOUT,
        )
        after = os.times()
        self.cpu_s += (after.children_user - before.children_user) + (
            after.children_system - before.children_system
        )
        self.commands.append(script)
        return result


def make_workspace(path: Path, dist: Path | None) -> Shell:
    """A scratch project: the tracked data files (no Python: the code comes from PYTHONPATH),
    the session's `dist/` if given, and `sma-cosim` on PATH running this working tree."""
    tracked = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split("\0")
    for name in filter(None, tracked):
        source = ROOT / name
        if source.suffix == ".py" or not source.is_file():
            continue
        target = path / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source, target)
    if dist is not None:
        shutil.copytree(dist, path / "dist", symlinks=False)
    bin_dir = path / ".bin"
    bin_dir.mkdir()
    wrapper = bin_dir / "sma-cosim"
    wrapper.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m harness.cli "$@"\n')
    wrapper.chmod(0o755)
    env = dict(os.environ)
    env["PATH"] = f"{bin_dir}{os.pathsep}{Path(sys.executable).parent}{os.pathsep}{env['PATH']}"
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    env["MPLBACKEND"] = "Agg"
    env.pop("PYTEST_CURRENT_TEST", None)
    return Shell(path, env)


# -- parsers -------------------------------------------------------------------------------


@dataclass
class ConsoleBlock:
    commands: list[tuple[str, list[str]]]  # (command, expected output lines)
    rtol: float = DEFAULT_RTOL
    atol: float = 0.0


def parse_console(source: str, options: dict[str, str]) -> ConsoleBlock:
    commands: list[tuple[str, list[str]]] = []
    lines = source.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.startswith("$ "):
            if commands:
                commands[-1][1].append(line)
            elif line.strip():
                raise ValueError(f"console block: output before the first `$ ` line: {line!r}")
            i += 1
            continue
        command = [line[2:]]
        while command[-1].endswith("\\") and i + 1 < len(lines):
            i += 1
            command.append(lines[i])
        heredoc = _HEREDOC.search(command[-1])
        if heredoc:  # the here-document's lines, up to its delimiter, belong to the command
            while i + 1 < len(lines) and command[-1] != heredoc.group(1):
                i += 1
                command.append(lines[i])
        commands.append(("\n".join(command), []))
        i += 1
    if not commands:
        raise ValueError("console block without a `$ ` command")
    return ConsoleBlock(
        [(c, _lines("\n".join(out))) for c, out in commands],
        rtol=float(options.get("rtol", DEFAULT_RTOL)),
        atol=float(options.get("atol", 0.0)),
    )


def _shell(example: Example) -> Shell:
    return example.namespace["shell"]


def evaluate_console(example: Example) -> str | None:
    block: ConsoleBlock = example.parsed
    shell = _shell(example)
    for command, expected in block.commands:
        result = shell.run(command)
        actual = _lines(result.stdout)
        if result.returncode != 0:
            return f"$ {command}\nexited with status {result.returncode}:\n{result.stdout}"
        if not output_matches(expected, actual, block.rtol, block.atol):
            return (
                f"$ {command}\noutput differs (rtol {block.rtol:g}, atol {block.atol:g})\n"
                "expected:\n" + "\n".join(expected) + "\ngot:\n" + "\n".join(actual)
            )
    return None


def evaluate_bash(example: Example) -> str | None:
    result = _shell(example).run(str(example.parsed))
    if result.returncode != 0:
        return f"bash block exited with status {result.returncode}:\n{result.stdout}"
    return None


class ShellBlockParser:
    """```console [rtol=R] [atol=A]``` and ```bash``` fenced blocks."""

    def __init__(self) -> None:
        self.lexer = FencedCodeBlockLexer(
            language=r"(?:console|bash)(?:[ \t]+[^\n]*)?",
            mapping={"language": "info", "source": "source"},
        )

    def __call__(self, document: Document):
        for region in self.lexer(document):
            language, *rest = region.lexemes["info"].split()
            options = dict(item.split("=", 1) for item in rest)
            source = region.lexemes["source"]
            if language == "console":
                parsed, evaluator = parse_console(str(source), options), evaluate_console
            else:
                parsed, evaluator = source, evaluate_bash
            yield Region(region.start, region.end, parsed, evaluator)


# -- Sybil ---------------------------------------------------------------------------------


def make_sybil() -> Sybil:
    return Sybil(
        parsers=[
            SkipParser(),
            ShellBlockParser(),
            PythonCodeBlockParser(
                doctest_optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
            ),
        ],
        path=str(ROOT),
        patterns=["README.md", "docs/*.md"],
    )


@dataclass
class PageRun:
    examples: int = 0
    skipped: list[tuple[int, str]] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    cpu_s: float = 0.0
    wall_s: float = 0.0


def run_page(page: Path, shell: Shell, sybil: Sybil | None = None) -> PageRun:
    """Evaluate every example of `page` in order, in `shell`'s directory; go on after a
    failure so one run names every broken example."""
    from unittest import SkipTest

    sybil = sybil or make_sybil()
    document = sybil.parse(page)
    document.namespace["shell"] = shell
    outcome = PageRun()
    start_wall, start_cpu = time.perf_counter(), time.process_time()
    here = Path.cwd()
    os.chdir(shell.cwd)
    try:
        for example in document.examples():
            outcome.examples += 1
            try:
                example.evaluate()
            except SkipTest as skip:
                outcome.skipped.append((example.line, str(skip)))
            except SybilFailure as failure:
                outcome.failures.append(str(failure))
            except Exception as error:  # a Python example's own exception is its failure
                outcome.failures.append(
                    f"Example at {page}, line {example.line}, column {example.column} "
                    f"raised {error!r}"
                )
    finally:
        os.chdir(here)
    outcome.wall_s = time.perf_counter() - start_wall
    outcome.cpu_s = time.process_time() - start_cpu + shell.cpu_s
    return outcome


def skip_directives(page: Path) -> list[tuple[int, str]]:
    """(line, reason) of every `<!-- skip: next "..." -->` on a page."""
    found = []
    for number, line in enumerate(page.read_text().splitlines(), 1):
        match = re.match(r"\s*<!--\s*skip:\s*(\w+)\s*(.*?)\s*-->", line)  # as Sybil reads it
        if match:
            found.append((number, match.group(2).strip("\"'")))
    return found


def repository_status() -> list[str]:
    """Changed, untracked and ignored files of the repository (so `results/` or `dist/`
    written by an example would show too), less the caches."""
    lines = subprocess.run(
        ["git", "status", "--porcelain", "--ignored", "--untracked-files=all"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.splitlines()
    return [line for line in lines if not any(cache in line for cache in _CACHES)]


def check_page(page: Path, sybil: Sybil, dist: Path, tmp_path: Path) -> None:
    """Run a page's examples in a scratch project; fail naming every broken example, or
    if the repository changed. The README starts from nothing, as a new user does (its
    `sma-cosim build` makes dist/); the other pages get a copy of the session's `dist/`."""
    shell = make_workspace(tmp_path, None if page.name == "README.md" else dist)
    before = repository_status()
    outcome = run_page(page, shell, sybil)
    print(
        f"{page.name}: {outcome.examples} examples, {len(outcome.skipped)} skipped, "
        f"CPU {outcome.cpu_s:.1f} s, wall {outcome.wall_s:.1f} s"
    )
    assert not outcome.failures, "\n\n".join(outcome.failures)
    assert repository_status() == before, "an example wrote into the repository"


def group_pages(group: str) -> list[Path]:
    return [ROOT / name for name in PAGE_GROUPS[group]]
