"""One image to one file: a scene's frame rendered, written atomically with its metadata, and
the statistics `--stats` prints. Every command and every worker makes its images here.

    render_to_file(scene, path, options) -> stats
        = write_rendered(render_image(scene, options), path, options)

`render_image` is the call a worker runs (records in: the frame's validated scene, the
options, optionally its meshes; an image out: `Rendered`, arrays and stats, picklable);
`write_rendered` writes it (OpenImageIO, to a temporary beside `path`, renamed into place).
A run of many images (renderer/batch.py) uses the two halves to write one image while the
next renders; one image calls `render_to_file`.

With `--region` an image is that part of the frame (an EXR's data window); an image whose
buffers need more than `--max-memory` is made in bands of rows, streamed to its file as they
are made (renderer/bands.py): `check_image` returns the bands.BandPlan, and `render_to_file`
of a banded plan never holds the whole image (here, or its bands on a Dask cluster).

Nothing heavy is imported at import time: the CLI's options take their choices from here.
"""
import json
import os
import time
from dataclasses import dataclass, field

from .scene import SHADING_MODES  # noqa: F401  (the choices of --shading, for the CLI)

AOV_NAMES = ("depth", "normal", "fragments")
BIT_DEPTHS = (8, 16)


@dataclass(frozen=True)
class ImageOptions:
    """How each image is made and written: the integer depth (PNG, TIFF), half floats (EXR),
    the extra channel sets, the part of the frame made (`region`: x0, y0, x1, y1; None: all
    of it) and the frame buffers' budget in bytes (`max_memory`; None: half the available
    memory), past which an image is made in bands."""
    bits: int = 8
    half: bool = False
    aovs: tuple = ()
    region: tuple = None
    max_memory: int = None

    def __post_init__(self):
        object.__setattr__(self, "aovs", tuple(dict.fromkeys(self.aovs)))


def scene_overrides(sets=(), width=None, height=None, samples=None):
    """The `--set` strings of a command line: its --set options in order, then --width,
    --height and --samples as the [render] keys they override."""
    return list(sets) + [f"render.{k}={v}" for k, v in
                         (("width", width), ("height", height), ("samples", samples))
                         if v is not None]


def with_shading(scene, shading):
    """The scene with `--shading` applied (every object shaded so), or as it is."""
    if not shading:
        return scene
    from .scene_file import override_shading
    return override_shading(scene, shading)


def check_image(scene, path, options):
    """Every check made before rendering one image (pipeline.preflight): the region lies in
    the frame, its buffers fit the budget in one piece or in bands, and `path` (None: not
    checked) can take an image of this depth, in parts when it is banded. Returns the
    bands.BandPlan the image is made by."""
    from . import pipeline
    return pipeline.preflight(scene, options.aovs, path, bits=options.bits, half=options.half,
                              region=options.region, max_memory=options.max_memory)


def band_plan_of(scene, options):
    """The bands.BandPlan of an image checked already (no output checks)."""
    from . import bands
    return bands.plan(scene, options.aovs, region=options.region,
                      max_memory=options.max_memory)


def image_files(path, options):
    """Every file the image `path` writes: it, and its AOV files beside it (not for EXR)."""
    from .output import files_for
    return files_for(path, options.aovs)


def image_metadata(scene, render_seconds=None):
    """The header every image carries: the software, the scene file, every effective
    setting (defaults filled in), the render time, and with [animation] the frame, its time
    and the frame rate. (The scene file's absolute path is added where the image is written:
    a relative path means the writer's folder, not a cluster worker's.)"""
    import renderer
    from .scene import effective_settings
    metadata = {
        "Software": f"shadeline {renderer.__version__}",
        "shadeline:scene": str(scene.path),
        "shadeline:settings": json.dumps(effective_settings(scene), sort_keys=True),
    }
    if render_seconds is not None:       # None: a streamed header, written before the render
        metadata["shadeline:render_seconds"] = round(render_seconds, 6)
    if scene.animation is not None:
        metadata["shadeline:frame"] = scene.frame
        metadata["shadeline:time"] = scene.animation.time_of(scene.frame)
        metadata["shadeline:fps"] = scene.animation.fps
    return metadata


@dataclass
class Rendered:
    """An image made and not yet written: its pixels, AOVs, header and statistics."""
    rgba: object                                 # (H, W, 4) float32, linear
    aovs: dict = field(default_factory=dict)
    metadata: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    window: tuple = None                         # a region's (x, y, full width, full height)


def _finish_stats(stats, scene, band_plan, load_seconds, total):
    """A render's stats as --stats prints them: with the load time before it, the total, the
    threads, the scene and frame, how many bands and the region made."""
    from . import jit
    stats = dict(stats)
    seconds = dict(stats["seconds"])
    seconds["load"] = seconds.get("load", 0.0) + load_seconds
    seconds["total"] = total
    stats["seconds"] = seconds
    stats["threads"] = jit.get_threads()
    stats["scene"] = str(scene.path)
    stats["frame"] = scene.frame
    stats["bands"] = len(band_plan.bands)
    stats["region"] = list(band_plan.region)
    return stats


