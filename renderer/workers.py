"""Kernels run at once on threads of their own (they release the GIL): renderer.jit's and the
replaying process's alike (renderer/jit_replayed.py), each thread count from whichever
renderer.jit the process uses."""

_pool = None


#: `items` below which one more worker costs more than it saves: handing a kernel to a pool
#: thread takes about 0.1-0.2 ms here, what a serial kernel spends on some 20,000 vertices or
#: faces (measured with raster.project and _setup_faces at 1 and 2 threads)
MIN_ITEMS_PER_WORKER = 20_000


def run_workers(kernel, *args, items=None):
    """kernel(worker, workers, *args) for worker = 0 .. workers - 1, at once on threads of
    their own (kernels release the GIL); `workers` is get_threads(), or fewer for a kernel of
    only `items` items (one worker per MIN_ITEMS_PER_WORKER). Returns when all are done; the
    first exception any of them raised is raised here. The kernels' results do not depend on
    `workers`."""
    global _pool
    from . import jit
    workers = jit.get_threads()
    if items is not None:
        workers = max(1, min(workers, items // MIN_ITEMS_PER_WORKER))
    if workers == 1:
        kernel(0, 1, *args)
        return
    from concurrent.futures import ThreadPoolExecutor
    if _pool is None or _pool._max_workers < workers:
        _pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="shadeline")
    futures = [_pool.submit(kernel, w, workers, *args) for w in range(1, workers)]
    kernel(0, workers, *args)
    for f in futures:
        f.result()


def stop_workers():
    """End run_workers' idle threads (a later call starts new ones)."""
    global _pool
    if _pool is not None:
        _pool.shutdown(wait=True)
        _pool = None


