"""Reports: statistics per cell and planner, and every plot written, degenerate cells included."""

from __future__ import annotations

import numpy as np
import pytest

from stackplan.experiments.report import (
    density_curve,
    format_table,
    load_records,
    plot_counts,
    summarise,
    write_report,
)
from stackplan.experiments.results import ResultsWriter


@pytest.fixture
def results_file(tmp_path, make_record):
    """Two planners x three cells; one cell single-valued, one holding a single run."""
    path = tmp_path / "sweep.jsonl"
    counts = {
        ("greedy", 1): [1, 2, 4, 2],
        ("greedy", 2): [3, 3, 3, 3],  # no spread: the density is a line
        ("greedy", 3): [5],  # one run
        ("better", 1): [4, 5, 6, 5],
        ("better", 2): [6, 7, 7, 8],
        ("better", 3): [9],
    }
    with ResultsWriter(path) as writer:
        for (planner, ns), values in counts.items():
            for repeat, count in enumerate(values):
                writer.append(
                    make_record(
                        planner=planner,
                        cell={"n_objects": 10, "n_samples": ns},
                        repeat=repeat,
                        count=count,
                        stands=repeat != 1,
                        planning_seconds=2.0 * count,
                    )
                )
    return path


def test_summary_statistics_per_cell_and_planner(results_file):
    summaries = summarise(load_records([results_file]))
    assert [(s.planner, s.cell["n_samples"]) for s in summaries] == [
        ("greedy", 1),
        ("better", 1),
        ("greedy", 2),
        ("better", 2),
        ("greedy", 3),
        ("better", 3),
    ]
    first = summaries[0]
    assert (first.runs, first.count_mean, first.count_median) == (4, 2.25, 2.0)
    assert (first.count_min, first.count_max) == (1, 4)
    assert first.stands_fraction == 0.75
    assert first.planning_mean_s == pytest.approx(4.5)
    assert first.standing_rate_mean is None and first.robust_fraction is None
    table = format_table(summaries)
    assert table.startswith("All runs: n_objects = 10")
    assert "| greedy | 1 | 4 | 2.25 | 2 | 1 | 4 |" in table
    assert "| better | 3 | 1 | 9.00 | 9 | 9 | 9 |" in table


def test_a_plan_is_robust_when_it_stands_nominally_and_in_nine_of_ten_noisy_builds(make_record):
    # (stands nominally, noisy standing rate): robust, robust, falls nominally, 8 of 10
    runs = [(True, 1.0), (True, 0.9), (False, 1.0), (True, 0.8)]
    records = [
        make_record(repeat=k, stands=stands, standing_rate=rate)
        for k, (stands, rate) in enumerate(runs)
    ]
    (summary,) = summarise(records)
    assert summary.robust_fraction == 0.5
    assert summary.standing_rate_mean == pytest.approx(0.925)
    table = format_table([summary])
    assert "| stands | standing rate (noise) | robust |" in table
    assert "| 75 % | 92 % | 50 % |" in table


def test_the_report_writes_every_plot_in_both_formats(results_file, tmp_path):
    out = tmp_path / "report"
    written = write_report(load_records([results_file]), out, sources=[results_file])
    names = {p.name for p in written.files}
    for stem in ("density_count", "density_height", "counts", "time_vs_count"):
        assert {f"{stem}.png", f"{stem}.svg"} <= names
        assert (out / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert b"<svg" in (out / f"{stem}.svg").read_bytes()[:1000]
    assert (out / "table.md").read_text() == written.table
    # the degenerate cell is drawn as a line and labelled with its single value
    assert "all 3" in (out / "density_count.svg").read_text()


def test_density_has_area_one_or_is_none_without_spread():
    grid = np.linspace(-5, 15, 2001)
    curve = density_curve(np.array([1.0, 2.0, 4.0, 2.0]), grid)
    assert np.trapezoid(curve, grid) == pytest.approx(1.0, abs=1e-3)
    assert density_curve(np.array([3.0, 3.0, 3.0]), grid) is None
    assert density_curve(np.array([3.0]), grid) is None


def test_the_report_command_prints_the_table_and_writes_the_plots(results_file, tmp_path, capsys):
    from stackplan.cli.main import main

    out = tmp_path / "cli_report"
    assert main(["report", str(results_file), "--out", str(out), "--formats", "png"]) == 0
    printed = capsys.readouterr().out
    assert "| greedy | 1 | 4 | 2.25 |" in printed
    assert (out / "counts.png").is_file() and not (out / "counts.svg").exists()
    assert main(["report", str(tmp_path / "missing.jsonl")]) == 2
    assert "results file not found" in capsys.readouterr().err


def test_parameters_shared_by_every_run_are_named_once(make_record):
    from dataclasses import replace

    from stackplan.experiments.report import shared_parameters

    records = [
        replace(make_record(cell={"n_objects": n}, repeat=n), parameters={"n_samples": 10, "x": n})
        for n in (5, 10)
    ]
    assert shared_parameters(records) == {"n_samples": 10}
    table = format_table(summarise(records), parameters=shared_parameters(records))
    assert table.startswith("All runs: n_samples = 10\n")


def test_the_count_plot_labels_each_planner_on_the_axis(results_file):
    records = load_records([results_file])
    fig = plot_counts(records)
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels == ["greedy", "better"] * 3  # a tick per box: planner by planner, cell by cell
    boxes = np.array(ax.get_xticks())
    assert np.all(np.diff(boxes) > 0)  # side by side, never on one spot
    cells = [t.get_text().strip() for t in ax.child_axes[0].get_xticklabels()]
    assert cells == ["n_samples=1", "n_samples=2", "n_samples=3"]  # under each group of boxes
    one_cell = plot_counts([r for r in records if r.cell["n_samples"] == 1])
    assert [t.get_text() for t in one_cell.axes[0].get_xticklabels()] == ["greedy", "better"]
    assert (
        one_cell.axes[0].child_axes == []
    )  # nothing varies between cells: no "all runs" group label
