"""`sma-cosim report --quick`: the HTML page parses, every image it references exists and is
a PNG, and the per-step tables hold every loop run with no empty cell."""

from html.parser import HTMLParser

import pytest

from harness.cli import main
from harness.report import page, plan, runs


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.images: list[str] = []
        self.cells: list[str] = []
        self.labels: list[str] = []
        self.headings: list[str] = []
        self._cell: list[str] | None = None
        self._tag = ""
        self._label = False

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self._tag = tag
        if tag == "img":
            self.images.append(attrs["src"])
        if tag == "td":
            self._cell = []
            self._label = attrs.get("class") == "label"

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            text = "".join(self._cell).strip()
            self.cells.append(text)
            if self._label:
                self.labels.append(text)
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        if self._tag == "h2":
            self.headings.append(data)


@pytest.fixture(scope="module")
def report(fmu_dir, ssp_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    code = main(
        ["report", "--quick", "--out", str(out), "--ssp", str(ssp_dir), "--fmus", str(fmu_dir)]
    )
    assert code == 0
    page = _Page()
    page.feed((out / "index.html").read_text(encoding="utf-8"))
    return out, page


def test_every_referenced_image_is_a_png_next_to_the_page(report):
    out, page = report
    assert len(page.images) >= 8
    for src in page.images:
        path = out / src
        assert path.is_file(), src
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", src


def test_page_has_every_thesis_experiment_kind(report):
    _, page = report
    for heading in (
        "Characterisation",
        "Step responses, 140 MPa",
        "Load validation",
        "Indirect strain control",
        "Actuator",
        "Bode analysis",
        "Per-step tables",
        "Model, parameter sets and tool versions",
    ):
        assert heading in page.headings


def test_tables_have_no_empty_cell_and_a_row_for_every_loop_run(report):
    _, page = report
    assert all(page.cells), "an empty table cell"
    for run in plan.closed_loop_runs(quick=True):
        assert any(label.startswith(run.controller) for label in page.labels), run.key
    unsettled = [c for c in page.cells if c == "not settled"]
    assert unsettled  # the quick set includes resistance PI, whose limit cycle never settles


def test_report_states_the_tool_versions(report):
    _, page = report
    for tool in ("fmpy", "pythonfmu", "numpy", "matplotlib"):
        assert tool in page.cells


def test_report_refuses_a_folder_without_fmus(ssp_dir, tmp_path, capsys):
    args = ["report", "--quick", "--out", str(tmp_path), "--ssp", str(ssp_dir)]
    assert main([*args, "--fmus", str(tmp_path)]) == 2
    assert "no SmaWire.fmu" in capsys.readouterr().err


def test_a_loop_that_fails_is_a_table_row_saying_so(ssp_dir, tmp_path):
    bad = plan.LoopRun("no_such_loop", "140 MPa", "strain", "PI")
    lines = []
    results = runs.run_loops([bad], ssp_dir, tmp_path, lines.append)
    assert results[0].error and "no_such_loop.ssp" in results[0].error
    assert "FAILED" in lines[0]
    cells = _Page()
    cells.feed(page.step_table(results))
    assert cells.labels == ["PI"] and cells.cells[1].startswith("run failed: ")
