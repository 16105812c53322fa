"""sb3_gae.plots: the shared figure, curve and save primitives."""

from __future__ import annotations

import matplotlib
import numpy as np

from sb3_gae import plots


def test_figure_is_agg_and_leaves_pyplot_alone(tmp_path):
    backend = matplotlib.get_backend()
    fig, axes = plots.figure(1, 3, size=(6.0, 2.0))
    assert axes.shape == (1, 3)  # always 2-d
    assert type(fig.canvas).__name__ == "FigureCanvasAgg"
    assert matplotlib.get_backend() == backend
    assert tuple(fig.get_size_inches()) == (6.0, 2.0)


def test_curve_draws_the_mean_and_the_band(tmp_path):
    fig, axes = plots.figure(1, 1, size=(3.0, 2.0))
    ax = axes[0, 0]
    x, mean, spread = np.array([0.0, 1.0, 2.0]), np.array([1.0, 3.0, 2.0]), np.array([0.5, 1.0, 0.25])
    color = plots.curve(ax, x, mean, spread, label="run", color="tab:red")
    (line,) = ax.get_lines()
    np.testing.assert_array_equal(line.get_ydata(), mean)
    assert line.get_label() == "run" and color == "tab:red"
    (band,) = ax.collections
    ys = band.get_paths()[0].vertices[:, 1]
    assert np.isclose(ys.min(), (mean - spread).min()) and np.isclose(ys.max(), (mean + spread).max())
    plots.curve(ax, x, mean)  # without a spread: a line only
    assert len(ax.get_lines()) == 2 and len(ax.collections) == 1
    plots.finish_axes(ax, legend_fontsize=7)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["run"]
    path = plots.save(fig, tmp_path / "new" / "folder" / "c.png", dpi=50)
    assert (tmp_path / "new" / "folder" / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path == str(tmp_path / "new" / "folder" / "c.png")
