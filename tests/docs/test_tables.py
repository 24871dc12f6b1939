"""The pages' generated tables are the code's: each FMU's variable table on its guide page,
the loop catalogue in the README. Regenerate with `python3 tests/docs/generated_tables.py`."""

from generated_tables import ROOT, VARIABLE_TABLE_PAGES, all_tables, catalogue_table


def test_every_fmu_variable_table_on_its_guide_page_matches_the_declarations():
    tables = all_tables()
    assert set(tables) == set(VARIABLE_TABLE_PAGES), "a new FMU needs a page in the guide"
    for identifier, table in tables.items():
        page = VARIABLE_TABLE_PAGES[identifier]
        assert table in (ROOT / page).read_text(), (
            f"{page}: the variable table of {identifier} is stale: "
            "python3 tests/docs/generated_tables.py"
        )


def test_the_readme_loop_catalogue_matches_harness_catalogue():
    assert catalogue_table() in (ROOT / "README.md").read_text(), (
        "README.md: the loop catalogue is stale: python3 tests/docs/generated_tables.py"
    )


def test_the_readme_is_short():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 250