def render_image(scene, options, *, meshes=None, progress=None, reuse=None, load_seconds=0.0,
                 band_plan=None):
    """Render one validated frame scene in one piece (its region, with `options.region`):
    `Rendered`. `meshes` may hand over its object meshes (a worker without the scene's
    files); `reuse` is what this process keeps between images (default pipeline.REUSE);
    `load_seconds` is the time already spent making the scene, counted in its stats' `load`.
    `band_plan` (default: made from the options) must be in one piece: a banded image is
    made by `render_to_file`, which streams it."""
    from . import pipeline
    band_plan = band_plan_of(scene, options) if band_plan is None else band_plan
    if band_plan.banded:
        raise ValueError(f"{scene.path}: an image of {len(band_plan.bands)} bands is made by "
                         "render_to_file, streamed to its file")
    started = time.perf_counter()
    result = pipeline.render(scene, aovs=options.aovs, meshes=meshes, progress=progress,
                             reuse=pipeline.REUSE if reuse is None else reuse,
                             rows=band_plan.rows, columns=band_plan.columns)
    render_seconds = time.perf_counter() - started + load_seconds
    stats = _finish_stats(result.stats, scene, band_plan, load_seconds, render_seconds)
    return Rendered(result.rgba, result.aovs, image_metadata(scene, render_seconds), stats,
                    band_plan.window)


def write_rendered(rendered, path, options):
    """Write `rendered` to `path` atomically (its AOVs beside it, or in it for EXR); return its
    statistics with the write time, the total and the output added."""
    from .output import write_image
    started = time.perf_counter()
    metadata = dict(rendered.metadata)
    metadata["shadeline:scene"] = os.path.abspath(metadata["shadeline:scene"])
    write_image(path, rendered.rgba, bits=options.bits, half=options.half,
                aovs=rendered.aovs, metadata=metadata, window=rendered.window)
    stats = dict(rendered.stats)
    seconds = dict(stats["seconds"])
    seconds["write"] = time.perf_counter() - started
    seconds["total"] = seconds.get("total", 0.0) + seconds["write"]
    stats["seconds"] = {k: round(v, 6) for k, v in seconds.items()}
    stats["output"] = os.fspath(path)
    return stats


def render_to_file(scene, path, options, *, progress=None, reuse=None, meshes=None,
                   load_seconds=0.0, band_plan=None, client=None, band_retries=2) -> dict:
    """Render one validated frame scene and write it to `path`: its statistics (CLI.md's
    `--stats` keys with `scene`, `frame`, `output`, `threads`, `bands` and `region`).
    `band_plan` (default: made from the options) says whether it is made in one piece or in
    bands; bands are streamed to the file as they are made, here or (with `client`, a
    distributed.Client) on its Dask cluster (each band's task tried `band_retries` more
    times), and `progress.bands(done, total)`, where `progress` has it, counts them."""
    band_plan = band_plan_of(scene, options) if band_plan is None else band_plan
    if not band_plan.banded:
        rendered = render_image(scene, options, meshes=meshes, progress=progress, reuse=reuse,
                                load_seconds=load_seconds, band_plan=band_plan)
        if progress is not None:
            progress("write")
        return write_rendered(rendered, path, options)
    return _render_bands_to_file(scene, path, options, band_plan, progress, reuse,
                                 load_seconds, client, band_retries)


def _render_bands_to_file(scene, path, options, band_plan, progress, reuse, load_seconds,
                          client, band_retries):
    """A banded image: its header written first (`shadeline:bands` in place of the render
    time), then each band as it comes (bands.stream), renamed into place once complete."""
    from . import bands
    started = time.perf_counter()
    metadata = image_metadata(scene)
    metadata["shadeline:scene"] = os.path.abspath(metadata["shadeline:scene"])
    metadata["shadeline:bands"] = len(band_plan.bands)
    source = (bands.local_bands(scene, band_plan, options.aovs, progress, reuse)
              if client is None else bands.cluster_bands(client, scene, band_plan, options.aovs,
                                                         retries=band_retries))
    files, parts, writing = bands.stream(path, band_plan, source, aovs=options.aovs,
                                         bits=options.bits, half=options.half,
                                         metadata=metadata,
                                         on_band=getattr(progress, "bands", None))
    stats = bands.merge_stats(parts)
    stats = _finish_stats(stats, scene, band_plan, load_seconds,
                          time.perf_counter() - started + load_seconds)
    stats["seconds"]["write"] = writing           # while the next bands rendered
    stats["seconds"] = {k: round(v, 6) for k, v in stats["seconds"].items()}
    stats["output"] = os.fspath(path)
    return stats
