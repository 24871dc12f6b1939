"""The examples of the README and the FMU, bench, model, report, reference and guarantees
pages run and print what their pages show."""

import pytest
from doc_examples import ROOT, check_page, group_pages

PAGES = group_pages("start")


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(ROOT).as_posix() for p in PAGES])
def test_page_examples_run_and_print_what_the_page_shows(page, docs_sybil, docs_dist, tmp_path):
    check_page(page, docs_sybil, docs_dist, tmp_path)
