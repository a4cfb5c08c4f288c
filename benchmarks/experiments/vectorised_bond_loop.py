"""Does a vectorised bond kernel pay? Times the intact-bond loop of vectorised_bond_loop.diff.

The patch (session 13, not adopted; it applies to main at 732af28 and later until the kernels
change) stores the bonds' and contacts' vectors component-major ([3, nb] in the kernels), makes
the pair functions return flat tuples inlined at numba's IR level, and splits the bond kernel
into an intact-bond loop with no bond-dependent branch (``intact_bonds``) and a general loop over
the rest. LLVM's loop vectoriser then turns ``intact_bonds`` into AVX2 code. Run, from a
worktree with the patch applied (``git worktree add /tmp/vec && cd /tmp/vec && git apply
benchmarks/experiments/vectorised_bond_loop.diff``):

    NUMBA_NUM_THREADS=1 NUMBA_CACHE_DIR=$(mktemp -d) PYTHONPATH=src \\
        python benchmarks/experiments/vectorised_bond_loop.py [scalar]

``scalar`` sets LLVM's ``-force-vector-width=1`` before anything compiles, so the same source is
compiled without the loop vectoriser. Prints the packed (ymm/zmm) double-precision instructions of
the compiled loop, whether its array arguments are ``noalias`` (no runtime alias checks needed),
and the best of 7 blocks of 50 calls [ms] on a 2,000-sphere UCS specimen after 20 steps.
Session 13's figures are in benchmarks/RESULTS.md: the vector code is no faster.
"""
from __future__ import annotations

import re
import sys
import time

import llvmlite.binding as llvm

if "scalar" in sys.argv[1:]:
    llvm.set_option("", "-force-vector-width=1")

from nldem.bonds import _kernels as K  # noqa: E402
from nldem.io.config import load_config  # noqa: E402
from nldem.scenarios.runner import build  # noqa: E402

#: a packed double-precision AVX instruction on a ymm or zmm register
PACKED = r"v[a-z0-9]+pd\s+%[yz]mm"


def main() -> None:
    if not hasattr(K, "intact_bonds"):
        sys.exit("nldem.bonds._kernels has no intact_bonds: apply vectorised_bond_loop.diff first")
    scen, sim, _ = build(load_config("ucs", ["specimen.count=2000", "loading.velocity=0.05"]))
    sim.run(20)
    P, B = sim.p.kernel(), sim.b.kernel()
    K.intact_bonds(P, B, sim.law, sim.dt)
    ir = "\n".join(K.intact_bonds.inspect_llvm().values())
    body = [ln for ln in ir.splitlines()
            if ln.startswith("define") and "parfor_gufunc" in ln and "__gufunc__" not in ln]
    asm = "\n".join(K.intact_bonds.inspect_asm().values())
    packed = len(re.findall(PACKED, asm))
    best = 1e9
    for _ in range(7):
        t = time.perf_counter()
        for _ in range(50):
            K.intact_bonds(P, B, sim.law, sim.dt)
        best = min(best, (time.perf_counter() - t) / 50)
    print(f"{'scalar' if 'scalar' in sys.argv[1:] else 'vector'}: "
          f"packed {packed}, "
          f"noalias attributes {sum(ln.count('noalias') for ln in body)}, "
          f"{best * 1e3:.3f} ms for {sim.b.nb} bonds")


if __name__ == "__main__":
    main()
