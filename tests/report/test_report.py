"""`sma-cosim report --quick`: the HTML page parses, every image it references exists and is
a PNG, the per-step tables hold every loop run with no empty cell, the "Not reproduced" list
agrees with the tables, and the page is well formed for a reader (ids, headings, captions,
alt texts, rounded numbers). The browser checks are in test_report_browser.py; both use one
report build per session (the `quick_report` fixture of conftest.py)."""

import itertools
import re
from html.parser import HTMLParser

import numpy as np
import pandas as pd
import pytest

from harness.analysis.metrics import StepMetrics
from harness.cli.main import main
from harness.report import findings, page, plan, ramps, runs
from harness.ssp.catalogue import LOOPS


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.images: list[str] = []
        self.alts: list[str | None] = []
        self.cells: list[str] = []
        self.labels: list[str] = []
        self.headings: list[str] = []
        self.levels: list[int] = []
        self.ids: list[str] = []
        self.links: list[str] = []
        self.tables = 0
        self.captions = 0
        self.wrapped = 0
        self.viewport = False
        self.text: list[str] = []
        self._cell: list[str] | None = None
        self._tag = ""
        self._label = False
        self._last_div = ""

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self._tag = tag
        if "id" in attrs:
            self.ids.append(attrs["id"])
        if tag == "a" and attrs.get("href", "").startswith("#"):
            self.links.append(attrs["href"][1:])
        if tag == "meta" and attrs.get("name") == "viewport":
            self.viewport = "width=device-width" in attrs.get("content", "")
        if re.fullmatch(r"h[1-6]", tag):
            self.levels.append(int(tag[1]))
        if tag == "div":
            self._last_div = attrs.get("class", "")
        if tag == "table":
            self.tables += 1
            self.wrapped += self._last_div == "scroll"
        if tag == "caption":
            self.captions += 1
        if tag == "img":
            self.images.append(attrs["src"])
            self.alts.append(attrs.get("alt"))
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
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)
        if self._tag == "h2":
            self.headings.append(data)


@pytest.fixture(scope="module")
def report(quick_report):
    page = _Page()
    page.feed((quick_report / "index.html").read_text(encoding="utf-8"))
    return quick_report, page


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
    assert unsettled  # the quick set includes strain via resistance, whose first step does not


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


def test_every_catalogue_loop_is_in_the_full_report():
    """Closed loops are classified into the plan; the open ones are the report's ramps and
    its Bode sweep (plain and through the bench)."""
    planned = {r.loop for r in plan.closed_loop_runs(quick=False)}
    opened = {"characterisation", "actuator_characterisation", "bode", "bode_wire"}
    assert planned | opened == set(LOOPS)
    assert plan.classify("strain_via_power_branches") == (
        "indirect",
        "strain via power (branch maps)",
    )


def test_page_reads_on_a_phone_and_is_well_formed(report):
    _, p = report
    assert p.viewport
    assert p.tables and p.captions == p.tables and p.wrapped == p.tables
    assert all(p.alts), "an image without alt text"
    assert len(set(p.ids)) == len(p.ids), "duplicate ids"
    assert all(re.fullmatch(r"[a-z0-9-]+", i) for i in p.ids), p.ids
    assert all(link in p.ids for link in p.links), "a link to no id"
    assert p.levels[0] == 1 and all(b <= a + 1 for a, b in itertools.pairwise(p.levels))


def test_numbers_are_rounded(report):
    _, p = report
    text = " ".join(p.text)
    for number in re.findall(r"\d+\.\d+", text):
        digits = number.replace(".", "").lstrip("0")
        assert len(digits) <= 6, number


