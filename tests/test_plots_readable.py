"""Plots people can read: on the envelope map every region label stays inside the axes (none
covers the axis labels) and the legend says which limit stops the trim; on the pole map the
poles near the origin are drawn again in a zoomed inset and the title names only what is drawn."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")
xr = pytest.importorskip("xarray")

from hsv_casadi.plots.envelope import envelope_figure  # noqa: E402


def _map() -> xr.Dataset:
    mach, alt = np.linspace(5.0, 12.0, 15), np.linspace(60e3, 110e3, 11)
    status = np.full((15, 11), "converged", dtype=object)
    reason = np.full((15, 11), "trimmed", dtype=object)
    status[0, :] = "combustor-choked"  # the left column: its label used to cover the altitude axis label
    reason[0, :] = "the combustor chokes"
    status[:, 0] = "exhaust-over-expanded"  # the bottom row
    reason[:, 0] = "Pe < P_inf"
    status[9:, :3] = "limit"
    reason[9:, :3] = "no level trim: alpha is at its lower limit; with the fixed T0 = 2000 R"
    return xr.Dataset({"status": (("mach", "altitude"), status), "reason": (("mach", "altitude"), reason)},
                      coords={"mach": mach, "altitude": alt}, attrs={"case": "synthetic"})


def test_envelope_labels_stay_inside_the_axes_and_the_legend_names_the_limit():
    fig = envelope_figure(_map(), "trimmable")
    fig.canvas.draw()
    ax = fig.axes[0]
    box = ax.get_window_extent()
    texts = [t for t in ax.texts if t.get_text()]
    assert {t.get_text() for t in texts} >= {"combustor-choked", "exhaust-over-expanded", "limit"}
    for t in texts:
        ext = t.get_window_extent()
        assert box.x0 - 1 <= ext.x0 and ext.x1 <= box.x1 + 1 and box.y0 - 1 <= ext.y0 and ext.y1 <= box.y1 + 1, \
            (t.get_text(), ext, box)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    n_limit = int(np.sum(_map().status.values == "limit"))
    assert f"limit: alpha at its lower limit ({n_limit})" in legend


def test_the_pole_map_zooms_on_the_origin_and_names_what_it_draws(paper_model):
    from hsv_casadi import classify_modes, nonlinear_state_space
    from hsv_casadi.plots.figures import new_figure
    from hsv_casadi.plots.modes import NEAR_ORIGIN, _pole_map

    lin = nonlinear_state_space(paper_model, paper_model.vehicle.nominal)
    cls = classify_modes(lin)
    fig = new_figure(5, 4)
    ax = fig.add_subplot(1, 1, 1)
    _pole_map(ax, cls, None)
    assert ax.get_title() == "poles (x)"
    insets = ax.child_axes
    assert len(insets) == 1
    near = [s for s in cls.eigenvalues if abs(s) <= NEAR_ORIGIN * max(abs(cls.eigenvalues))]
    assert len(near) >= 2  # the phugoid pair and the structural zero
    lo, hi = insets[0].get_xlim()
    assert all(lo < s.real < hi for s in near) and hi - lo < 0.2 * np.ptp([s.real for s in cls.eigenvalues])
