"""Critical time step estimate (DESIGN §1.12)."""
from __future__ import annotations

import numpy as np


def critical_time_step(m: np.ndarray, bi: np.ndarray, bj: np.ndarray, kn: np.ndarray,
                       kt: np.ndarray | None = None, inertia=None, r=None) -> float:
    """min over bonds of √(m*/k_n) [s], m* = m_i m_j/(m_i + m_j): the period scale of the
    stiffest bond. Multiply by a safety factor (solver.safety_factor, default 0.7) to get Δt."""
    if len(bi) == 0:
        raise ValueError("no bonds: cannot estimate a time step")
    mstar = m[bi] * m[bj] / (m[bi] + m[bj])
    return float(np.sqrt(np.min(mstar / kn)))
