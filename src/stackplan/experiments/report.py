"""Reports of finished sweeps: a table per cell and planner, and the paper's plots.

- :func:`summarise` groups run records by planner and cell: mean, median, min and max tower
  count, mean height, the share of towers that stand in verification, the mean standing rate
  under placement noise and the share of robust plans (standing nominally and in 9 of 10
  noisy builds; both when verification had noise), and the mean planning time.
- :func:`format_table` prints that as a Markdown table.
- :func:`write_report` writes the plots, each as PNG and SVG:

  ``density_count``   the paper's Fig. 3 / Fig. 4: per cell, a normalised Gaussian kernel
                      density estimate (:class:`scipy.stats.gaussian_kde`, area 1) of the tower
                      counts; a cell whose runs all gave the same count has no spread to
                      estimate and is drawn as a vertical line at that value;
  ``density_height``  the same for the tower heights in metres;
  ``counts``          the raw counts per cell: box plot with every run as a point;
  ``time_vs_count``   planning time against tower count, one point per run.

  Several planners appear side by side (one panel each in the density plots, neighbouring boxes
  in the count plot, each with its own labelled tick, marker shapes in the time plot), with
  the same colour for the same cell.

Plots are built on :class:`matplotlib.figure.Figure` objects (no pyplot state) and written
atomically.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stackplan import __version__
from stackplan.errors import InputFileError, ParameterError
from stackplan.experiments.results import RunRecord, read_results
from stackplan.experiments.seeding import canonical_key
from stackplan.fileio import atomic_write_bytes, atomic_write_json, atomic_write_text
from stackplan.text import plural

#: Plot file formats :func:`write_report` can write.
FORMATS = ("png", "svg")

_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


#: A plan is robust when its tower stands nominally and in at least this share of its noisy
#: builds (9 of 10).
ROBUST_RATE = 0.9


@dataclass(frozen=True)
class CellSummary:
    """Statistics of the runs of one planner in one cell.

    Attributes
    ----------
    planner : str
    cell : dict
    runs : int
    count_mean, count_median : float
    count_min, count_max : int
    height_mean_m, height_max_m : float
    stands_fraction : float
        Share of the runs whose tower stands in verification (no noise).
    standing_rate_mean : float or None
        Mean standing rate under placement noise; None if verification had no noise.
    robust_fraction : float or None
        Share of the runs whose tower stands nominally and in at least :data:`ROBUST_RATE` of
        its noisy builds (9 of 10); None if verification had no noise.
    planning_mean_s, planning_max_s : float
    """

    planner: str
    cell: Mapping[str, Any]
    runs: int
    count_mean: float
    count_median: float
    count_min: int
    count_max: int
    height_mean_m: float
    height_max_m: float
    stands_fraction: float
    standing_rate_mean: float | None
    robust_fraction: float | None
    planning_mean_s: float
    planning_max_s: float


# ---------------------------------------------------------------------------------------------
# reading and grouping


def load_records(paths: Sequence[str | Path]) -> list[RunRecord]:
    """The records of one or more results files (a run recorded twice is counted once)."""
    records: list[RunRecord] = []
    seen: set[tuple[str, str]] = set()
    for path in paths:
        for record in read_results(path):
            key = (record.sweep, record.run_key)
            if key not in seen:
                seen.add(key)
                records.append(record)
    if not records:
        raise InputFileError(f"{', '.join(str(p) for p in paths)}: no finished runs to report")
    return records


def _sort_value(value: Any) -> tuple:
    if isinstance(value, bool | int | float) and not isinstance(value, bool):
        return (0, float(value), "")
    return (1, 0.0, str(value))


def cell_order(records: Iterable[RunRecord]) -> list[dict[str, Any]]:
    """The distinct cells, sorted by their values (numbers numerically)."""
    cells = {canonical_key(r.cell): dict(r.cell) for r in records}
    return sorted(cells.values(), key=lambda c: tuple((k, _sort_value(c[k])) for k in sorted(c)))


def planner_order(records: Iterable[RunRecord]) -> list[str]:
    """The planners in the order they first appear."""
    return list(dict.fromkeys(r.planner for r in records))


def varying_axes(cells: Sequence[Mapping[str, Any]]) -> tuple[list[str], dict[str, Any]]:
    """Keys whose value differs between cells, and the keys that are the same in all."""
    keys = sorted({k for c in cells for k in c})
    varying, constant = [], {}
    for key in keys:
        values = {json.dumps(c.get(key)) for c in cells}
        if len(values) > 1:
            varying.append(key)
        else:
            constant[key] = cells[0].get(key)
    return varying, constant


def cell_label(cell: Mapping[str, Any], axes: Sequence[str]) -> str:
    """``n_samples=5`` (only the varying axes; ``all runs`` if none varies)."""
    return ", ".join(f"{k}={cell.get(k)}" for k in axes) or "all runs"


def _group(records: Sequence[RunRecord]) -> dict[tuple[str, str], list[RunRecord]]:
    groups: dict[tuple[str, str], list[RunRecord]] = {}
    for record in records:
        groups.setdefault((record.planner, canonical_key(record.cell)), []).append(record)
    return groups


def summarise(records: Sequence[RunRecord]) -> list[CellSummary]:
    """One :class:`CellSummary` per planner and cell, cell by cell, planners side by side."""
    groups = _group(records)
    summaries = []
    for cell in cell_order(records):
        for planner in planner_order(records):
            runs = groups.get((planner, canonical_key(cell)))
            if not runs:
                continue
            counts = np.array([r.count for r in runs], dtype=float)
            heights = np.array([r.height_m for r in runs], dtype=float)
            times = np.array([r.planning_seconds for r in runs], dtype=float)
            rates = [r.standing_rate for r in runs if r.standing_rate is not None]
            robust = [
                r.stands and r.standing_rate >= ROBUST_RATE - 1e-9
                for r in runs
                if r.standing_rate is not None
            ]
            summaries.append(
                CellSummary(
                    planner=planner,
                    cell=cell,
                    runs=len(runs),
                    count_mean=float(counts.mean()),
                    count_median=float(np.median(counts)),
                    count_min=int(counts.min()),
                    count_max=int(counts.max()),
                    height_mean_m=float(heights.mean()),
                    height_max_m=float(heights.max()),
                    stands_fraction=float(np.mean([r.stands for r in runs])),
                    standing_rate_mean=float(np.mean(rates)) if rates else None,
                    robust_fraction=float(np.mean(robust)) if robust else None,
                    planning_mean_s=float(times.mean()),
                    planning_max_s=float(times.max()),
                )
            )
    return summaries


def shared_parameters(records: Sequence[RunRecord]) -> dict[str, Any]:
    """Planner parameters given with the same value to every run (and not a cell key)."""
    if not records:
        return {}
    cell_keys = {k for r in records for k in r.cell}
    first = records[0].parameters
    return {
        k: v
        for k, v in sorted(first.items())
        if k not in cell_keys and all(r.parameters.get(k, _MISSING) == v for r in records)
    }


_MISSING = object()


def format_table(
    summaries: Sequence[CellSummary], *, parameters: Mapping[str, Any] | None = None
) -> str:
    """The summaries as a Markdown table; the cell keys and ``parameters`` that are the same
    for every run go in a line above it."""
    axes, constant = varying_axes([s.cell for s in summaries])
    constant = {**constant, **(parameters or {})}
    noisy = any(s.standing_rate_mean is not None for s in summaries)
    header = ["planner", *axes, "runs", "count mean", "median", "min", "max", "height mean (m)"]
    header += [
        "stands",
        *(["standing rate (noise)", "robust"] if noisy else []),
        "planning mean (s)",
    ]
    rows = []
    for s in summaries:
        row = [s.planner, *(str(s.cell.get(a)) for a in axes), str(s.runs)]
        row += [f"{s.count_mean:.2f}", f"{s.count_median:g}", str(s.count_min), str(s.count_max)]
        row += [f"{s.height_mean_m:.3f}", f"{100 * s.stands_fraction:.0f} %"]
        if noisy:
            for share in (s.standing_rate_mean, s.robust_fraction):
                row.append("-" if share is None else f"{100 * share:.0f} %")
        row.append(f"{s.planning_mean_s:.1f}")
        rows.append(row)
    lines = []
    if constant:
        lines.append("All runs: " + ", ".join(f"{k} = {v}" for k, v in constant.items()))
        lines.append("")
    lines.append("| " + " | ".join(header) + " |")
    lines.append(
        "|" + "|".join("---" if i < 1 + len(axes) else "---:" for i in range(len(header))) + "|"
    )
    lines.extend("| " + " | ".join(row) + " |" for row in rows)
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------
# plots


def _figure(width: float, height: float):
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def _colours(n: int) -> list:
    from matplotlib import colormaps

    cmap = colormaps["tab10"] if n <= 10 else colormaps["viridis"]
    return [cmap(i if n <= 10 else i / max(1, n - 1)) for i in range(n)]


def density_curve(values: np.ndarray, grid: np.ndarray) -> np.ndarray | None:
    """Gaussian KDE of ``values`` (n,) evaluated on ``grid`` (m,); None when it has no spread."""
    values = np.asarray(values, dtype=float)
    if values.size < 2 or np.ptp(values) == 0:
        return None
    from scipy.stats import gaussian_kde

    return gaussian_kde(values)(grid)


def plot_density(records: Sequence[RunRecord], *, metric: str = "count", title: str | None = None):
    """The paper's plot: a normalised density of tower counts (or heights) per cell.

    One panel per planner, sharing both axes; one curve per cell.
    """
    if metric not in ("count", "height_m"):
        raise ParameterError(f"metric must be 'count' or 'height_m', got {metric!r}")
    planners = planner_order(records)
    cells = cell_order(records)
    axes_names, constant = varying_axes(cells)
    colours = _colours(len(cells))
    groups = _group(records)
    values_all = np.array([getattr(r, metric) for r in records], dtype=float)
    top = float(values_all.max()) if values_all.size else 1.0
    if metric == "count":
        grid = np.linspace(-0.5, top + 1.5, 400)
        xlabel = "tower count (objects stacked)"
    else:
        span = max(top, 1e-3)
        grid = np.linspace(-0.05 * span, 1.15 * span, 400)
        xlabel = "tower height (m)"

    drew_curve = False
    fig = _figure(4.2 * len(planners) + 0.6, 3.6)
    panels = np.atleast_1d(
        fig.subplots(1, len(planners), sharex=True, sharey=True, squeeze=False)[0]
    )
    for panel, planner in zip(panels, planners, strict=True):
        for colour, cell in zip(colours, cells, strict=True):
            runs = groups.get((planner, canonical_key(cell)), [])
            if not runs:
                continue
            values = np.array([getattr(r, metric) for r in runs], dtype=float)
            label = f"{cell_label(cell, axes_names)} ({plural(len(runs), 'run')})"
            curve = density_curve(values, grid)
            if curve is None:
                panel.axvline(
                    values[0],
                    color=colour,
                    linestyle="--",
                    linewidth=1.5,
                    label=f"{label}: all {values[0]:g}",
                )
            else:
                panel.plot(grid, curve, color=colour, linewidth=1.8, label=label)
                drew_curve = True
            panel.plot(
                values,
                np.zeros_like(values),
                "|",
                color=colour,
                markersize=10,
                alpha=0.7,
                clip_on=False,
            )
        panel.set_title(planner)
        panel.set_xlabel(xlabel)
        panel.set_xlim(grid[0], grid[-1])
        panel.grid(alpha=0.3)
        if metric == "count":
            _integer_ticks(panel.xaxis)
    for panel in panels:
        top = panel.get_ylim()[1]
        panel.set_ylim(0.0, top if drew_curve else 1.0)  # only spikes: no density scale
    panels[0].set_ylabel("density")
    for panel in panels:
        panel.legend(fontsize="x-small", loc="upper right", framealpha=0.8)
    fig.suptitle(
        _title(
            title,
            records,
            constant,
            "density of tower " + ("counts" if metric == "count" else "heights"),
        )
    )
    return fig


def plot_counts(records: Sequence[RunRecord], *, title: str | None = None):
    """Raw tower counts: a box per planner and cell, every run a point on it.

    Each box has its own tick, labelled with its planner; when cells vary, the cell's label
    stands under its group of boxes (the colour is the cell's, as in the other plots).
    """
    planners = planner_order(records)
    cells = cell_order(records)
    axes_names, constant = varying_axes(cells)
    groups = _group(records)
    colours = _colours(len(cells))
    rng = np.random.default_rng(0)  # fixed jitter: the same plot every time
    width = 0.8 / len(planners)
    fig = _figure(max(4.5, 1.1 * len(cells) * len(planners) + 1.5), 4.0)
    ax = fig.subplots()
    ticks: list[float] = []
    tick_labels: list[str] = []
    for ci, cell in enumerate(cells):
        for pi, planner in enumerate(planners):
            runs = groups.get((planner, canonical_key(cell)), [])
            if not runs:
                continue
            x = ci - 0.4 + width * (pi + 0.5)
            ticks.append(x)
            tick_labels.append(planner)
            counts = np.array([r.count for r in runs], dtype=float)
            ax.boxplot(
                counts,
                positions=[x],
                widths=width * 0.8,
                showfliers=False,
                medianprops={"color": "black"},
                patch_artist=True,
                boxprops={"facecolor": (*colours[ci][:3], 0.25)},
            )
            jitter = rng.uniform(-0.25, 0.25, counts.size) * width
            ax.plot(
                x + jitter,
                counts,
                _MARKERS[pi % len(_MARKERS)],
                color=colours[ci],
                markersize=5,
                alpha=0.8,
                linestyle="none",
            )
    ax.set_xticks(ticks, tick_labels, fontsize="small" if len(planners) > 2 else None)
    if axes_names:  # the cells differ: name each group of boxes under the planners' labels
        groups_axis = ax.secondary_xaxis(location=0)
        groups_axis.set_xticks(
            range(len(cells)), ["\n\n" + cell_label(c, axes_names) for c in cells]
        )
        groups_axis.tick_params(axis="x", length=0)
    ax.set_xlim(-0.6, len(cells) - 0.4)
    ax.set_ylabel("tower count (objects stacked)")
    _integer_ticks(ax.yaxis)
    ax.grid(axis="y", alpha=0.3)
    fig.suptitle(_title(title, records, constant, "tower counts per run"))
    return fig


def plot_time_vs_count(records: Sequence[RunRecord], *, title: str | None = None):
    """Planning time against tower count, one point per run (colour: cell, marker: planner)."""
    planners = planner_order(records)
    cells = cell_order(records)
    axes_names, constant = varying_axes(cells)
    groups = _group(records)
    colours = _colours(len(cells))
    fig = _figure(7.0, 3.8)
    ax = fig.subplots()
    for pi, planner in enumerate(planners):
        for ci, cell in enumerate(cells):
            runs = groups.get((planner, canonical_key(cell)), [])
            if not runs:
                continue
            label = cell_label(cell, axes_names)
            if len(planners) > 1:
                label = f"{planner}, {label}"
            ax.plot(
                [r.count for r in runs],
                [r.planning_seconds for r in runs],
                _MARKERS[pi % len(_MARKERS)],
                color=colours[ci],
                alpha=0.8,
                linestyle="none",
                label=label,
            )
    times = [r.planning_seconds for r in records]
    if min(times) > 0 and max(times) / min(times) > 50:
        ax.set_yscale("log")
    ax.set_xlabel("tower count (objects stacked)")
    ax.set_ylabel("planning time (s)")
    counts = [r.count for r in records]
    ax.set_xlim(min(counts) - 0.5, max(counts) + 0.5)
    _integer_ticks(ax.xaxis)
    ax.grid(alpha=0.3)
    fig.legend(fontsize="x-small", loc="outside right center")
    fig.suptitle(_title(title, records, constant, "planning time against tower count"))
    return fig


def _integer_ticks(axis) -> None:
    """Ticks on whole numbers only (tower counts), at most about ten of them."""
    from matplotlib.ticker import MaxNLocator

    axis.set_major_locator(MaxNLocator(nbins=10, integer=True, min_n_ticks=1))


def _title(title: str | None, records: Sequence[RunRecord], constant: Mapping, what: str) -> str:
    sweeps = ", ".join(dict.fromkeys(r.sweep for r in records))
    head = title or sweeps
    fixed = ", ".join(f"{k}={v}" for k, v in {**constant, **shared_parameters(records)}.items())
    return f"{head}: {what}" + (f" ({fixed})" if fixed else "")


def _save(fig, path_stem: Path, formats: Sequence[str]) -> list[Path]:
    written = []
    for fmt in formats:
        buffer = io.BytesIO()
        metadata = {"Date": None} if fmt == "svg" else {}
        fig.savefig(buffer, format=fmt, dpi=100, metadata=metadata)
        written.append(atomic_write_bytes(path_stem.with_suffix(f".{fmt}"), buffer.getvalue()))
    return written


@dataclass(frozen=True)
class ReportFiles:
    """What :func:`write_report` wrote."""

    table: str
    summaries: tuple[CellSummary, ...]
    files: tuple[Path, ...]


def write_report(
    records: Sequence[RunRecord],
    out_dir: str | Path,
    *,
    formats: Sequence[str] = FORMATS,
    title: str | None = None,
    sources: Sequence[str | Path] = (),
) -> ReportFiles:
    """Write ``table.md``, ``summary.json`` and the four plots (each format) into ``out_dir``."""
    for fmt in formats:
        if fmt not in FORMATS:
            raise ParameterError(f"unknown plot format {fmt!r} (known: {', '.join(FORMATS)})")
    import matplotlib

    out = Path(out_dir)
    summaries = summarise(records)
    table = format_table(summaries, parameters=shared_parameters(records))
    files = [atomic_write_text(out / "table.md", table)]
    files.append(
        atomic_write_json(
            out / "summary.json",
            {
                "format": "stackplan.report",
                "version": 1,
                "stackplan_version": __version__,
                "sources": [str(s) for s in sources],
                "runs": len(records),
                "sweeps": list(dict.fromkeys(r.sweep for r in records)),
                "base_seeds": sorted({r.base_seed for r in records}),
                "cells": [_jsonable(asdict(s)) for s in summaries],
            },
        )
    )
    with matplotlib.rc_context({"svg.hashsalt": "stackplan", "svg.fonttype": "none"}):
        plots = {
            "density_count": plot_density(records, metric="count", title=title),
            "density_height": plot_density(records, metric="height_m", title=title),
            "counts": plot_counts(records, title=title),
            "time_vs_count": plot_time_vs_count(records, title=title),
        }
        for name, fig in plots.items():
            files.extend(_save(fig, out / name, formats))
    return ReportFiles(table=table, summaries=tuple(summaries), files=tuple(files))


def _jsonable(data: dict[str, Any]) -> dict[str, Any]:
    return {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in data.items()
    }
