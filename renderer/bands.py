"""Images larger than memory, and any part of an image (CLI.md, "Large images and parts of
images").

`plan` decides how an image (or its `--region`) is made within a memory budget: in one piece
when its buffers fit, else in bands of rows, each a multiple of the rasterizer's 16-row
bands, as many rows as fit the budget with the bands in flight (the one rendering, those
rendered ahead, the one being written). `local_bands` renders the bands here, one
`pipeline.render(rows=..., columns=...)` each (what they share — meshes, geometry, shadow
maps, kernels, working memory — is built once, in `pipeline.REUSE`); `cluster_bands`
renders them on a Dask cluster, a bounded number ahead of the one being written; `stream`
writes bands, as an iterator hands them over, to an `output.ImageStream` in order, so the
image exists only as a band or two at a time and appears under its name complete or not at
all. `render_file.render_to_file` is the whole of it for one image, banded or not (and
renderer/batch.py for many). Every band is the same rows of the whole image, byte for byte
(tests/test_rows.py, tests/test_bands.py).
"""
from collections import deque
from dataclasses import dataclass
import queue
import re
import threading
import time

from .errors import ResourceError, ShadelineError

#: bands rendered ahead of the one being written, in this process
LOOKAHEAD = 1
#: the bands in flight take at most this much, whatever the budget allows: larger bands
#: make the per-band work (projection, binning) rarer, which past this costs nothing noticeable
BAND_TARGET_BYTES = 256 * 2 ** 20
#: the rasterizer's band of pixel rows (pack.BAND_PIXEL_ROWS): bands are multiples of it
ROW_QUANTUM = 16

_UNITS = {"": 1, "K": 2 ** 10, "M": 2 ** 20, "G": 2 ** 30, "T": 2 ** 40}
_SIZE = re.compile(r"\s*(\d+(?:\.\d*)?|\.\d+)\s*([KMGT]?)(?:I?B)?\s*", re.I)


class RegionError(ShadelineError):
    """A --region that is not a part of the image."""


def parse_size(text):
    """Bytes from a size: `512M`, `2G`, `1.5G`, `64K`, `1073741824` (K, M, G, T are powers
    of 1024; a trailing `B` or `iB` is allowed); ValueError for anything else or zero."""
    m = _SIZE.fullmatch(str(text))
    if not m:
        raise ValueError(f"{text!r} is not a size (a number of bytes, or with K, M, G or T: "
                         f"512M, 2G)")
    value = int(float(m.group(1)) * _UNITS[m.group(2).upper()])
    if value <= 0:
        raise ValueError(f"{text!r} is not a size larger than zero")
    return value


def format_size(n):
    """A byte count as a size parse_size reads back (rounded to 0.1 of its unit)."""
    for unit in "TGMK":
        if n >= _UNITS[unit]:
            value = n / _UNITS[unit]
            return f"{value:.1f}".rstrip("0").rstrip(".") + unit
    return str(int(n))


def parse_region(text):
    """(x0, y0, x1, y1) from `X0,Y0,X1,Y1` (four integers, x0 < x1 and y0 < y1); ValueError
    for anything else. Whether it lies inside an image is `plan`'s check."""
    parts = str(text).split(",")
    try:
        values = tuple(int(p.strip()) for p in parts)
    except ValueError:
        values = ()
    if len(parts) != 4 or len(values) != 4:
        raise ValueError(f"{text!r} is not X0,Y0,X1,Y1 (four integers)")
    x0, y0, x1, y1 = values
    if not (x0 < x1 and y0 < y1):
        raise ValueError(f"{text!r}: needs x0 < x1 and y0 < y1")
    return values


