"""The examples of the other-tools, calibration and development pages
run and print what their pages show."""

import pytest
from doc_examples import ROOT, check_page, group_pages

PAGES = group_pages("tools")


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(ROOT).as_posix() for p in PAGES])
def test_page_examples_run_and_print_what_the_page_shows(page, docs_sybil, docs_dist, tmp_path):
    check_page(page, docs_sybil, docs_dist, tmp_path)
