"""One image to one file: a scene's frame rendered, written atomically with its metadata, and
the statistics `--stats` prints. Every command and every worker makes its images here.

    render_to_file(scene, path, options) -> stats
        = write_rendered(render_image(scene, options), path, options)

`render_image` is the call a worker runs (records in: the frame's validated scene, the
options, optionally its meshes; an image out: `Rendered`, arrays and stats, picklable);
`write_rendered` writes it (OpenImageIO, to a temporary beside `path`, renamed into place).
A run of many images (renderer/batch.py) uses the two halves to write one image while the
next renders; one image calls `render_to_file`.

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
    the extra channel sets."""
    bits: int = 8
    half: bool = False
    aovs: tuple = ()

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
    """Every check made before rendering one image: its buffers fit, and `path` can take an
    image of this depth (pipeline.preflight)."""
    from . import pipeline
    pipeline.preflight(scene, options.aovs, path, bits=options.bits, half=options.half)


def image_files(path, options):
    """Every file the image `path` writes: it, and its AOV files beside it (not for EXR)."""
    from .output import files_for
    return files_for(path, options.aovs)


def image_metadata(scene, render_seconds):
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
        "shadeline:render_seconds": round(render_seconds, 6),
    }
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


def render_image(scene, options, *, meshes=None, progress=None, reuse=None, load_seconds=0.0):
    """Render one validated frame scene: `Rendered`. `meshes` may hand over its object meshes
    (a worker without the scene's files); `reuse` is what this process keeps between images
    (default pipeline.REUSE); `load_seconds` is the time already spent making the scene,
    counted in its stats' `load`."""
    from . import jit, pipeline
    started = time.perf_counter()
    result = pipeline.render(scene, aovs=options.aovs, meshes=meshes, progress=progress,
                             reuse=pipeline.REUSE if reuse is None else reuse)
    render_seconds = time.perf_counter() - started + load_seconds
    stats = dict(result.stats)
    seconds = dict(stats["seconds"])
    seconds["load"] = seconds.get("load", 0.0) + load_seconds
    seconds["total"] = render_seconds
    stats["seconds"] = seconds
    stats["threads"] = jit.get_threads()
    stats["scene"] = str(scene.path)
    stats["frame"] = scene.frame
    return Rendered(result.rgba, result.aovs, image_metadata(scene, render_seconds), stats)


def write_rendered(rendered, path, options):
    """Write `rendered` to `path` atomically (its AOVs beside it, or in it for EXR); return its
    statistics with the write time, the total and the output added."""
    from .output import write_image
    started = time.perf_counter()
    metadata = dict(rendered.metadata)
    metadata["shadeline:scene"] = os.path.abspath(metadata["shadeline:scene"])
    write_image(path, rendered.rgba, bits=options.bits, half=options.half,
                aovs=rendered.aovs, metadata=metadata)
    stats = dict(rendered.stats)
    seconds = dict(stats["seconds"])
    seconds["write"] = time.perf_counter() - started
    seconds["total"] = seconds.get("total", 0.0) + seconds["write"]
    stats["seconds"] = {k: round(v, 6) for k, v in seconds.items()}
    stats["output"] = os.fspath(path)
    return stats


def render_to_file(scene, path, options, *, progress=None, reuse=None, meshes=None,
                   load_seconds=0.0) -> dict:
    """Render one validated frame scene and write it to `path`: its statistics (CLI.md's
    `--stats` keys with `scene`, `frame`, `output` and `threads`)."""
    rendered = render_image(scene, options, meshes=meshes, progress=progress, reuse=reuse,
                            load_seconds=load_seconds)
    if progress is not None:
        progress("write")
    return write_rendered(rendered, path, options)