@dataclass(frozen=True)
class BandPlan:
    """How an image is made: its size, the region of it made (x0, y0, x1, y1), the bands of
    rows (y0, y1) it is made in (one: in one piece), and the memory figures behind them."""
    width: int
    height: int
    samples: int
    region: tuple
    bands: tuple
    budget: int               # the frame buffers' budget (--max-memory, or the default)
    allowed: int              # what the plan may use: the budget, within the memory available
    whole_bytes: int          # the region in one piece
    peak_bytes: int           # the plan's bands in flight

    @property
    def banded(self):
        return len(self.bands) > 1

    @property
    def rows(self):
        return self.region[1], self.region[3]

    @property
    def columns(self):
        return self.region[0], self.region[2]

    @property
    def size(self):
        """(width, height) of what is written: the region."""
        return self.region[2] - self.region[0], self.region[3] - self.region[1]

    @property
    def whole(self):
        return self.region == (0, 0, self.width, self.height)

    @property
    def window(self):
        """(x, y, full width, full height) for output.write_image and ImageStream: None for
        the whole image."""
        return None if self.whole else (self.region[0], self.region[1], self.width,
                                        self.height)

    def why_banded(self):
        return (f"its {self.width}x{self.height} frame buffers need "
                f"{format_size(self.whole_bytes)}, over the {format_size(self.allowed)} that "
                f"--max-memory allows: {len(self.bands)} bands")


def write_bytes(aovs=()):
    """Bytes per pixel the writer holds besides the band it is given: the file's own copy of
    the band (an EXR's channels side by side, or 8/16-bit integers) and the format's
    conversion of it."""
    from .output import AOV_CHANNELS
    channels = 4 + sum(len(AOV_CHANNELS[n]) for n in aovs if n in AOV_CHANNELS)
    return 2 * 4 * channels


def default_budget(available):
    """The frame buffers' budget without --max-memory: half the `available` bytes."""
    return available // 2


