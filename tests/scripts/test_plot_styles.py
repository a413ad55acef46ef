"""Plots (issue 26): one style per law in every figure, overlay labels from what differs, d̂ of every run,
a readable Monte Carlo figure with whole-number counts, heatmap labels with contrast and units."""

import matplotlib
import matplotlib.colors as mcolors
import numpy as np
import pytest
from auvdepth.control import reference
from auvdepth.control.gains import CONTROLLERS
from auvdepth.control.registry import LAWS
from auvdepth.scripts.simulation.saved_run import label
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate
from auvdepth.scripts.studies.paper import plots
from auvdepth.scripts.studies.robustness import plots_sweep, robustness
from auvdepth.scripts.studies.robustness.montecarlo import run_montecarlo
from auvdepth.scripts.studies.robustness.plants import MonteCarloSpec

pytestmark = pytest.mark.compiles


@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions close (they save and close; the test reads them first)."""
    kept = []
    monkeypatch.setattr(plots.plt, "close", kept.append)
    return kept


def test_every_law_has_its_own_colour():
    colours = [mcolors.to_hex(law.style["color"]) for law in LAWS]            # every law has one
    assert len(set(colours)) == len(colours) == len(CONTROLLERS)
    assert not {mcolors.to_hex(s["color"]) for s in plots.EXTRA_STYLES} & set(colours)   # overlays' extra runs too
    assert plots.controller_style("los-smc")["color"] == LAWS.get("los-smc").style["color"]


def test_the_robustness_figure_draws_each_law_in_its_colour(tmp_path, figures):
    pts = [{"value": v, "rms_error_m": 0.1, "failed": 0} for v in (0.01, 0.1)]
    res = {"controllers": {c: {k: pts for k in ("depth_noise_m", "shifter_speed_m_s", "shifter_accel_m_s2")}
                           for c in ("los-smc", "backstepping-ndo-rate")}}
    robustness.plot_robustness(res, tmp_path / "r.png")
    (fig,) = figures
    drawn = {ln.get_label(): mcolors.to_hex(ln.get_color()) for ln in fig.axes[0].lines if not ln.get_label().startswith("_")}
    assert drawn == {c: mcolors.to_hex(LAWS.get(c).style["color"]) for c in res["controllers"]}


def test_overlay_labels_show_only_what_differs():
    base = {"controller": "pid", "x_m_rate_max": 0.05, "dt": 0.01}
    a = {"settings": base, "non_default": {"x_m_rate_max": 0.05}, "reference": {"name": "composite"}}
    b = {"settings": {**base, "controller": "los-pid"}, "non_default": {"x_m_rate_max": 0.05}, "reference": {"name": "composite"}}
    c = {"settings": {**base, "dt": 0.02}, "non_default": {"x_m_rate_max": 0.05, "dt": 0.02}, "reference": {"name": "composite"}}
    assert (label(a, [b]), label(b, [a])) == ("pid", "los-pid")
    assert label(c, [a]) == "pid, dt=0.02" and label(a, [c]) == "pid, dt=0.01"
    assert label(a) == "pid, x_m_rate_max=0.05"                     # a run alone: what it changed


def test_a_bound_in_an_overlay_is_labelled_as_the_bound():
    """`auvdepth bound`'s saved replay carries its own label; its settings (the replay's, empty gains) are no
    difference a user chose, so neither curve lists them (the bound's curve once read "gains={}")."""
    law = {"settings": {"controller": "backstepping-ndo-rate", "gains": {"k1": 3.0}, "x_m_rate_max": 0.05},
           "non_default": {"x_m_rate_max": 0.05}, "reference": {"name": "composite"}}
    bound = {"settings": {**law["settings"], "gains": {}}, "non_default": {"x_m_rate_max": 0.05},
             "reference": {"name": "composite"}, "label": "optimal bound (0.05 m/s)"}
    assert (label(bound, [law]), label(law, [bound])) == ("optimal bound (0.05 m/s)", "backstepping-ndo-rate")
    other = {**law, "settings": {**law["settings"], "x_m_rate_max": 0.1}}
    assert label(law, [bound, other]) == "backstepping-ndo-rate, x_m_rate_max=0.05"   # the sim runs still differ
    elsewhere = {**bound, "reference": {"name": "constant"}}
    assert label(elsewhere, [law]) == "optimal bound (0.05 m/s), ref constant"


def test_the_disturbance_panel_shows_every_ndo_run(tmp_path, vehicle, figures):
    ref = reference.composite()
    runs = [simulate(vehicle, ref, SimSettings(controller=c, t_final=5.0)) for c in ("backstepping-ndo", "backstepping-ndo-rate")]
    plots.plot_state_response(runs, ["paper", "rate"], tmp_path / "s.png")
    d_axis = next(ax for ax in figures[0].axes if ax.get_ylabel().startswith("d, d̂"))
    labels = [ln.get_label() for ln in d_axis.lines]
    assert labels == ["true d (paper)", "NDO estimate d̂ (paper)", "true d (rate)", "NDO estimate d̂ (rate)"]
    assert {mcolors.to_hex(ln.get_color()) for ln in d_axis.lines[2:]} == {mcolors.to_hex(LAWS.get("backstepping-ndo-rate").style["color"])}


def test_the_monte_carlo_figure_is_readable_with_whole_counts(tmp_path, vehicle, figures):
    study = run_montecarlo(vehicle, reference.composite(), SimSettings(t_final=70.0), MonteCarloSpec(n=24, seed=3))
    plots.plot_montecarlo(study, tmp_path / "mc.png")
    width, height = figures[0].get_size_inches() * 90
    assert width <= 1200 and height >= 600                          # not a 1800 x 396 strip
    for ax in figures[0].axes[1:]:
        ticks = [t for t in ax.get_yticks() if ax.get_ylim()[0] <= t <= ax.get_ylim()[1]]
        assert ticks and all(float(t).is_integer() for t in ticks), ticks


def test_heatmap_labels_contrast_with_their_cells_and_axes_carry_units():
    image = matplotlib.cm.ScalarMappable(norm=mcolors.Normalize(0, 1), cmap="viridis")
    assert plots_sweep._text_colour(image, 1.0) == "k" and plots_sweep._text_colour(image, 0.0) == "w"
    assert plots_sweep._text_colour(image, np.nan) == "k"
    assert plots_sweep.AXIS_LABELS["x_m_rate_max"].endswith("[m/s]") and "[m]" in plots_sweep.METRIC_LABELS["rms_error_m"]


def test_figure_text_escapes_control_characters_and_keeps_line_breaks():
    assert plots.figure_text("a\x1b[2Jb\nc\td") == "a\\x1b[2Jb\nc\\td"
    assert plots.figure_text("depth 5 m, ±2 %") == "depth 5 m, ±2 %"