def test_not_reproduced_names_every_unsettled_step(report):
    _, p = report
    text = " ".join(p.text)
    settled, total = map(
        int, re.search(r"(\d+) of (\d+)", text.split("settled (2 % band)")[1]).groups()
    )
    listed = sum(
        int(n)
        for n in re.findall(
            r"(\d+) of \d+ steps(?: \(strain and inner loop\))? did not settle", text
        )
    )
    assert listed == total - settled > 0
    assert "thesis Table 9" in text  # the thesis's measured rows stand beside ours
    assert any(label.startswith("PI Ki 55: thesis Table 9") for label in p.labels)


def test_characterisation_statistics_ignore_resistance_spikes_near_zero_current():
    current = np.concatenate([np.linspace(0, 610, 611), np.linspace(609, 0, 610)])
    resistance = np.full(current.size, 28.0)
    resistance[2] = 31.0  # V/I of DAQ noise at 2 mA
    resistance[-3] = 22.0
    table = np.rec.fromarrays(
        [np.arange(current.size), current, current / 200, resistance, current**2 * 28e-6],
        names=("time", "current", "strain", "resistance", "power"),
    )
    measured = ramps.summary(table, measured=True)
    assert measured["max resistance (Ohm/m)"] == measured["min resistance (Ohm/m)"] == 28.0
    assert "resistance at 0 mA (Ohm/m)" not in measured
    assert ramps.summary(table, measured=False)["resistance at 0 mA (Ohm/m)"] == 28.0


def _held_at_floor() -> runs.LoopResult:
    t = np.arange(0.0, 100.0, 0.01)
    current = np.where(t < 50, 400.0, 100.0)  # the NARMA-L2 floor after the step to 0 W/m
    trace = pd.DataFrame({"time": t, "controller.current_command": current})
    step = StepMetrics("power", 50.0, 0.0, -4.0, 7.0, 0.0, None, None)
    run = plan.LoopRun("power_narma", "140 MPa", "power", "NARMA-L2")
    return runs.LoopResult(run, [step], 1.0, None, trace)


def test_an_unsettled_step_at_the_current_floor_is_explained_from_the_run():
    found = findings.unsettled([_held_at_floor()])
    assert len(found) == 1 and found[0].anchor == page.step_table_id("140 MPa", "power")
    assert "t = 50 s, 4 → 0 W/m" in found[0].details[0]
    assert "100 mA current floor" in found[0].details[0]


def test_an_indirect_step_whose_inner_loop_settled_blames_the_map():
    t = np.arange(0.0, 50.0, 0.01)
    trace = pd.DataFrame({"time": t, "controller.current_command": 400 + np.sin(t)})
    strain = StepMetrics("strain (indirect)", 0.0, 1.5, 1.5, 2.3, 25.0, 1.2, None)
    inner = StepMetrics("resistance (inner loop)", 0.01, 27.0, -2.0, 0.05, 26.0, 1.2, 19.0)
    run = plan.LoopRun("strain_via_resistance", "140 MPa", "indirect", "strain via resistance")
    found = findings.unsettled([runs.LoopResult(run, [strain, inner], 1.0, None, trace)])
    assert "t = 0 s, 0 → 1.5 %" in found[0].details[0]
    assert "inner loop settled" in found[0].details[0]


def test_a_controller_order_table_9_measured_and_this_run_reverses_is_listed():
    """Table 9: PI + FF rose faster than PI Ki 55 on 1.5 -> 2.5 % (8 against 17 s)."""

    def result(loop: str, rise: float) -> runs.LoopResult:
        step = StepMetrics("strain", 50.0, 2.5, 1.0, 0.0, 0.0, rise, 3.0)
        run = plan.LoopRun(loop, "140 MPa", "strain", loop)
        return runs.LoopResult(run, [step], 1.0, None, pd.DataFrame())

    reversed_ = findings.rankings([result("strain_pi_ki55", 0.33), result("strain_piff", 0.35)])
    assert len(reversed_) == 1
    assert "1.5 → 2.5 %: the thesis's strain_piff rises faster" in reversed_[0].details[0]
    kept = findings.rankings([result("strain_pi_ki55", 0.9), result("strain_piff", 0.35)])
    assert kept == []
