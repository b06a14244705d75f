"""Many images from one command: the frames of animations and several scenes, rendered in this
process, by local worker processes (`--jobs N`) or on a Dask cluster (`--scheduler`).

This module knows nothing of pixels. `plan` turns the command line into jobs, each records
in: a frame's validated scene and the name of its image; every frame of every scene is
validated (and its output checked) before anything renders. `run` schedules one call per
job, `render_file.render_image` (an image out), and writes the image with
`render_file.write_rendered`:
- here: one after another, reusing what did not change between them (pipeline.REUSE:
  meshes, geometry, shadow maps, kernels, memory), each image written on a thread of its
  own while the next renders;
- `--jobs N`: N worker processes (spawned), each with its share of the cores, each running
  `render_file.render_to_file` for the job it is handed; a worker that dies is replaced and
  its image tried again (with --retries) or reported failed;
- `--scheduler`: one Dask task per image (`render_remote`), the scene records and any mesh
  file's arrays shipped with it, so workers need shadeline but not the scene's files; the
  images come back and this process writes them, as they complete.
An image too large for `--max-memory` (its job's `band_plan` is banded) is made by
`render_file.render_to_file`, streamed to its file band by band: here, in a worker process,
or with `--scheduler` its bands on the cluster (bands.cluster_bands), written here in order.
An image that fails does not stop the rest; `run` returns the failures.
"""
import os
import threading
import time
import traceback
from dataclasses import dataclass, field

from . import frames as frame_names
from . import render_file
from .errors import RenderError, ResourceError, ShadelineError
from .frames import UsageError

DEFAULT_RETRIES_LOCAL = 0
DEFAULT_RETRIES_SCHEDULER = 2


@dataclass(frozen=True)
class Job:
    """One image to make: the frame's validated scene (shading override applied), its
    output file (and the files beside it), and how it is made (bands.BandPlan: in one piece
    or in bands; None: made from the options when rendered)."""
    scene: object
    output: str
    files: tuple
    load_seconds: float = 0.0
    band_plan: object = None

    @property
    def banded(self):
        return self.band_plan is not None and self.band_plan.banded

    @property
    def label(self):
        return f"{self.output} ({self.scene.path} frame {self.scene.frame})"


@dataclass
class Plan:
    jobs: list                        # the images to render, in order
    images: int                       # every image of the run, done or not
    skipped: list = field(default_factory=list)     # frames.Image already complete (--resume)
    removed: list = field(default_factory=list)     # temporaries --resume removed
    options: object = None            # the ImageOptions the jobs were planned with


@dataclass
class Failure:
    job: Job
    message: str
    exit_code: int = 1                # 2: the input's fault (found only while rendering)
    traceback: str = ""
    error: BaseException = None       # the exception itself, where this process has it


# ---------------------------------------------------------------------------------------
# Which images

