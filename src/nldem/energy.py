"""The energy budget of a run: where the work of the walls goes.

Every term is accumulated inside the compiled loop, in the kernels that compute the forces (no
extra pass): each pair element (bond, unbonded contact, wall contact) adds the work its forces do
over the step's displacement, trapezoidal in the force — W = −½ Δt (P_old + P_new) with
P = f·(v_i − v_j) + t_i·ω_i + t_j·ω_j the power its forces deliver to the bodies and v the
velocities of the step (the ones that moved the particles) — so that a local linear bond holds
exactly ½ k δ². The integrator adds the same for the forces it applies itself (local damping, the
implicit part of the viscous damping, gravity). The kinetic energy of the balance is
½ m v⁻·v⁺ + ½ I ω⁻·ω⁺ per particle, v⁻ and v⁺ the velocities before and after the step: with
trapezoidal works the symplectic-Euler (leapfrog) step then conserves it exactly, and the budget
closes to rounding. Terms [J]:

* ``energy_external``: work of the walls (trapezoidal in their reaction) and of body forces;
* ``energy_kinetic``: translational and rotational (the measure above);
* ``energy_bonds``: elastic work done on the intact bonds (normal, tangential, moments and the
  non-local terms; not a state function with the paper's non-local terms, which derive from no
  potential; with ``bonds.formulation = "conservative"`` it includes the work of the correction
  energy's forces, and the sum is path-independent up to the integrator's rounding:
  :func:`stored_energy` gives the state functions);
* ``energy_contacts``: elastic work on unbonded contacts, broken bonds in contact and wall
  contacts, less what friction dissipated there;
* ``energy_viscous``, ``energy_local_damping``, ``energy_friction``: dissipated by the dashpots
  (and the integrator's implicit part), by Cundall local damping, by Coulomb sliding (the
  tangential spring's work beyond the change of the energy it holds, ½|F_t|²/k_t);
* ``energy_broken``: released by broken bonds, the elastic work each held when it broke, and
  dissipated by the damage of the softening bonds still intact (``B.d_soft``, Σ ψ⁰ ΔD: the
  energy a secant-damage spring loses as D grows; :mod:`nldem.failure.softening`). A softening
  bond that reached D = 1 released all the work done on it (G_b A for one pulled apart), which
  its break record then holds; ``energy_bonds`` counts the intact bonds' work less their
  ``d_soft``;
* ``energy_residual`` = W_ext + E_kin(0) − (E_kin + W_bonds + W_contacts + D_viscous + D_local +
  D_friction + D_broken), E_kin(0) the kinetic energy at the start (zero in the laboratory
  tests); ``energy_balance_error`` = |residual| / max |W_ext| over the run (the runner's).

Attribution, not closure, is approximate in two places: the step in which a bond breaks counts
its last intact force towards its work as a contact, and the lever arms of the last step's
torques are those of this step in the friction split.
"""
from __future__ import annotations

import numpy as np

TERMS = ("energy_external", "energy_kinetic", "energy_bonds", "energy_contacts",
         "energy_viscous", "energy_local_damping", "energy_friction", "energy_broken")


def budget(sim) -> dict:
    """The energy terms of a :class:`nldem.simulation.Simulation` so far [J], and
    ``energy_residual`` [J] (module docstring)."""
    p, b = sim.p, sim.b
    broken = b.intact == 0
    d_soft = float(np.sum(b.d_soft[~broken]))
    d_broken = float(np.sum(b.brk_energy[broken]))
    friction = float(np.sum(p.d_friction) + np.sum(b.d_friction))
    contacts = (float(np.sum(b.energy[broken])) - d_broken + float(np.sum(p.w_contact))
                - friction)
    out = {"energy_external": float(sim.work + np.sum(p.w_body)),
           "energy_kinetic": float(np.sum(p.ke)),
           "energy_bonds": float(np.sum(b.energy[~broken])) - d_soft,
           "energy_contacts": contacts,
           "energy_viscous": float(np.sum(p.d_viscous) + np.sum(b.d_viscous)),
           "energy_local_damping": float(np.sum(p.d_local)),
           "energy_friction": friction,
           "energy_broken": d_broken + d_soft}
    out["energy_residual"] = (out["energy_external"] + sim.energy_initial
                              - sum(out[k] for k in TERMS[1:]))
    return out


def stored_energy(sim) -> tuple[float, float]:
    """The elastic energy the intact bonds hold now [J], as state functions (not the work-based
    ``energy_bonds``): (springs and moments, ½ k_n δ² + ½ |F_t|²/k_t + ½ |M_bend|²/(c k_b) +
    ½ M_tw²/(c k_tw) (c the moment coefficient), the conservative formulation's correction
    energy Σ V_i W(E_i), 0 for "paper"). Walls and unbonded contacts are not included. With
    the conservative formulation, kinetic + these is what an undamped free specimen conserves
    (benchmarks/conservative.py drift)."""
    from .material import CONSERVATIVE, MOMENTS_ON

    b = sim.b
    ok = b.intact == 1
    d = np.linalg.norm(sim.p.x[b.i] - sim.p.x[b.j], axis=1)
    delta = b.d0 - d
    e = 0.5 * b.kn * delta**2 + 0.5 * np.einsum("ij,ij->i", b.ft, b.ft) / b.kt
    c = sim.law[MOMENTS_ON]
    if c != 0.0:
        tw = np.einsum("ij,ij->i", b.moment, b.normal)
        mb2 = np.einsum("ij,ij->i", b.moment, b.moment) - tw**2
        e += 0.5 * mb2 / (c * b.kb) + 0.5 * tw**2 / (c * b.ktw)
    corr = 0.0
    if sim.law[CONSERVATIVE] != 0.0:
        from .bonds.conservative import correction_energy

        corr = correction_energy(sim)
    return float(np.sum(e[ok])), corr
