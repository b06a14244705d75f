"""shadeline: the classic illumination and polygon-shading model, rendered by scanline.

The pipeline, one module a stage:
  scene_file -> scene -> primitives/mesh -> transform -> pack -> clip -> raster -> shade -> output
and `pipeline` is the one place the stages meet. Heavy imports (numba, trimesh, OpenImageIO)
happen only inside the functions that need them.
"""
__version__ = "0.1.0"


def load_scene(path, overrides=(), frame=None):
    """Read, override (`--set KEY=VALUE` strings, in order) and validate a scene file (the
    scene of animation frame `frame`; default its first)."""
    from .scene_file import load_scene as _load
    return _load(path, overrides, frame)


def frame_scene(scene, frame):
    """The scene of another frame of a loaded scene's animation; see `animation.frame_scene`."""
    from .animation import frame_scene as _frame
    return _frame(scene, frame)


def render(scene, **options):
    """Render a loaded scene; see `pipeline.render` for the options."""
    from .pipeline import render as _render
    return _render(scene, **options)


def render_to_file(scene, path, options=None, **kwargs):
    """Render a loaded scene to an image file atomically; its statistics. `options`: a
    render_file.ImageOptions (bits, half, aovs, region: the pixels x0, y0, x1, y1 made,
    max_memory: the frame buffers' budget in bytes, past which the image is made in bands
    and streamed to the file); see `render_file.render_to_file`."""
    from .render_file import ImageOptions, render_to_file as _render_to_file
    return _render_to_file(scene, path, options or ImageOptions(), **kwargs)


def write_image(path, rgba, **options):
    """Write an image (and its AOVs) atomically; see `output.write_image`."""
    from .output import write_image as _write
    return _write(path, rgba, **options)
