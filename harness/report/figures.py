"""The report's comparison figure: the 140 MPa controllers re-run on the other plants."""

from pathlib import Path

from harness.common.atomic import save_figure
from harness.report.plan import FEEDBACKS, PLANTS
from harness.report.runs import LoopResult
from harness.ssp.catalogue import FEEDBACK_UNITS as UNITS

COLORS = {"140 MPa": "k", "90 MPa": "tab:blue", "210 MPa": "tab:red", "spring": "tab:green"}


def load_validation(results: list[LoopResult], png: Path) -> Path | None:
    """Rows: feedback; columns: controller; one measured response per plant and the command.
    None when no loop ran on more than one plant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_cell: dict[tuple[str, str], list[LoopResult]] = {}
    for r in results:
        if r.error is None and r.run.plant in PLANTS and r.run.feedback in FEEDBACKS:
            by_cell.setdefault((r.run.feedback, r.run.controller), []).append(r)
    by_cell = {k: v for k, v in by_cell.items() if len(v) > 1}
    if not by_cell:
        return None
    feedbacks = [f for f in FEEDBACKS if any(k[0] == f for k in by_cell)]
    rows = {f: [c for fb, c in by_cell if fb == f] for f in feedbacks}  # each row's own
    columns = max(len(c) for c in rows.values())
    fig, axes = plt.subplots(
        len(feedbacks),
        columns,
        figsize=(max(4.2 * columns, 8.0), 3.0 * len(feedbacks) + 0.8),
        squeeze=False,
        constrained_layout=True,
    )
    for i, feedback in enumerate(feedbacks):
        for j in range(columns):
            ax = axes[i, j]
            if j >= len(rows[feedback]):
                ax.set_axis_off()
                continue
            controller = rows[feedback][j]
            cell = by_cell[(feedback, controller)]
            trace = cell[0].trace
            ax.plot(
                trace["time"],
                trace["command.command"],
                "k--",
                lw=1,
                drawstyle="steps-post",
                label=f"{feedback} command",
            )
            for r in cell:
                color = COLORS.get(r.run.plant, "0.5")
                t, y = r.trace["time"], r.trace["measured"]
                ax.plot(t, y, color=color, lw=0.8, label=f"measured (DAQ), {r.run.plant}")
            ax.set_title(f"{feedback}: {controller}", fontsize=9)
            ax.set_ylabel(f"{feedback} ({UNITS[feedback]})")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    for ax in axes[-1, :]:
        ax.set_xlabel("time (s)")
    fig.suptitle(
        "Load validation: controllers designed at 140 MPa on 90 / 210 MPa and the spring",
        fontsize=10,
    )
    save_figure(fig, png, dpi=100)
    return png
