import os
import tempfile

# Tests compile into a per-session engine cache unless the user points elsewhere, so a stale
# user cache never hides a build problem; numba's own cache lives beside the generated files.
os.environ.setdefault("POROSPH_CACHE_DIR", os.path.join(tempfile.gettempdir(), "porosph-test-cache"))

# Under pytest-xdist (the README's `-n 2`) each worker gets its share of the cores, so that the
# workers' numba thread pools do not oversubscribe the machine: a parallel region waits at its
# barrier for a thread that another process has descheduled (measured: a 14 s steady-solver test
# took 195 s beside a compiling worker). NUMBA_NUM_THREADS (the pool size) stays as it is, so a
# test may still ask for more threads; the default count is set when the session starts.
_WORKERS = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1)
if _WORKERS > 1:
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def pytest_configure(config):
    if _WORKERS > 1 and os.environ.get("PYTEST_XDIST_WORKER"):
        import numba
        numba.set_num_threads(max(1, min(numba.config.NUMBA_NUM_THREADS,
                                         (os.cpu_count() or 1) // _WORKERS)))
