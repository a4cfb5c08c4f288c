"""runner.build: the time step from the critical estimate, which stays the runner's own."""
import pytest

from nldem.integrate.timestep import critical_time_step
from nldem.io.config import load_config
from nldem.scenarios.runner import build

TINY_UCS = ["specimen.count=300", "output.vtk_frames=0", "output.plot=false",
            "output.progress=false"]


def test_build_sets_the_time_step_from_the_critical_estimate_without_attaching_it():
    cfg = load_config("ucs", TINY_UCS)
    _, sim, extra = build(cfg)
    p, b = sim.p, sim.b
    dt_crit = critical_time_step(p.m, b.i, b.j, b.kn)
    assert 1e-8 < dt_crit < 1e-4  # seconds
    assert extra["critical_time_step"] == dt_crit
    assert sim.dt == pytest.approx(cfg["solver"]["safety_factor"] * dt_crit, rel=1e-15)
    assert "critical_time_step" not in vars(sim)  # Simulation computes its own (a property)
