"""Heatmaps of a sweep's cell summary: one panel per controller, one colour per (x, y) grid cell."""

from __future__ import annotations

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ....files import atomic_writer  # noqa: E402


def heatmap_grid(cells, x, y, metric, controller=None):
    """The heatmap's values and failure fractions.

    Parameters
    ----------
    cells : list of dict
        :func:`auvdepth.scripts.studies.robustness.sweep.cell_summary`.
    x, y : str
        Grid axes.
    metric : str
    controller : str, optional
        Only the cells of this controller.

    Returns
    -------
    tuple
        ``(xs, ys, value, failed)``: the axes' values, and (len(ys), len(xs)) arrays: the
        median over the cells at that (x, y) (other axes pooled) of each cell's median of
        ``metric``, and the fraction of failed runs.
    """
    sel = [c for c in cells if controller is None or c["controller"] == controller]
    xs = sorted({c[x] for c in sel})
    ys = sorted({c[y] for c in sel})
    value, failed = np.full((len(ys), len(xs)), np.nan), np.zeros((len(ys), len(xs)))
    for i, yv in enumerate(ys):
        for j, xv in enumerate(xs):
            here = [c for c in sel if c[x] == xv and c[y] == yv]
            meds = [c[f"{metric}_p50"] for c in here if np.isfinite(c[f"{metric}_p50"])]
            value[i, j] = np.median(meds) if meds else np.nan
            failed[i, j] = sum(c["failed"] for c in here) / max(1, sum(c["runs"] for c in here))
    return xs, ys, value, failed


#: Axis labels with their units (issue 26); a gain keeps its name.
AXIS_LABELS = {"x_m_rate_max": "shifter speed x_m_rate_max [m/s]", "uncertainty": "model error F [-]",
               "pitch_torque": "pitch torque [N m]", "buoyancy_offset": "buoyancy offset B - W [N]",
               "controller": "controller"}
#: Metric labels with their units.
METRIC_LABELS = {"rms_error_m": "RMS depth error [m]", "max_abs_error_m": "max |depth error| [m]",
                 "max_abs_pitch_deg": "max |pitch| [deg]", "max_abs_roll_deg": "max |roll| [deg]"}


def _text_colour(image, value) -> str:
    """Black on light cells, white on dark ones (relative luminance of the cell's colour); black on grey."""
    if not np.isfinite(value):
        return "k"
    r, g, b, _ = image.cmap(image.norm(value))
    return "k" if 0.2126 * r + 0.7152 * g + 0.0722 * b > 0.45 else "w"


def plot_heatmap(cells, spec, x, y, metric, out) -> pathlib.Path:
    """Write ``<metric>_<x>_<y>.png`` into ``out``; return its path.

    Each panel is a controller; each square the median ``metric`` (log colour scale when
    positive), labelled with it and, when runs failed there, the percentage failed.
    Squares where every run failed are grey.
    """
    controllers = sorted({c["controller"] for c in cells}, key=[c["controller"] for c in cells].index)
    panels = [heatmap_grid(cells, x, y, metric, k) for k in controllers]
    finite = np.concatenate([p[2][np.isfinite(p[2])] for p in panels])
    norm = None
    if finite.size and finite.min() > 0:
        norm = mcolors.LogNorm(finite.min(), max(finite.max(), finite.min() * 1.0001))
    n = len(panels)
    ncols = min(n, 3)
    nrows = -(-n // ncols)
    fig, axs = plt.subplots(nrows, ncols, figsize=(4.6 * ncols + 1, 3.9 * nrows), squeeze=False)
    for ax in axs.flat[n:]:
        ax.set_visible(False)
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.75")
    im = None
    for ax, k, (xs, ys, value, failed) in zip(axs.flat, controllers, panels):
        im = ax.imshow(np.ma.masked_invalid(value), origin="lower", cmap=cmap, norm=norm, aspect="auto")
        for i in range(len(ys)):
            for j in range(len(xs)):
                text = f"{value[i, j]:.3g}" if np.isfinite(value[i, j]) else "all failed"
                if 0 < failed[i, j] and np.isfinite(value[i, j]):
                    text += f"\n{100 * failed[i, j]:.0f}% failed"
                ax.text(j, i, text, ha="center", va="center", fontsize=6.5, color=_text_colour(im, value[i, j]))
        ax.set_xticks(range(len(xs)), [f"{v:.3g}" for v in xs], fontsize=7)
        ax.set_yticks(range(len(ys)), [f"{v:.3g}" for v in ys], fontsize=7)
        ax.set_xlabel(AXIS_LABELS.get(x, x))
        ax.set_ylabel(AXIS_LABELS.get(y, y))
        ax.set_title(k, fontsize=9)
    if im is not None:
        fig.colorbar(im, ax=axs.ravel().tolist(), label=f"median {METRIC_LABELS.get(metric, metric)}")
    fig.suptitle(f"{spec.name}: median {METRIC_LABELS.get(metric, metric)} per cell, {spec.plants_per_cell} plants per cell")
    path = pathlib.Path(out) / f"{metric}_{x}_{y}.png"
    with atomic_writer(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=90)
    plt.close(fig)
    return path
