"""Each figure's structure, read from matplotlib's objects: what it shows, not its pixels.

``Figure.savefig`` is replaced by a recorder, so no PNG is written: the tests look at
the axes' labels (with units), legends, the shaded residual window and the titles.
"""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from bench.figure import MET, NOT_MET, ratio_figure
from shaped_control.cli import main
from shaped_control.commands._shared.run_figures import (
    WINDOW_LABEL,
    plot_comparison,
    plot_run,
    scenario_title,
)
from shaped_control.commands.identify.figures import FLOOR, plot_identification
from shaped_control.commands.modes.compute import study
from shaped_control.commands.modes.figures import plot_poles, plot_responses
from shaped_control.commands.sweep.figures import sweep_figures
from shaped_control.config import resolve_run, scenario_path
from shaped_control.core.identify import IdentificationSignals, identify
from shaped_control.core.metrics import RunSignals, compare_metrics
from shaped_control.core.simulation import simulate

UNIT = re.compile(r"\[[^\]]+\]")


@pytest.fixture
def figures(monkeypatch):
    """The figures the code under test saves, in order (nothing is written)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    saved = []
    monkeypatch.setattr(Figure, "savefig", lambda self, path, **_: saved.append(self))
    return saved


@pytest.fixture(scope="module")
def runs() -> dict[str, RunSignals]:
    """The README's PID pair, simulated offline."""
    return {
        name: simulate(resolve_run([scenario_path(name)]).scenario).signals()
        for name in ("pid_unshaped", "pid_zv")
    }


def labelled_lines(ax) -> list:
    return [line for line in ax.get_lines() if not line.get_label().startswith("_")]


def spans(ax) -> list[tuple[float, float]]:
    """The x extents of the axvspan patches of ``ax``."""
    out = []
    for patch in ax.patches:
        x = patch.get_x() if hasattr(patch, "get_x") else patch.get_xy()[0][0]
        out.append((float(x), float(x + patch.get_width())))
    return out


def check_axes(fig, *, units: bool = True) -> None:
    """Every visible panel has labelled axes (with a unit); a panel of several lines has
    each line named in a legend of the figure (one legend may serve a column's panels)."""
    named = {
        t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()
    }
    for ax in fig.axes:
        if not ax.get_visible() or ax.get_label() == "<colorbar>":
            continue
        assert ax.get_ylabel(), ax.get_title()
        if units:
            assert UNIT.search(ax.get_ylabel()), ax.get_ylabel()
        lines = labelled_lines(ax)
        if len(lines) > 1:
            assert all(any(line.get_label() in n for n in named) for line in lines), ax.get_ylabel()


def overlapping(texts) -> bool:
    boxes = [t.get_window_extent() for t in texts if t.get_text()]
    return any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])


def test_the_comparison_shows_the_reported_residual_in_its_shaded_window(figures, runs):
    metrics = compare_metrics(runs)
    plot_comparison(runs, Path("unused.png"), metrics, "run")
    (fig,) = figures
    check_axes(fig)
    assert fig.get_suptitle() == "run"
    window = metrics["pid_zv"].residual.window_s
    by_label = {ax.get_ylabel().split("[")[0].strip(): ax for ax in fig.axes}
    deflection = by_label["deflection x2 - x1"]
    assert spans(deflection) == [pytest.approx(window)]
    assert WINDOW_LABEL in [t.get_text() for t in deflection.get_legend().get_texts()]
    zoom = by_label["|x2 - x1|"]
    assert zoom.get_xlim() == pytest.approx(window) and zoom.get_yscale() == "log"
    legend = [t.get_text() for t in zoom.get_legend().get_texts()]
    for name, m in metrics.items():  # the report's number, in the figure
        assert f"{name}: {1e3 * m.residual.residual_vibration:.3g} mm" in legend
    effort = next(ax for ax in fig.axes if ax.get_ylabel().startswith("|effort|"))
    assert effort.get_ylim()[1] == pytest.approx(1.1 * runs["pid_zv"].umax_n)
    for line in labelled_lines(effort)[:2]:  # a moving peak: no 1 ms spikes left
        assert np.all(line.get_ydata() >= 0.0) and line.get_linewidth() < 1.0


def test_a_run_figure_shades_the_window_its_report_gives(figures, runs):
    window = compare_metrics(runs)["pid_zv"].residual.window_s
    plot_run(runs["pid_zv"], "pid_zv", Path("unused.png"), window)
    (fig,) = figures
    check_axes(fig)
    shaded = [ax for ax in fig.axes if spans(ax)]
    assert len(shaded) == 3 and all(spans(ax) == [pytest.approx(window)] for ax in shaded)
    assert fig.axes[0].get_title() == "pid_zv"


