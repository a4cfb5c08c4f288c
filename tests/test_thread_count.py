"""A run's history.csv does not depend on the number of numba threads, to the last bit (the
engine state is checked the same way in test_independent_checks:
test_thread_count_does_not_change_the_result).

Every kernel gathers per particle or writes per bond (no scatter, no order-dependent reduction),
and the one sum over particles in the history (the kinetic energy) is serial. Two processes,
because this test process is held to one thread (conftest)."""
import os
import subprocess
import sys

TINY_UCS = ["specimen.count=600", "loading.velocity=0.5", "output.vtk_frames=0",
            "output.plot=false", "output.progress=false", "solver.threads=0"]


def _history(out, threads):
    code = ("from nldem.scenarios.runner import run; "
            f"s = run('ucs', {TINY_UCS!r}, out_dir={str(out)!r}, quiet=True); "
            "print(s['threads'])")
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert int(done.stdout.split()[-1]) == threads
    return (out / "history.csv").read_bytes()


def test_one_and_two_threads_write_the_same_history(tmp_path):
    one = _history(tmp_path / "one", 1)
    two = _history(tmp_path / "two", 2)
    assert len(one.splitlines()) > 20
    assert one == two
