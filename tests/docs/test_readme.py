"""The README stays true: its interface tables are the code's, its commands are CI's."""

from pathlib import Path

from harness.build.variable_tables import all_tables

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()


def test_readme_variable_tables_match_the_declarations():
    for identifier, table in all_tables().items():
        assert table in README, (
            f"README table of {identifier} is stale: python3 -m harness.build.variable_tables"
        )


def test_ci_runs_the_readme_test_command():
    command = 'python3 -m pip install -e ".[test]" && python3 -m pytest'
    assert command in README
    assert command in (ROOT / ".ci" / "run").read_text()
