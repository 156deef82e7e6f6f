"""The run figures (`sim`, bag_report, the demo): every one shows data, the estimates the law's.

A figure shows data when each of its axes draws a line with finite points
(`figure_check.axes_without_data`). The estimates figure has one panel per
estimate of the law that ran, labelled with the estimate's name and unit,
and is not drawn for a law without estimates.
"""

import matplotlib
import numpy as np
import pytest
from figure_check import axes_without_data

from omni_polar_control.core.controllers import ControllerConfig, ControllerKind, Preset
from omni_polar_control.plants.base import PlantKind
from omni_polar_control.sim.run_files import (
    estimate_label,
    figures,
    latency_histogram_figure,
    write_figures,
)
from omni_polar_control.sim.scenarios import SCENARIOS
from omni_polar_control.sim.simulate import SimOptions, simulate

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def short_run(kind, scenario="ellipse-robot", plant=PlantKind.RIGID_BODY):
    sc = SCENARIOS[scenario].with_changes(duration_s=1.0, settle_time_s=0.5, plant_kind=plant)
    return simulate(sc, kind, ControllerConfig.preset(Preset.PRACTICAL), SimOptions())


def drawn(run):
    out = dict(figures(run))
    try:
        return {name: (axes_without_data(fig), [ax.get_ylabel() for ax in fig.axes])
                for name, fig in out.items()}
    finally:
        for fig in out.values():
            plt.close(fig)


def test_platform_law_figures_all_show_data_and_its_own_estimates():
    figs = drawn(short_run(ControllerKind.PLATFORM))
    assert set(figs) >= {"xy", "errors", "voltages", "estimates"}, set(figs)
    for name, (empty, _) in figs.items():
        assert not empty, f"{name}: axes without data: {empty}"
    assert figs["estimates"][1] == ["mass [kg]", "yaw inertia [kg·m²]",
                                    "viscous friction [N·m·s/rad]", "Coulomb friction [N·m]"]


def test_adaptive_law_estimates_are_alpha_beta_f_with_the_true_values():
    run = short_run(ControllerKind.ADAPTIVE, plant=PlantKind.EQ11)
    figs = dict(figures(run))
    try:
        est = figs["estimates"]
        # The practical preset estimates the wheel disturbance f too.
        assert [ax.get_ylabel() for ax in est.axes] == ["α̂ [rad/(s²·V)]", "β̂ [1/s]",
                                                        "f̂ [rad/s²]"]
        assert not axes_without_data(est)
        # The eq11 plant knows its true alpha, beta: drawn beside their estimates.
        assert [len(ax.get_lines()) for ax in est.axes] == [2, 2, 1]
    finally:
        for fig in figs.values():
            plt.close(fig)


@pytest.mark.parametrize("kind", [ControllerKind.ROBUST, ControllerKind.CARTESIAN_PI])
def test_law_without_estimates_gets_no_estimates_figure(tmp_path, kind):
    run = short_run(kind)
    assert not run.estimates
    paths = write_figures(run, tmp_path)
    assert {p.stem for p in paths} == {"xy", "errors", "voltages"}
    assert not (tmp_path / "estimates.png").exists()


def test_estimate_series_all_nan_is_left_out():
    run = short_run(ControllerKind.PLATFORM)
    run.estimates = {"coulomb_hat": np.full(len(run.t), np.nan)}
    assert "estimates" not in drawn(run)


def test_unknown_estimate_names_keep_their_name_and_a_unit_from_the_suffix():
    assert estimate_label("excite_distance_m") == "excitation distance [m]"
    assert estimate_label("lag_s") == "lag_s [s]"
    assert estimate_label("gain") == "gain [1]"


def test_latency_histogram_shows_data():
    fig = latency_histogram_figure(np.linspace(1e-3, 3e-3, 200))
    try:
        assert not axes_without_data(fig)
    finally:
        plt.close(fig)
    assert latency_histogram_figure([np.nan]) is None
