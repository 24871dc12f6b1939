"""Every page's examples are run (test_examples_*.py); the blocks that cannot run are few,
each a visible skip with its reason."""

import pytest
from doc_examples import PAGE_GROUPS, PAGES, ROOT, skip_directives

#: the set-up commands, the quick report (run by a session fixture), NARMA-L2 training,
#: regenerating every reference, and the calibration page's five recipes of its shipped
#: sets (5-12 minutes each): a new skip has to be argued for here
MAX_SKIPS = 9
SKIPS = [(page, line, reason) for page in PAGES for line, reason in skip_directives(page)]


def test_every_page_is_run_by_exactly_one_test_file():
    grouped = [name for names in PAGE_GROUPS.values() for name in names]
    assert sorted(grouped) == sorted(p.relative_to(ROOT).as_posix() for p in PAGES)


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
