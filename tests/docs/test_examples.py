"""Every example of README.md and docs/*.md runs, and prints what its page shows."""

import subprocess

import pytest
from doc_examples import PAGES, ROOT, make_workspace, run_page, skip_directives

MAX_SKIPS = 7


# caches that Python and the tools keep in the tree whoever runs them
_CACHES = ("__pycache__/", ".pytest_cache/", ".ruff_cache/", ".hypothesis/")


def _status() -> list[str]:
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


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(ROOT).as_posix() for p in PAGES])
def test_page_examples_run_and_print_what_the_page_shows(page, docs_sybil, docs_dist, tmp_path):
    # the README starts from nothing, as a new user does: its `sma-cosim build` makes dist/
    dist = None if page.name == "README.md" else docs_dist
    shell = make_workspace(tmp_path, dist)
    before = _status()
    outcome = run_page(page, shell, docs_sybil)
    print(
        f"{page.name}: {outcome.examples} examples, {len(outcome.skipped)} skipped, "
        f"CPU {outcome.cpu_s:.1f} s, wall {outcome.wall_s:.1f} s"
    )
    assert not outcome.failures, "\n\n".join(outcome.failures)
    assert _status() == before, "an example wrote into the repository"


SKIPS = [(page, line, reason) for page in PAGES for line, reason in skip_directives(page)]


@pytest.mark.parametrize(
    ("page", "line", "reason"),
    SKIPS,
    ids=[f"{p.relative_to(ROOT).as_posix()}:{n}" for p, n, _ in SKIPS],
)
def test_skipped_example(page, line, reason):
    """One visible skip per block that cannot run here, with the page's reason."""
    assert reason, f"{page.name}, line {line}: a skip needs a reason"
    pytest.skip(f"{page.relative_to(ROOT)}:{line}: {reason}")


def test_few_examples_are_skipped():
    assert len(SKIPS) <= MAX_SKIPS, [f"{p.name}:{n}" for p, n, _ in SKIPS]
