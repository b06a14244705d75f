"""shadeline: the classic illumination and polygon-shading model, rendered by scanline.

The pipeline, one module a stage:
  scene_file -> scene -> primitives/mesh -> transform -> pack -> clip -> raster -> shade -> output
and `pipeline` is the one place the stages meet. Heavy imports (numba, trimesh, OpenImageIO)
happen only inside the functions that need them.
"""
__version__ = "0.1.0"


def load_scene(path, overrides=()):
    """Read, override (`--set KEY=VALUE` strings, in order) and validate a scene file."""
    from .scene_file import load_scene as _load
    return _load(path, overrides)


def render(scene, **options):
    """Render a loaded scene; see `pipeline.render` for the options."""
    from .pipeline import render as _render
    return _render(scene, **options)


def write_image(path, rgba, **options):
    """Write an image (and its AOVs) atomically; see `output.write_image`."""
    from .output import write_image as _write
    return _write(path, rgba, **options)
