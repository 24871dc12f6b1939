"""The thesis's measured strain steps (Table 9) against the simulated ones, one panel per
parameter set: each PI / PI + FF rise and settling time, measured on x and simulated on y,
inside the acceptance's bands (a factor 2, +-30 %). The tables of docs/calibration.md give
the numbers; this is where a reader sees at a glance which set lands on the measurements.

    python3 -m harness.calibration.table9_figure [SSP_DIR] [PNG]

runs the three Table 9 loops (250 s) under each set (`harness/calibration/sets.py`: the
thesis's model, the physical calibration, the hypothesis with its PI companion) and writes
the PNG (default results/table9_acceptance.png).
"""

from collections.abc import Callable
from pathlib import Path

from harness.analysis.metrics import StepMetrics, loop_metrics
from harness.calibration import acceptance
from harness.calibration.sets import SETS, files_for
from harness.common.atomic import save_figure

LABELS = {
    "default": "thesis's model (default)",
    "physical": "physical calibration (bench_physical)",
    "hypothesis": "hypothesis (bench_hypothesis)",
}
LOOP_LABELS = {
    "strain_pi_ki55": "PI Ki 55",
    "strain_pi_ki110": "PI Ki 110",
    "strain_piff": "PI + FF",
}
COLOURS = {
    "strain_pi_ki55": "tab:blue",
    "strain_pi_ki110": "tab:orange",
    "strain_piff": "tab:green",
}
MARKERS = {"rise": "o", "settle": "s"}
LIMITS = (0.2, 200.0)  # s, both axes; a time the run never reaches is drawn at the top


def simulate(
    ssp_of: Callable[[str], Path], sets=tuple(SETS)
) -> dict[str, dict[str, list[StepMetrics]]]:
    """set -> loop -> step metrics of one 250 s run of each Table 9 loop under the set."""
    from harness.master.algorithm import run

    return {
        name: {
            loop: loop_metrics(
                run(
                    ssp_of(loop),
                    ssv_files=[str(f) for f in files_for(name, loop)],
                    stop=acceptance.STOP,
                )
            )
            for loop in acceptance.PI_LOOPS
        }
        for name in sets
    }


def plot(per_set: dict[str, dict[str, list[StepMetrics]]], png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    targets = acceptance.measured()
    fig, axes = plt.subplots(
        1, len(per_set), figsize=(4.6 * len(per_set), 4.8), sharey=True, constrained_layout=True
    )
    axes = [axes] if len(per_set) == 1 else list(axes)
    line = LIMITS
    for ax, (name, simulated) in zip(axes, per_set.items(), strict=True):
        ax.fill_between(line, [v / 2 for v in line], [v * 2 for v in line], color="0.92")
        ax.fill_between(line, [v * 0.7 for v in line], [v * 1.3 for v in line], color="0.8")
        ax.plot(line, line, color="0.4", lw=0.8)
        for (loop, step), row in targets.items():
            metrics = simulated[loop][step - 1] if step <= len(simulated[loop]) else None
            for metric, marker in MARKERS.items():
                value = acceptance.value(metrics, metric) if metrics is not None else None
                never = value is None
                ax.scatter(
                    row[metric],
                    LIMITS[1] * 0.85 if never else value,
                    marker="x" if never else marker,
                    color=COLOURS[loop],
                    s=36,
                    zorder=3,
                )
        verdict = acceptance.judge(simulated, targets)
        lines = verdict.lines
        ax.set_title(
            f"{LABELS.get(name, name)}\nwithin x2: {lines['within a factor 2'][0]}/24, "
            f"+-30 %: {lines['within +-30 %'][0]}/24, overshoot: "
            f"{lines['overshoot within 10 points'][0]}/12",
            fontsize=9,
        )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(*LIMITS)
        ax.set_ylim(*LIMITS)
        ax.set_xlabel("measured (thesis Table 9), s")
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("simulated, s")
    handles = [
        plt.Line2D([], [], ls="", marker="o", color=c, label=LOOP_LABELS[loop])
        for loop, c in COLOURS.items()
    ]
    handles += [
        plt.Line2D([], [], ls="", marker="o", color="0.3", label="95 % rise time"),
        plt.Line2D([], [], ls="", marker="s", color="0.3", label="2 % settling time"),
        plt.Line2D([], [], ls="", marker="x", color="0.3", label="never reached"),
        plt.matplotlib.patches.Patch(color="0.8", label="within +-30 %"),
        plt.matplotlib.patches.Patch(color="0.92", label="within a factor 2"),
    ]
    axes[0].legend(handles=handles, fontsize=8, loc="upper left")
    fig.suptitle("Strain steps: the thesis's measurements against each parameter set", fontsize=11)
    save_figure(fig, png, dpi=100)


def main(argv: list[str] | None = None) -> int:
    import sys

    args = sys.argv[1:] if argv is None else argv
    ssp_dir = Path(args[0]) if args else Path("dist/ssp")
    png = Path(args[1]) if len(args) > 1 else Path("results/table9_acceptance.png")
    if not all((ssp_dir / f"{loop}.ssp").is_file() for loop in acceptance.PI_LOOPS):
        print(f"{ssp_dir}: no {acceptance.PI_LOOPS[0]}.ssp (run `sma-cosim build`)")
        return 2
    per_set = simulate(lambda loop: ssp_dir / f"{loop}.ssp")
    plot(per_set, png)
    for name, simulated in per_set.items():
        print(f"{name:10s} {acceptance.judge(simulated).summary()}")
    print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