def test_simulate_titles_its_figure_with_what_was_run(figures, tmp_path, capsys):
    assert (
        main(
            [
                "simulate",
                "--params-file",
                "smc_zvd",
                "-p",
                "shaper.type=ei",
                "--plot",
                str(tmp_path),
            ]
        )
        == 0
    )
    capsys.readouterr()
    (fig,) = figures
    title = fig.axes[0].get_title()
    assert title.startswith("smc_zvd with -p shaper.type=ei: EI shaper (")
    assert "SMC" in title and "ZVD" not in title
    check_axes(fig)


def test_a_title_names_the_plant_changes():
    run = resolve_run([scenario_path("pid_unshaped")], values={"plant": {"m2_kg": 0.2}})
    assert scenario_title("x", run.scenario) == "x: unshaped, PID; plant m2_kg 0.2"


def test_identify_labels_close_modes_apart_and_explains_the_band(figures):
    config = resolve_run([scenario_path("commissioning")])
    signals = IdentificationSignals.of_simulation(simulate(config.scenario), config.scenario)
    result = identify(signals, use=("effort", "x1"))
    assert len(result.modes) >= 2
    plot_identification(result, "commissioning: identified modes", Path("unused.png"))
    (fig,) = figures
    fig.canvas.draw()
    spectrum = fig.axes[0]
    assert not overlapping(spectrum.texts)
    assert spectrum.get_ylim()[0] == FLOOR
    legend = " ".join(t.get_text() for t in spectrum.get_legend().get_texts())
    assert "not searched" in legend and "structural mode" in legend
    check_axes(fig, units=False)
    assert all(UNIT.search(ax.get_ylabel()) for ax in fig.axes[1:])


def test_modes_z_plane_is_square_and_its_ticks_are_readable(figures, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    result = study(None, [], "zv", 0.0)
    plot_poles(result, Path("unused.png"))
    plot_responses(result, Path("unused.png"))
    poles, responses = figures
    poles.canvas.draw()
    z_plane = poles.axes[1]
    box = z_plane.get_position()  # after the layout and the box aspect are applied
    width, height = poles.get_size_inches()
    assert 0.8 < (box.width * width) / (box.height * height) < 1.25
    assert not overlapping(z_plane.get_xticklabels())
    assert not overlapping(z_plane.get_yticklabels())
    check_axes(responses)
    window = next(iter(result.metrics.values())).residual.window_s
    assert spans(responses.axes[0]) == [pytest.approx(window)]


def test_heat_maps_tick_the_grid_share_a_scale_and_leave_out_constant_panels(figures, tmp_path):
    arm = SimpleNamespace(name="box", keys=["plant.m1_kg", "plant.k1_n_m", "shaper.type"])
    records = [
        {
            "plant.m1_kg": m1, "plant.k1_n_m": k1, "shaper.type": kind,
            "residual_vibration": 1e-3 * m1 * k1 * (2 if kind == "zv" else 1),
            "reduction": 0.9, "m1.rms_error": 1e-3 * m1, "effort.peak": 75.0,
        }
        for m1 in (2.0, 5.0, 8.0) for k1 in (1.0, 4.0) for kind in ("zv", "zvd")
    ]  # fmt: skip
    sweep_figures([arm], {"box": records}, tmp_path, random=False, study=None)
    assert len(figures) == 4  # a figure per metric, a panel per shaper
    residual, reduction, _, effort = figures
    panels = [ax for ax in residual.axes if ax.get_label() != "<colorbar>"]
    assert len(panels) == 2 and len(residual.axes) == 3  # one shared colour bar
    assert {tuple(ax.collections[0].get_clim()) for ax in panels} == {(2.0, 64.0)}
    for ax in panels:
        assert list(ax.get_xticks()) == [2.0, 5.0, 8.0]
        assert list(ax.get_yticks()) == [1.0, 4.0]
    for constant in (reduction, effort):  # the same everywhere: named, not drawn
        assert "left out, constant" in constant.get_suptitle()
        assert not any(ax.get_visible() for ax in constant.axes)


def test_bench_ratios_have_a_title_a_legend_and_target_colours(figures):
    comparisons = [
        {"name": "fast", "target": ">= 1 x ref", "target_ratio": 1.0, "met": True,
         "ratio": {"ref": 2.0, "other": 0.5}},
        {"name": "slow", "target": ">= 1 x ref", "target_ratio": 1.0, "met": False,
         "ratio": {"ref": 0.5}},
    ]  # fmt: skip
    ratio_figure(comparisons, Path("unused.png"), "bench (tiny)")
    (fig,) = figures
    (ax,) = fig.axes
    from matplotlib.colors import to_rgba

    colours = [bar.get_facecolor() for bar in ax.patches]
    assert colours == [to_rgba(MET), to_rgba("0.7"), to_rgba(NOT_MET)]
    assert ax.get_title() == "bench (tiny)" and ax.get_xlabel()
    (shown,) = fig.legends  # below the axes, the figure's own
    legend = [t.get_text() for t in shown.get_texts()]
    assert {"target met", "target not met"} <= set(legend)
