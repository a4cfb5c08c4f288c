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