def shared_budget(options, workers):
    """The options each of `workers` processes rendering at once on this machine gets: the
    frame buffers' budget (`max_memory`, default half the available memory) shared among
    them, so that together they stay within it."""
    if workers <= 1:
        return options
    import dataclasses
    from . import pipeline
    from .bands import default_budget
    budget = (options.max_memory if options.max_memory is not None
              else default_budget(pipeline.available_bytes()))
    return dataclasses.replace(options, max_memory=max(1, budget // workers))


def plan(scene_paths, options, *, overrides=(), shading=None, frames=None, pattern=None,
         resume=False, workers=1):
    """The jobs of one command line: every frame (`frames`: a --frames spec, default each
    scene's [animation] start..end) of every scene file, validated, named by `pattern` (-o),
    its output checked; with `resume`, only the images not complete, and their leftover
    temporaries removed; with `workers` processes rendering at once here, each image planned
    within its share of the budget (shared_budget; Plan.options). Raises the first problem
    (a ShadelineError, exit 2)."""
    from . import pipeline
    from .scene_file import read_scene
    sources = []
    for path in scene_paths:
        source = read_scene(path, overrides)
        if source.problems:
            raise source.frame_problems(None)[1][0]
        sources.append(source)
    spec = None if frames is None else frame_names.parse_frames(frames)
    requests = [(path, spec if spec is not None else list(source.frames))
                for path, source in zip(scene_paths, sources)]
    # Every frame of every scene, validated before anything renders.
    scenes = {}
    for (path, wanted), source in zip(requests, sources):
        for frame in wanted:
            t = time.perf_counter()
            scenes[path, frame] = (render_file.with_shading(source.scene(frame), shading),
                                   time.perf_counter() - t)
    # Their names, and whether each can be written.
    frames_mode = frames is not None or any(s.animation is not None for s in sources)
    several_frames = any(len(wanted) > 1 for _, wanted in requests)
    pattern = frame_names.output_pattern(pattern, len(scene_paths) > 1, several_frames,
                                         frames_mode)
    images = frame_names.name_images(requests, pattern,
                                     lambda out: render_file.image_files(out, options))
    at_once = min(workers, len(images))
    options = shared_budget(options, at_once)
    try:
        band_plans = {image.output: render_file.check_image(
            scenes[image.scene, image.frame][0], image.output, options) for image in images}
    except ResourceError as e:
        if at_once <= 1:
            raise
        raise ResourceError(f"{e}; that is each worker's share: --jobs {workers} renders "
                            f"{at_once} images at once within the budget (fewer jobs or a "
                            f"larger --max-memory)") from None
    if len(images) > 1:
        # And each scene's meshes (tracks change no mesh file), not to fail frame after
        # frame. One image's render reports them itself, reading each file once.
        for path, wanted in requests:
            pipeline.check_meshes(scenes[path, wanted[0]][0])
    todo, removed = images, []
    if resume:
        from .output import temporaries_of
        todo, removed = frame_names.resume(images, temporaries_of)
    jobs = [Job(scenes[im.scene, im.frame][0], im.output, im.files,
                scenes[im.scene, im.frame][1], band_plans[im.output]) for im in todo]
    left = set(todo)
    skipped = [im for im in images if im not in left]
    return Plan(jobs, len(images), skipped, removed, options)


# ---------------------------------------------------------------------------------------
# Rendering them

class Events:
    """What `run` reports as it goes: `done(job, stats)` for each image written,
    `failed(failure)` for each that failed for good; both may be None."""

    def __init__(self, on_image=None, on_failure=None, progress=None):
        self.on_image, self.on_failure, self.progress = on_image, on_failure, progress
        self.failures = []
        self.written = 0
        self._lock = threading.Lock()

    def done(self, job, stats):
        with self._lock:
            self.written += 1
            if self.progress is not None:
                self.progress.image_done()
            if self.on_image is not None:
                self.on_image(stats)

    def failed(self, failure):
        with self._lock:
            self.failures.append(failure)
            if self.progress is not None:
                self.progress.image_done()
            if self.on_failure is not None:
                self.on_failure(failure)


def run(jobs, options, *, workers=1, threads=None, scheduler=None, retries=None,
        events=None, single_raises=True):
    """Render and write every job; returns the failures ([] when every image was written).
    `workers` > 1: that many local worker processes (`threads` each, default their share of
    the cores); `scheduler`: a Dask scheduler's address or scheduler file. `retries`: times a
    failed image is tried again (default 0 here and with workers, 2 on a cluster). With
    `single_raises`, a run of one image raises its error instead (the one `error:` line of a
    single render)."""
    events = events or Events()
    if scheduler is not None and workers > 1:
        raise UsageError("--jobs and --scheduler: give one of them (the cluster's workers "
                         "are its jobs)")
    if retries is None:
        retries = DEFAULT_RETRIES_SCHEDULER if scheduler is not None else DEFAULT_RETRIES_LOCAL
    if not jobs:
        return []
    single = single_raises and len(jobs) == 1
    if single:                           # its error is raised, not reported
        events = Events(events.on_image, None, events.progress)
    if scheduler is not None:
        _run_dask(jobs, options, scheduler, retries, events)
    elif workers > 1 and len(jobs) > 1:
        _run_workers(jobs, options, min(workers, len(jobs)), threads, retries, events)
    else:
        if threads:
            from .jit import set_threads
            set_threads(threads)
        _run_here(jobs, options, retries, events)
    if single and events.failures:
        failure = events.failures[0]
        if failure.error is not None:
            raise failure.error
        raise (RenderError if failure.exit_code == 1 else ShadelineError)(failure.message)
    return events.failures


def failure_of(job, error):
    """A Failure for `error` raised making `job`'s image."""
    if isinstance(error, ShadelineError):
        return Failure(job, str(error), error.exit_code, traceback.format_exc(), error)
    return Failure(job, f"internal error: {type(error).__name__}: {error}", 1,
                   traceback.format_exc(), error)


def _run_here(jobs, options, retries, events):
    """One job after another in this process; each image written on a thread of its own
    while the next renders (at most one written at a time)."""
    from concurrent.futures import ThreadPoolExecutor
    stage = events.progress if len(jobs) == 1 else None
    pending = None                       # (job, rendered, write future, tries left)

    def finish(pending):
        job, rendered, future, left = pending
        try:
            events.done(job, future.result())
            return
        except Exception as e:           # the write failed: write it again, while tries last
            error = e
        for _ in range(left):
            try:
                events.done(job, render_file.write_rendered(rendered, job.output, options))
                return
            except Exception as e:
                error = e
        events.failed(failure_of(job, error))

    with ThreadPoolExecutor(1, thread_name_prefix="shadeline-write") as writer:
        for job in jobs:
            if job.banded:                   # streamed to its file as its bands are made
                if pending is not None:
                    finish(pending)
                    pending = None
                _banded_here(job, options, retries, events, events.progress)
                continue
            rendered, left = None, retries
            while rendered is None:
                try:
                    rendered = render_file.render_image(job.scene, options, progress=stage,
                                                        load_seconds=job.load_seconds,
                                                        band_plan=job.band_plan)
                except Exception as e:
                    if left == 0:
                        events.failed(failure_of(job, e))
                        break
                    left -= 1
            if stage is not None:
                stage("write")
            if pending is not None:
                finish(pending)
                pending = None
            if rendered is not None:
                pending = (job, rendered, writer.submit(render_file.write_rendered, rendered,
                                                        job.output, options), left)
                rendered = None          # the writer holds it now
        if pending is not None:
            finish(pending)


def _banded_here(job, options, retries, events, progress, client=None, band_retries=0):
    """A banded image rendered and streamed to its file (here, or its bands on `client`'s
    cluster, each band task tried `band_retries` more times), the whole image tried again
    while `retries` last."""
    for left in range(retries, -1, -1):
        try:
            stats = render_file.render_to_file(job.scene, job.output, options,
                                               progress=progress, load_seconds=job.load_seconds,
                                               band_plan=job.band_plan, client=client,
                                               band_retries=band_retries)
        except Exception as e:
            if left == 0:
                events.failed(failure_of(job, e))
            continue
        events.done(job, stats)
        return


# ---------------------------------------------------------------------------------------
# Local worker processes

def cores():
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def share_of_cores(workers, available=None):
    """Threads for each of `workers` processes sharing `available` cores (at least 1)."""
    return max(1, (available or cores()) // workers)


#: jobs handed to a worker at once: the one it renders and the next, so that it never waits
#: for this process to hand it more
WORKER_QUEUE = 2


class _Worker:
    """A worker process, its pipe, and the jobs handed to it (the first is the one it is
    making: it takes them in order), each with the tries it has left."""

    def __init__(self, context, threads, options):
        from multiprocessing import Pipe
        self.conn, child = Pipe()
        self.process = context.Process(target=_worker_main,
                                       args=(child, threads, options, os.getpid()),
                                       daemon=True, name="shadeline-worker")
        self.process.start()
        child.close()
        self.jobs = []                   # [(job, tries left)], oldest first

    def give(self, job, left):
        self.conn.send(("job", job))
        self.jobs.append((job, left))

    def stop(self, timeout=5.0):
        try:
            self.conn.send(("stop",))
        except (OSError, ValueError):
            pass
        self.process.join(timeout)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


def _run_workers(jobs, options, n, threads, retries, events):
    """The jobs on `n` worker processes, handed out as workers come free (each holds the job
    it makes and the next); a worker that dies fails the job it was making (tried again
    while retries last), its next job goes back to the queue, and a new worker replaces it."""
    import multiprocessing
    from collections import deque
    from multiprocessing.connection import wait
    context = multiprocessing.get_context("spawn")
    threads = threads or share_of_cores(n)
    queue = deque((job, retries) for job in jobs)
    workers = []

    def replace(i):
        workers[i].stop(timeout=1.0)
        workers[i] = _Worker(context, threads, options)
        return workers[i]

    try:
        workers = [_Worker(context, threads, options) for _ in range(n)]
        while queue or any(w.jobs for w in workers):
            # Keep every worker's queue full.
            for i, w in enumerate(workers):
                while queue and len(w.jobs) < WORKER_QUEUE:
                    job, left = queue.popleft()
                    try:
                        w.give(job, left)
                    except (OSError, ValueError):     # it died idle: a new one takes the job
                        queue.extendleft(reversed([(job, left)] + w.jobs))
                        w.jobs.clear()
                        w = replace(i)
            busy = [w for w in workers if w.jobs]
            ready = wait([w.conn for w in busy] + [w.process.sentinel for w in busy])
            for w in busy:
                message = None
                if w.conn in ready:
                    try:
                        message = w.conn.recv()
                    except (EOFError, OSError):
                        message = None
                elif w.process.sentinel not in ready:
                    continue
                (job, left), rest = w.jobs[0], w.jobs[1:]
                if message is not None and message[0] == "done":
                    w.jobs.pop(0)
                    events.done(job, message[1])
                    continue
                if message is not None:              # ("failed", exit code, text, traceback)
                    w.jobs.pop(0)
                    failure = Failure(job, message[2], message[1], message[3])
                else:                                # the process died with its jobs
                    w.process.join(1.0)
                    failure = Failure(job, f"worker process died ({_death(w.process)})", 1)
                    queue.extendleft(reversed(rest))  # its next job is not its fault
                    w.jobs.clear()
                    replace(workers.index(w))
                if left > 0:
                    queue.appendleft((job, left - 1))
                else:
                    events.failed(failure)
    finally:
        for w in workers:
            w.stop()


def _death(process):
    code = process.exitcode
    if code is None:
        return "no exit status"
    if code < 0:
        import signal
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


def _worker_main(conn, threads, options, parent):
    """A worker process: render_to_file for each job it is handed, until told to stop or its
    parent is gone. SIGTERM and SIGINT stop it the way Ctrl-C stops a render (no partial
    file: the write in progress removes its temporary)."""
    import signal
    _die_with_parent(parent)

    def interrupted(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, interrupted)
    try:
        from .cache import choose_numba_cache
        choose_numba_cache()
        from . import jit
        jit.set_threads(threads)
        while True:
            try:
                message = conn.recv()
            except (EOFError, OSError):
                return
            if message[0] != "job":
                return
            job = message[1]
            try:
                stats = render_file.render_to_file(job.scene, job.output, options,
                                                   load_seconds=job.load_seconds,
                                                   band_plan=job.band_plan)
                reply = ("done", stats)
            except Exception as e:
                f = failure_of(job, e)
                reply = ("failed", f.exit_code, f.message, f.traceback)
            conn.send(reply)
    except KeyboardInterrupt:
        return


def _die_with_parent(parent):
    """End this worker when its parent process ends, however it ends (SIGKILL included): the
    kernel's parent-death signal where there is one, and a watch on the parent besides."""
    import signal
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL))           # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass

    def watch():
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(0.5)
    if os.getppid() != parent:
        os._exit(1)
    threading.Thread(target=watch, daemon=True, name="shadeline-parent-watch").start()


# ---------------------------------------------------------------------------------------
# A Dask cluster

def connect(address, timeout=30):
    """A distributed.Client for `address`: a `tcp://host:port` (any scheme Dask knows) or the
    path of a scheduler file; UsageError when it is neither or no scheduler answers there."""
    try:
        from distributed import Client
    except ImportError as e:                        # pragma: no cover (a dependency)
        raise RenderError(f"--scheduler needs dask[distributed]: {e}") from None
    is_file = "://" not in address and os.path.isfile(address)
    if "://" not in address and not is_file:
        raise UsageError(f"--scheduler {address}: neither an address (tcp://host:port) nor "
                         "a scheduler file")
    try:
        if is_file:
            return Client(scheduler_file=address, timeout=timeout)
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as e:
        raise UsageError(f"--scheduler {address}: no scheduler answers there "
                         f"({type(e).__name__}: {e})") from None


def hosts_threads(client):
    """host -> the task threads of every worker on it (to give each task its share)."""
    hosts = {}
    for address, info in client.scheduler_info()["workers"].items():
        host = info.get("host") or _host_of(address)
        hosts[host] = hosts.get(host, 0) + int(info.get("nthreads") or 1)
    return hosts


def _host_of(address):
    rest = address.split("://", 1)[-1]
    return rest.rsplit(":", 1)[0].strip("[]")


def _needs_meshes(scene):
    return any(o.mesh is not None for o in scene.objects)


def _run_dask(jobs, options, address, retries, events):
    """One task per job, each with `retries`; images written here as tasks complete."""
    import uuid

    from distributed import as_completed

    from . import pipeline
    client = connect(address)
    futures = {}
    try:
        hosts = hosts_threads(client)
        shipped = {}                     # the meshes of a frame, scattered once to every worker
        token = uuid.uuid4().hex[:8]
        for i, job in enumerate(jobs):
            if job.banded:                   # its bands are the tasks: below, one at a time
                continue
            meshes = None
            if _needs_meshes(job.scene):
                key = tuple(pipeline.mesh_key(o) for o in job.scene.objects)
                if key not in shipped:
                    shipped[key] = client.scatter(pipeline.load_meshes(job.scene),
                                                  broadcast=True, hash=False)
                meshes = shipped[key]
            name = f"shadeline-{frame_names.scene_name(job.scene.path)}-{job.scene.frame}"
            future = client.submit(render_remote, job.scene, options, meshes, hosts,
                                   job.band_plan, key=f"{name}-{token}-{i}", retries=retries,
                                   pure=False)
            futures[future] = job
        for future in as_completed(list(futures)):
            job = futures.pop(future)
            try:
                rendered = future.result()
            except Exception as e:
                events.failed(failure_of(job, e))
                continue
            try:
                events.done(job, render_file.write_rendered(rendered, job.output, options))
            except Exception as e:
                events.failed(failure_of(job, e))
            del rendered, future
        # The banded images: each band a task, written here in order as they come back.
        for job in jobs:
            if job.banded:
                _banded_here(job, options, 0, events, events.progress, client=client,
                             band_retries=retries)
    finally:
        if futures:
            client.cancel(list(futures))
        client.close()


_local = threading.local()


def task_setup(hosts=None):
    """What a Dask task does first, on its worker: Numba's cache chosen (before numba loads,
    as the CLI does), its threads set to this task's share of the machine (its cores over
    the task threads of every worker on it: `hosts`, hosts_threads'); returns what this
    worker thread reuses between its tasks (a pipeline.Reuse of its own)."""
    from .cache import choose_numba_cache
    choose_numba_cache()
    from . import jit
    from .pipeline import Reuse
    jit.set_threads(_task_threads(hosts or {}))
    reuse = getattr(_local, "reuse", None)
    if reuse is None:
        reuse = _local.reuse = Reuse()
    return reuse


def render_remote(scene, options, meshes=None, hosts=None, band_plan=None):
    """The task a Dask worker runs for one image in one piece: `render_file.render_image`
    (task_setup: its share of the cores, what its thread reuses); `band_plan` is the one the
    client planned (default: planned here)."""
    reuse = task_setup(hosts)
    return render_file.render_image(scene, options, meshes=meshes, reuse=reuse,
                                    band_plan=band_plan)


def _task_threads(hosts):
    try:
        from distributed import get_worker
        worker = get_worker()
        total = hosts.get(_host_of(worker.address)) or getattr(worker.state, "nthreads", 1)
    except (ImportError, ValueError, AttributeError):
        total = 1
    return share_of_cores(max(int(total), 1))


# ---------------------------------------------------------------------------------------
# Summaries

def failed_summary(failures, images):
    """The error a run ends with when some images failed: exit 1 (2 when each failed for a
    reason that is the input's), naming every one."""
    names = ", ".join(f.job.output for f in failures)
    error = (ShadelineError if all(f.exit_code == 2 for f in failures) else RenderError)(
        f"{len(failures)} of {images} images failed: {names}")
    return error
