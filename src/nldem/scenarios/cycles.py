"""Unload–reload loops of the displacement-controlled compression tests (``ucs``,
``triaxial``), set by ``loading.cycles`` (axial strains, increasing) and ``loading.unload_to``.

When the strain first reaches the k-th level ε_k, the plates reverse (they separate at the
loading velocity) until the load has fallen to ``unload_to`` × its value at ε_k, then close
again at the loading velocity. The load is the test's own (the UCS's axial stress, the triaxial
test's deviatoric stress). Each loop reports its top (ε_top, σ_top: where unloading started),
its bottom (ε_bot, σ_bot: where it turned back) and the secant modulus
E_sec = (σ_top − σ_bot)/(ε_top − ε_bot) [Pa]. The stop rule is off from the start of an
unloading until the strain is back at ε_top (the load is below the peak there by design).

The history's ``cycle_phase`` says what the plates did to reach each row: 0 loading on the
virgin curve, 1 unloading, 2 reloading up to ε_top (the fits of the apparent E take the rows of
phase 0 only). A checkpoint keeps the state (:attr:`Cycles.state`), so a run resumed inside a
loop finishes it.
"""
from __future__ import annotations

from ..errors import ConfigError


def check_cycles(cfg) -> list[float]:
    """The strain levels of ``loading.cycles``, refused (ConfigError naming the key) unless
    strictly increasing and below ``stop.max_strain``, and ``loading.unload_to`` unless in
    (0, 1) when there are loops."""
    levels = list(cfg["loading"]["cycles"])
    u = cfg["loading"]["unload_to"]
    if levels and not 0.0 < u < 1.0:
        raise ConfigError(f"loading.unload_to = {u!r}: must be in (0, 1), the fraction of the "
                          f"load at which a loop turns back")
    for a, b in zip(levels, levels[1:]):
        if not b > a:
            raise ConfigError(f"loading.cycles = {levels!r}: the strain levels must be strictly "
                              f"increasing ({b!r} after {a!r})")
    if levels and levels[-1] >= cfg["stop"]["max_strain"]:
        raise ConfigError(f"loading.cycles = {levels!r}: the last level must be below "
                          f"stop.max_strain = {cfg['stop']['max_strain']!r}")
    return levels


class Cycles:
    """The state machine of the loops; ``set_velocity(sim, v)`` moves the plates (relative
    closing velocity v [m/s], negative to open)."""

    def __init__(self, levels, unload_to: float, velocity: float, set_velocity):
        self.levels = list(levels)
        self.unload_to = float(unload_to)
        self.velocity = float(velocity)
        self.set_velocity = set_velocity
        self.k = 0
        self.unloading = False
        self.reloading = False
        self.top = None
        self.loops: list[dict] = []

    @property
    def phase(self) -> int:
        """0 loading (virgin curve), 1 unloading, 2 reloading to the top of the last loop."""
        return 1 if self.unloading else 2 if self.reloading else 0

    @property
    def state(self) -> dict:
        """What a checkpoint keeps (JSON types)."""
        return {"k": self.k, "unloading": self.unloading, "reloading": self.reloading,
                "top": list(self.top) if self.top is not None else None,
                "loops": [dict(x) for x in self.loops]}

    @state.setter
    def state(self, d: dict) -> None:
        self.k = int(d["k"])
        self.unloading, self.reloading = bool(d["unloading"]), bool(d["reloading"])
        self.top = tuple(d["top"]) if d["top"] is not None else None
        self.loops = [dict(x) for x in d["loops"]]

    @property
    def active(self) -> bool:
        """True from the start of an unloading until the strain is back at its top."""
        return self.unloading or self.reloading

    def update(self, sim, strain: float, load: float) -> None:
        """Called every history row with the current strain [-] and load [Pa]."""
        if self.unloading:
            if load <= self.unload_to * self.top[1]:
                es, ss = self.top
                self.loops.append({"strain_top": es, "stress_top": ss, "strain_bottom": strain,
                                   "stress_bottom": load,
                                   "secant_modulus": (ss - load) / (es - strain) if es != strain
                                   else float("nan")})
                self.unloading, self.reloading = False, True
                self.set_velocity(sim, self.velocity)
            return
        if self.reloading:
            if strain >= self.top[0]:
                self.reloading = False
            return
        if self.k < len(self.levels) and strain >= self.levels[self.k]:
            self.k += 1
            self.top = (strain, load)
            self.unloading = True
            self.set_velocity(sim, -self.velocity)


class CyclesMixin:
    """``cycles_state``: the :class:`Cycles` state for the checkpoint (a scenario attribute
    listed in :data:`nldem.checkpoint.SCENARIO_STATE`)."""

    @property
    def cycles_state(self):
        c = getattr(self, "cycles", None)
        return c.state if c is not None else None

    @cycles_state.setter
    def cycles_state(self, d) -> None:
        if d is not None and getattr(self, "cycles", None) is not None:
            self.cycles.state = d

    def cycles_summary(self, young: float) -> list[dict]:
        """The loops, each with ``secant_over_young`` = E_sec / ``young`` (the apparent E)."""
        out = []
        for loop in (self.cycles.loops if self.cycles is not None else []):
            d = dict(loop)
            d["secant_over_young"] = (d["secant_modulus"] / young if young and young == young
                                      else float("nan"))
            out.append(d)
        return out