def plan(scene, aovs=(), region=None, max_memory=None, lookahead=LOOKAHEAD):
    """The BandPlan of `scene` (its `region`, default the whole image) within `max_memory`
    bytes (default half the available memory, and never more than 80 % of it): in one piece
    when that fits, else in bands with `lookahead` bands rendered ahead of the one being
    written. RegionError for a region outside the image; ResourceError when not even a band
    of 16 rows fits."""
    from . import pipeline
    pipeline.check_extent(scene)
    r = scene.render
    if region is None:
        region = (0, 0, r.width, r.height)
    x0, y0, x1, y1 = (int(v) for v in region)
    if not (0 <= x0 < x1 <= r.width and 0 <= y0 < y1 <= r.height):
        raise RegionError(f"{scene.path}: --region {x0},{y0},{x1},{y1}: not inside the "
                          f"{r.width}x{r.height} image (render.width/height): needs "
                          f"0 <= x0 < x1 <= {r.width} and 0 <= y0 < y1 <= {r.height}")
    available = pipeline.available_bytes()
    budget = int(max_memory) if max_memory is not None else default_budget(available)
    allowed = int(min(budget, 0.8 * available))
    w, h = x1 - x0, y1 - y0
    fixed = pipeline.fixed_bytes(scene, aovs, w)
    per_pixel = pipeline.pixel_bytes(aovs)
    # Fragments counted over whole rows, then cropped to the columns.
    per_row_extra = r.width * 4 if "fragments" in aovs and w < r.width else 0
    whole = fixed + h * (w * (per_pixel + write_bytes(aovs)) + per_row_extra)
    base = dict(width=r.width, height=r.height, samples=r.samples, region=(x0, y0, x1, y1),
                budget=budget, allowed=allowed, whole_bytes=whole)
    if whole <= allowed:
        return BandPlan(bands=((y0, y1),), peak_bytes=whole, **base)
    # Bands: as many rows as the bands in flight may take within the budget, a multiple of
    # the rasterizer's bands, at most BAND_TARGET_BYTES of them.
    in_flight = lookahead + 2
    per_row = w * (per_pixel * in_flight + write_bytes(aovs)) + per_row_extra * in_flight
    fit = (allowed - fixed) // per_row
    rows = min(fit, max(BAND_TARGET_BYTES // per_row, ROW_QUANTUM))
    rows -= rows % ROW_QUANTUM
    if rows < ROW_QUANTUM:
        need = fixed + ROW_QUANTUM * per_row
        raise ResourceError(
            f"{scene.path}: render.width/height: {r.width}x{r.height} with {r.samples} "
            f"samples needs {need / 2**30:.2f} GiB of frame buffers in bands of {ROW_QUANTUM} "
            f"rows; {allowed / 2**30:.2f} GiB allowed (--max-memory {format_size(budget)}, "
            f"{available / 2**30:.1f} GiB available)")
    # Band edges on multiples of `rows` of the whole image, so no rasterizer band is split.
    edges = [y0] + list(range((y0 // rows + 1) * rows, y1, rows)) + [y1]
    bands = tuple(zip(edges[:-1], edges[1:]))
    return BandPlan(bands=bands, peak_bytes=fixed + min(rows, h) * per_row, **base)


# --------------------------------------------------------------------------------------------
# Bands, here or on a cluster

def local_bands(scene, band_plan, aovs=(), progress=None, reuse=None):
    """Each band's pipeline.RenderResult, rendered here in plan order (`reuse`: default
    pipeline.REUSE, so what the bands share is made once)."""
    from . import pipeline
    reuse = pipeline.REUSE if reuse is None else reuse
    for rows in band_plan.bands:
        yield pipeline.render(scene, aovs=aovs, rows=rows, columns=band_plan.columns,
                              progress=progress, reuse=reuse)


def _band_task(scene, meshes, meshes_key, rows, columns, aovs, hosts=None):
    """One band on a Dask worker: the scene's meshes come with the task (the worker needs
    none of its files); its Numba threads are its share of the machine, and the geometry,
    shadow maps and kernels made for the first band a worker thread renders serve its next
    ones (that thread's pipeline.Reuse, the one batch.render_remote uses, keyed by
    `meshes_key`)."""
    from .batch import task_setup
    reuse = task_setup(hosts)
    from . import pipeline
    return pipeline.render(scene, aovs=aovs, rows=rows, columns=columns, meshes=meshes,
                           meshes_key=meshes_key, reuse=reuse)


def cluster_bands(client, scene, band_plan, aovs=(), lookahead=None, retries=2):
    """Each band's pipeline.RenderResult, rendered on the Dask cluster of `client` (a
    distributed.Client, batch.connect's) and handed over in plan order: at most `lookahead`
    bands (default the cluster's worker threads, at least 2) are submitted past the one
    handed over, so this process holds a band or two while the cluster works ahead; a task
    that fails is tried `retries` more times. The scene and its meshes are sent to every
    worker once."""
    import uuid
    from . import pipeline
    from .batch import hosts_threads
    hosts = hosts_threads(client)
    if lookahead is None:
        lookahead = max(2, sum(hosts.values()))
    meshes = pipeline.load_meshes(scene, pipeline.REUSE)
    token = uuid.uuid4().hex
    scene_future = client.scatter(scene, broadcast=True, hash=False)
    meshes_future = client.scatter(meshes, broadcast=True, hash=False)
    pending = deque()
    bands = iter(band_plan.bands)
    try:
        while True:
            # Keep `lookahead` bands past the one to hand over submitted.
            while len(pending) <= lookahead:
                rows = next(bands, None)
                if rows is None:
                    break
                pending.append(client.submit(
                    _band_task, scene_future, meshes_future, token, rows, band_plan.columns,
                    tuple(aovs), hosts, key=f"shadeline-band-{token}-{rows[0]}-{rows[1]}",
                    retries=retries, pure=False))
            if not pending:
                return
            future = pending.popleft()
            result = future.result()
            future.release()
            yield result
    finally:
        for future in pending:
            future.cancel()


# --------------------------------------------------------------------------------------------
# Streaming to a file

class _Ahead:
    """The items of `source` made on a thread of its own, at most `lookahead` ahead of the
    one taken (an exception it raises is raised where the item would have been taken);
    `close()` stops it after the item it is making."""

    _END = object()

    def __init__(self, source, lookahead):
        self.items = queue.Queue(maxsize=max(1, lookahead))
        self.stopping = threading.Event()
        self.source = source
        self.thread = threading.Thread(target=self._run, daemon=True,
                                       name="shadeline-bands")
        self.thread.start()

    def _run(self):
        try:
            for item in self.source:
                if not self._put(item):
                    break
            else:
                self._put(self._END)
        except BaseException as exc:       # handed to the taker, raised there
            self._put(_Failed(exc))
        finally:
            close = getattr(self.source, "close", None)
            if close is not None:
                close()                    # a generator's own clean-up (cancel its tasks)

    def _put(self, item):
        while not self.stopping.is_set():
            try:
                self.items.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def __iter__(self):
        while True:
            try:
                item = self.items.get(timeout=0.1)
            except queue.Empty:
                continue
            if item is self._END:
                return
            if isinstance(item, _Failed):
                raise item.exc
            yield item

    def close(self):
        self.stopping.set()


@dataclass
class _Failed:
    exc: BaseException


def stream(path, band_plan, results, *, aovs=(), bits=8, half=False, metadata=None,
           on_band=None, lookahead=LOOKAHEAD):
    """Write the bands `results` yields (RenderResults, in plan order) to `path` as they
    come, through an output.ImageStream: the image appears complete under its name, or not
    at all. `results` runs on a thread of its own, `lookahead` bands ahead of the write;
    `on_band(done, total)` is called after each band is written. Returns (the files written,
    each band's stats, the seconds spent writing)."""
    from .output import ImageStream
    stats = []
    writing = 0.0
    total = len(band_plan.bands)
    with ImageStream(path, band_plan.size, bits=bits, half=half, aovs=aovs, metadata=metadata,
                     window=band_plan.window) as out:
        ahead = _Ahead(results, lookahead)
        try:
            for result in ahead:
                t = time.perf_counter()
                out.write(result.rgba, result.aovs)
                writing += time.perf_counter() - t
                stats.append(result.stats)
                del result
                if on_band is not None:
                    on_band(len(stats), total)
        finally:
            ahead.close()
        if len(stats) != total:
            raise RuntimeError(f"{len(stats)} bands of {total} came back")
        t = time.perf_counter()
        files = out.finish()
        writing += time.perf_counter() - t
    return files, stats, writing


def merge_stats(parts):
    """The stats of a whole render from those of its bands: the same scene facts, the pixels
    shaded and fragments summed, seconds per stage summed."""
    first = dict(parts[0])
    seconds = {}
    for part in parts:
        for k, v in part["seconds"].items():
            seconds[k] = seconds.get(k, 0.0) + v
    first["seconds"] = seconds
    first["pixels_shaded"] = sum(p["pixels_shaded"] for p in parts)
    first["transparent_fragments"] = sum(p["transparent_fragments"] for p in parts)
    first["rows"] = [parts[0]["rows"][0], parts[-1]["rows"][1]]
    return first


def peak_resident_bytes():
    """This process's peak resident memory in bytes: VmHWM, the high-water mark of its own
    memory map, where /proc has it; else getrusage's ru_maxrss, which on Linux also counts
    the process it was forked from before its exec (the parent's peak, with vfork)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    import resource
    import sys
    scale = 1 if sys.platform == "darwin" else 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale


def time_left(done, total, elapsed, since=0.0):
    """Seconds left for `total - done` more bands at the pace of the first `done` (which took
    `elapsed` seconds, `since` seconds ago); None before the first is done."""
    if done <= 0:
        return None
    return max(elapsed / done * (total - done) - since, 0.0)
