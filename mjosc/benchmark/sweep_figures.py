"""The figures of a sweep: maps over the start plane and success against each swept parameter.

* ``convergence_map.png``: each start, coloured by its time to tolerance;
  starts that did not converge (grey x) and failed runs (red x) marked; one
  panel per parameter combination (at most ``MAX_PANELS``).
* ``rate_map.png``: the same starts coloured by the decay rate of |x| at the
  sampling instants; runs that did not converge ringed.
* ``success.png``: the share of converged runs and the median time to
  tolerance against each parameter with more than one value, one line per mode.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

MAX_PANELS = 6
_LABELS = {"eps": "eps, sampling interval (s)", "gamma": "gamma, Lyapunov scale (1/s)",
           "friction": "friction coefficient of the wheel contact", "mass": "robot mass (kg)"}


def write_figures(spec, rows: list[dict], out) -> list[Path]:
    """Write the sweep's figures into ``out``; returns their paths."""
    from mjosc.benchmark.sweep import group_rows

    out = Path(out)
    groups = list(group_rows(spec, rows).items())
    written = [
        plot_start_map(spec, groups, out / "convergence_map.png", column="time_to_tolerance",
                       label="time to tolerance (s)", cmap="viridis"),
        plot_start_map(spec, groups, out / "rate_map.png", column="decay_rate",
                       label="decay rate of |x| at the sampling instants (1/s)", cmap="plasma"),
    ]
    success = plot_success(spec, rows, out / "success.png")
    if success is not None:
        written.append(success)
    return written


def _new_figure(rows_of_panels: int, columns: int, width=4.2, height=3.8):
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width * columns + 1.2, height * rows_of_panels + 0.6), layout="constrained")
    axes = figure.subplots(rows_of_panels, columns, squeeze=False)
    return figure, axes


def _panel_title(spec, key) -> str:
    mode, eps, gamma, friction, mass = key
    parts = [mode, f"eps {eps:g} s", f"gamma {gamma:g} 1/s"]
    if spec.robot != "kinematic":
        parts += [f"friction {friction:g}", f"mass {mass:.3g} kg"]
    return ", ".join(parts)


def _starts_note(spec) -> str:
    starts = spec.starts
    if starts["kind"] == "grid":
        return f"start heading {starts['theta']:g} rad"
    return f"{starts['count']} seeded starts, headings uniform in (-pi, pi]"


def plot_start_map(spec, groups, path: Path, *, column: str, label: str, cmap: str) -> Path:
    """Starts coloured by ``column``, one panel per parameter combination."""
    from matplotlib.colors import Normalize

    shown = groups[:MAX_PANELS]
    columns = min(3, len(shown))
    figure, axes = _new_figure(math.ceil(len(shown) / columns), columns)
    values = [row[column] for _, members in shown for row in members if row[column] is not None]
    norm = Normalize(min(values), max(values)) if values else Normalize(0.0, 1.0)
    grid = spec.starts["kind"] == "grid"
    size = 36 if grid else 14
    marker = "s" if grid else "o"
    image = None
    for ax, (key, members) in zip(axes.flat, shown):
        x = np.array([row["start_x"] for row in members])
        y = np.array([row["start_y"] for row in members])
        value = np.array([np.nan if row[column] is None else row[column] for row in members])
        converged = np.array([row["converged"] == 1 for row in members])
        failed = np.array([row["failed"] == 1 for row in members])
        has = np.isfinite(value)
        image = ax.scatter(x[has], y[has], c=value[has], cmap=cmap, norm=norm, s=size, marker=marker,
                           linewidths=0, label=None)
        rest = ~converged & ~failed
        late = f"not converged in {spec.duration:g} s"
        if column == "time_to_tolerance":  # these have no time: a grey cross
            ax.scatter(x[rest], y[rest], marker="x", color="0.45", s=size, label=late)
        else:  # these have a rate: ring them
            ax.scatter(x[rest], y[rest], marker="o", facecolors="none", edgecolors="red", s=size * 1.6,
                       linewidths=0.8, label=late)
        ax.scatter(x[failed], y[failed], marker="x", color="red", s=size,
                   label="failed (MuJoCo reset/warning, a stalled solver, or an error)")
        ax.plot([spec.goal[0]], [spec.goal[1]], marker="*", color="black", markersize=11, linestyle="none",
                label="goal")
        ax.set_title(_panel_title(spec, key), fontsize=9)
        ax.set_xlabel("start x (m)")
        ax.set_ylabel("start y (m)")
        ax.set_aspect("equal", adjustable="box")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize=8)
    for ax in list(axes.flat)[len(shown):]:
        ax.set_visible(False)
    if image is not None:
        figure.colorbar(image, ax=axes.ravel().tolist(), label=label, shrink=0.9)
    more = f" (first {MAX_PANELS} of {len(groups)} combinations)" if len(groups) > MAX_PANELS else ""
    robot = spec.robot + (f" ({spec.preset})" if spec.preset else "")
    figure.suptitle(f"{robot}: {label.split(' (')[0]} over the start plane\n{_starts_note(spec)}{more}", fontsize=10)
    figure.savefig(path, dpi=110)
    return path


def plot_success(spec, rows: list[dict], path: Path):
    """Converged share and median time to tolerance against each swept parameter (None if none is swept)."""
    swept = [name for name in ("eps", "gamma", "friction", "mass") if len(spec.values(name)) > 1]
    if not swept and len(spec.modes) < 2:
        return None
    if not swept:
        swept = ["eps"]  # only the mode varies: one panel at the single eps, one point per mode
    figure, axes = _new_figure(1, len(swept), width=4.8, height=3.6)
    for ax, name in zip(axes.flat, swept):
        twin = ax.twinx()
        handles = []
        for index, mode in enumerate(spec.modes):
            xs, share, median = [], [], []
            for value in spec.values(name):
                members = [row for row in rows if row["mode"] == mode and row[name] == value]
                if not members:
                    continue
                times = [row["time_to_tolerance"] for row in members if row["time_to_tolerance"] is not None]
                xs.append(value)
                share.append(100.0 * sum(row["converged"] == 1 for row in members) / len(members))
                median.append(float(np.median(times)) if times else np.nan)
            color = f"C{index}"
            handles += ax.plot(xs, share, marker="o", color=color, label=f"{mode}: converged (%)")
            handles += twin.plot(xs, median, marker="s", linestyle="--", color=color,
                                 label=f"{mode}: median time to tolerance (s)")
        ax.set_xlabel(_LABELS[name])
        ax.set_ylabel("runs converged (%)")
        ax.set_ylim(-3, 103)
        twin.set_ylabel("median time to tolerance (s)")
        twin.set_ylim(bottom=0.0)
        ax.set_title(f"success against {name}", fontsize=10)
        ax.legend(handles=handles, loc="lower right", fontsize=7, framealpha=0.8)
        ax.grid(alpha=0.3)
    robot = spec.robot + (f" ({spec.preset})" if spec.preset else "")
    figure.suptitle(f"{robot}: {len(rows)} runs of {spec.duration:g} s\n{_starts_note(spec)}", fontsize=10)
    figure.savefig(path, dpi=110)
    return path
