"""The example machinery fails on a broken example: a page that lies makes the suite fail."""

import re
import textwrap

import pytest
from doc_examples import PAGES, line_matches, make_workspace, output_matches, run_page

GOOD = """\
# A page

```console
$ echo "strain 2.6775 % after 3 s"
strain 2.6775 % after 3 s
$ printf 'a\\nb\\nc\\nd\\n'
a
...
d
$ python3 - <<'END'
print(6 * 7)
END
42
```

```bash
test "$(python3 -c 'print(6 * 7)')" = 42
```

```python
total = sum(range(4))
```

```python
>>> total
6
```
"""

# kind: (text of GOOD, what breaks it)
BROKEN = {
    "wrong output": ("strain 2.6775 % after", "strain 2.69 % after"),
    "failing command": ("= 42", "= 43"),
    "wrong here-document output": ("print(6 * 7)", "print(6 * 8)"),
    "python error": ("sum(range(4))", "sum(range(4)) / 0"),
    "doctest mismatch": (">>> total\n6", ">>> total\n7"),
}


def _run(tmp_path, text):
    page = tmp_path / "page.md"
    page.write_text(text)
    work = tmp_path / "work"
    work.mkdir()
    return run_page(page, make_workspace(work, None))


def test_a_correct_page_passes(tmp_path):
    outcome = _run(tmp_path, GOOD)
    assert outcome.examples == 4
    assert not outcome.failures


@pytest.mark.parametrize("kind", BROKEN)
def test_a_broken_example_fails(tmp_path, kind):
    old, new = BROKEN[kind]
    assert old in GOOD
    broken = GOOD.replace(old, new, 1)
    before = broken[: broken.index(new)].splitlines()
    fence = max(n for n, text in enumerate(before, 1) if text.startswith("```"))
    outcome = _run(tmp_path, broken)
    assert outcome.failures, f"{kind}: the broken example passed"
    # the first failure names the block that holds the change (its fence's line) or, for
    # a doctest, the changed line itself
    changed = len(before) + 1
    assert any(f"line {n}," in outcome.failures[0] for n in (fence, changed)), outcome.failures[0]


def test_numbers_match_within_the_stated_tolerance():
    assert line_matches("worst by 0.1931 at t = 50.6 s", "worst by 0.19312 at t = 50.6 s", 1e-3, 0)
    assert not line_matches(
        "worst by 0.1931 at t = 50.6 s", "worst by 0.1951 at t = 50.6 s", 1e-3, 0
    )
    assert line_matches("wall 1.66 s", "wall   2.10 s", 0.5, 0)
    assert line_matches("strain_pi_ki55 ... s", "strain_pi_ki55 took 3.2 s", 1e-3, 0)
    assert not line_matches("strain_pi_ki55", "strain_pi_ki56", 1e-3, 0)
    assert output_matches(["a", "...", "d"], ["a", "b", "c", "d"], 1e-3, 0)
    assert not output_matches(["a", "d"], ["a", "b", "d"], 1e-3, 0)


def test_every_command_block_on_a_page_is_an_example():
    """A fence without `console`, `bash` or `python` is shown, never run: it may hold output
    or a table, but not a command a reader would type."""
    command = re.compile(r"^\s*(\$ |sma-cosim |python3 |fmpy |pip |cc )")
    for page in PAGES:
        for info, body in re.findall(r"^```([^\n]*)\n(.*?)^```", page.read_text(), re.M | re.S):
            if info.split()[:1] in (["console"], ["bash"], ["python"]):
                continue
            assert not command.match(textwrap.dedent(body)), (
                f"{page.name}: a ```{info} block holds a command no test runs: {body[:60]!r}"
            )
