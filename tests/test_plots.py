"""PNG outputs: scenario plots get the simulation explicitly; damage maps' colour bar."""
import numpy as np
import pytest

TINY_UCS = ["specimen.count=300", "loading.velocity=0.5", "output.vtk_frames=0",
            "output.plot=false", "output.progress=false"]


@pytest.fixture(scope="module")
def built_ucs():
    from nldem.io.config import load_config
    from nldem.scenarios.runner import build

    scen, sim, _ = build(load_config("ucs", TINY_UCS))
    sim.run(200)
    return scen, sim


def test_plot_takes_the_simulation_and_needs_no_summarize_first(tmp_path, built_ucs):
    scen, sim = built_ucs
    sim.b.intact[:40] = 0  # some damage to map
    history = {"strain": np.linspace(0, 1e-3, 5), "stress": np.linspace(0, 2e7, 5)}
    scen.plot(sim, history, tmp_path / "ucs.png")  # a fresh scenario: summarize never ran
    assert not hasattr(scen, "_sim")
    for name in ("ucs.png", "ucs_damage.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("extent", [(0.1, 0.1, 0.1), (0.1, 0.1, 0.2), (0.3, 0.1, 0.1)])
def test_damage_map_colour_bar_is_as_tall_as_the_plot(extent):
    import matplotlib.pyplot as plt

    from nldem.plots import damage_figure

    rng = np.random.default_rng(1)
    x = (rng.random((400, 3)) - 0.5) * np.array(extent)
    r = np.full(400, 0.006)
    fig = damage_figure(x, r, rng.random(400), normal_axis=1)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax, cax = fig.axes
    box, bar = ax.get_window_extent(renderer), cax.get_window_extent(renderer)
    plt.close(fig)
    w, h = extent[0], extent[2]  # the x-z plane is drawn
    assert box.width / box.height == pytest.approx(w / h, rel=0.1)  # equal aspect (data ± r)
    assert bar.height == pytest.approx(box.height, abs=1.0)  # pixels
    assert bar.y0 == pytest.approx(box.y0, abs=1.0)
    assert box.x1 < bar.x0 < box.x1 + 0.1 * box.width  # beside it, to the right
