"""labkit.plots.maps: the drawn data are the study's numbers; labels and units are there."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from labkit import plots, studies  # noqa: E402


@pytest.fixture(scope="module")
def bounds(model, params):
    return studies.stability_boundaries(model, params, "l2t", np.linspace(-1, 2, 31), v_max=200.0)


def test_boundaries_drawn_as_computed(bounds):
    fig, ax = plt.subplots()
    h = plots.plot_stability_boundaries(bounds, ax=ax, marks=(0.0, 0.5))
    (value, speed), = bounds.handover
    for kind in ("oscillatory", "divergent"):
        solid, dashed = h[kind]
        x, y = solid.get_xdata(), solid.get_ydata()
        branch = getattr(bounds, kind)
        on_grid = np.isin(x, bounds.values)
        first = bounds.kind == kind
        np.testing.assert_array_equal(np.isfinite(y[on_grid]), first & np.isfinite(branch))
        np.testing.assert_array_equal(y[on_grid][first], branch[first])
        assert y[x == value] == speed  # the solid branches meet at the hand-over point
        # where the other kind comes first, this branch is dashed (where it exists)
        other = ~first & np.isfinite(branch)
        np.testing.assert_array_equal(dashed.get_ydata()[on_grid][other], branch[other])
    (dot,) = h["handover"]
    assert (dot.get_xdata()[0], dot.get_ydata()[0]) == (value, speed)
    labels = [t.get_text() for _, t in h["marks"]]
    k0, k5 = (int(np.argmin(abs(bounds.values - v))) for v in (0.0, 0.5))
    assert labels == [f"l2t = 0\n{bounds.critical[k0]:.1f} m/s",
                      f"l2t = 0.5\n{bounds.critical[k5]:.1f} m/s"]
    assert "[m]" in ax.get_xlabel() and "[m/s]" in ax.get_ylabel()
    assert h["kmh_axis"].get_ylabel() == "[km/h]"
    texts = ax.get_legend().get_texts()
    assert {"oscillatory (the critical speed)", "divergent (the critical speed)"} <= \
        {t.get_text() for t in texts}
    plt.close(fig)


def test_trailer_scale_axis_is_logarithmic(model, params):
    b = studies.stability_boundaries(model, params.with_trailer_com(0.5), "trailer_scale",
                                     np.geomspace(0.25, 4, 9))
    fig, ax = plt.subplots()
    h = plots.plot_stability_boundaries(b, ax=ax, marks=(1.0, (2.0, "Task 6c: ×2")))
    assert ax.get_xscale() == "log" and "m_t" in ax.get_xlabel()
    assert h["marks"][0][1].get_text().startswith("trailer_scale = 1\n")
    line, text = h["marks"][1]  # a named mark: its line at the value, its name, no speed
    assert line.get_xdata()[0] == 2.0 and text.get_text() == "Task 6c: ×2"
    # only the divergent branch is ever the critical speed here: no legend entry for the other
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "divergent (the critical speed)" in legend
    assert "oscillatory (the critical speed)" not in legend
    plt.close(fig)


def test_sensitivity_bars_are_the_elasticities(model, params):
    s = [studies.critical_speed_sensitivities(model, p, names=["mc", "l2t", "kt"])
         for p in (params, params.with_trailer_com(0.5))]
    fig, ax = plt.subplots()
    h = plots.plot_sensitivities(s, ["l2t = 0", "l2t = 0.5 m"], ax=ax)
    for bars, sens in zip(h["bars"], s, strict=True):
        np.testing.assert_array_equal([b.get_height() for b in bars], sens.elasticity)
    ticks = [t.get_text() for t in ax.get_xticklabels()]
    assert ticks[0] == "$m_c$" and "per % of $L_t$" in ticks[1]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend[0] == f"l2t = 0: {s[0].critical.vx:.1f} m/s, oscillatory"
    with pytest.raises(ValueError, match="labels"):
        plots.plot_sensitivities(s, ["one"], ax=ax)
    plt.close(fig)


def test_registered_in_plots():
    assert "plot_stability_boundaries" in plots.__all__ and "plot_sensitivities" in dir(plots)
