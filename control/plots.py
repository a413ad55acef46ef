"""Figures of closed-loop runs in the layout of the paper's Fig. 5-10 (matplotlib, Agg)."""

from __future__ import annotations

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

_STATE_PANELS = (("phi", "roll φ [deg]", True), ("theta", "pitch θ [deg]", True), ("psi", "yaw ψ [deg]", True),
                 ("u", "u [m/s]", False), ("v", "v [m/s]", False), ("w", "w [m/s]", False),
                 ("p", "p [deg/s]", True), ("q", "q [deg/s]", True), ("r", "r [deg/s]", True))


def plot_runs(results, labels, path, title="", show_disturbance=None):
    """Plot runs side by side: depth vs desired, the nine states, counterweight, and d vs d_hat.

    Parameters
    ----------
    results : list of SimResult
        Runs on the same reference.
    labels : list of str
        Legend label per run.
    path : str or pathlib.Path
        PNG file to write.
    title : str
        Figure title.
    show_disturbance : bool, optional
        Add the d vs d_hat panel; default: when any run is ``backstepping-ndo``.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    if show_disturbance is None:
        show_disturbance = any(r.settings.controller == "backstepping-ndo" for r in results)
    n_rows = 6 if show_disturbance else 5
    fig = plt.figure(figsize=(13, 2.6 * n_rows))
    gs = fig.add_gridspec(n_rows, 3)
    ax = fig.add_subplot(gs[0, :2])
    ref = results[0]
    ax.plot(ref.t, ref.col("z_d"), "k:", lw=1.5, label="desired z_d")
    for r, lab in zip(results, labels):
        ax.plot(r.t, r.col("z"), lw=1.2, label=lab)
    ax.invert_yaxis()
    ax.set_ylabel("depth z [m]")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax = fig.add_subplot(gs[0, 2])
    for r, lab in zip(results, labels):
        ax.plot(r.t, r.col("e"), lw=1.0, label=lab)
    ax.set_ylabel("depth error e = z - z_d [m]")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3)
    for k, (name, ylabel, deg) in enumerate(_STATE_PANELS):
        ax = fig.add_subplot(gs[1 + k // 3, k % 3])
        for r, lab in zip(results, labels):
            y = r.col(name)
            ax.plot(r.t, np.degrees(y) if deg else y, lw=1.0, label=lab)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if k // 3 == 2:
            ax.set_xlabel("t [s]")
    ax = fig.add_subplot(gs[4, :])
    for i, (r, lab) in enumerate(zip(results, labels)):
        line, = ax.plot(r.t, 1000 * r.col("x_m"), lw=1.2, label=f"{lab}: applied x_m")
        ax.plot(r.t, 1000 * np.clip(r.col("x_m_cmd"), -1, 1), ":", color=line.get_color(), lw=0.8,
                label=f"{lab}: command (clipped to ±1 m for display)")
    ax.set_ylabel("counterweight x_m [mm]")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    if show_disturbance:
        ax = fig.add_subplot(gs[5, :])
        for r, lab in zip(results, labels):
            if r.settings.controller != "backstepping-ndo":
                continue
            line, = ax.plot(r.t, r.col("d"), lw=1.0, label=f"{lab}: true d")
            ax.plot(r.t, r.col("d_hat"), "--", color=line.get_color(), lw=1.0, label=f"{lab}: NDO estimate d̂")
        ax.set_ylabel("d, d̂ [rad/s²]")
        ax.set_xlabel("t [s]")
        lo, hi = np.percentile(np.concatenate([r.col("d") for r in results if r.settings.controller
                                               == "backstepping-ndo"]), [1, 99])
        span = max(hi - lo, 1e-3)
        ax.set_ylim(lo - 0.5 * span, hi + 0.5 * span)
        ax.legend(fontsize=7, ncol=2)
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    path = pathlib.Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
