"""Which images a run makes, under which names: frame specs, output patterns, --resume.

Plain Python (no numpy, no OpenImageIO at import), CLI.md "Many images":
- a frame spec is `7`, `1-48`, `1-48:4` (every 4th) or a comma list of these; the frames are
  rendered in increasing order, each once;
- an output pattern's run of `#` is the frame number zero-padded to the run's length,
  `{scene}` the scene file's name without its extension, `{frame}` the frame unpadded;
  several frames and no `#` or `{frame}` put `_####` before the extension, several scenes
  and no `{scene}` are refused; the defaults are `{scene}.png`, and `{scene}_####.png` when
  the images are frames (`--frames` given, or a scene with an `[animation]` table);
- `--resume` skips an image whose files all exist and removes the temporaries an interrupted
  write left beside the images.
"""
import os
import re
from dataclasses import dataclass

from .errors import ShadelineError

#: the most images one command may make (a spec like 1-1000000000 is a typo, not a job)
MAX_IMAGES = 1_000_000
DEFAULT_PATTERN = "{scene}.png"
DEFAULT_FRAMES_PATTERN = "{scene}_####.png"
FRAME_RUN = "_####"

_ITEM = re.compile(r"\s*(-?\d+)\s*(?:-\s*(-?\d+)\s*(?::\s*(\d+)\s*)?)?")
_FIELD = re.compile(r"#+|\{scene\}|\{frame\}")


class UsageError(ShadelineError):
    """A command-line value that is not what the option takes (exit 2)."""


def parse_frames(spec):
    """The frames of a --frames SPEC, sorted, each once; UsageError for a malformed spec."""
    frames = set()
    for item in str(spec).split(","):
        m = _ITEM.fullmatch(item)
        if not m:
            raise UsageError(f"--frames {spec}: malformed frame spec {item.strip()!r} "
                             "(expected 7, 1-48, 1-48:4, or a comma list of these)")
        first = int(m.group(1))
        last = int(m.group(2)) if m.group(2) is not None else first
        step = int(m.group(3)) if m.group(3) is not None else 1
        if last < first:
            raise UsageError(f"--frames {spec}: {item.strip()} is an empty range "
                             f"({first} > {last})")
        if step < 1:
            raise UsageError(f"--frames {spec}: {item.strip()}: the step must be 1 or more")
        if (last - first) // step + 1 + len(frames) > MAX_IMAGES:
            raise UsageError(f"--frames {spec}: more than {MAX_IMAGES:,} frames")
        frames.update(range(first, last + 1, step))
    return sorted(frames)


def scene_name(path):
    """A scene file's name without its extension (`scenes/orbit.toml` -> `orbit`)."""
    base = os.path.basename(os.fspath(path))
    stem, ext = os.path.splitext(base)
    return stem if ext and stem else base


def default_output(scene_path):
    """The scene file's name with .png in place of its extension, in the current folder."""
    return scene_name(scene_path) + ".png"


def output_pattern(pattern, several_scenes, several_frames, frames_mode):
    """The pattern each image's name is made from: `pattern` (None: the default), with `_####`
    before the extension when several frames would otherwise share a name. Several scenes
    without `{scene}` are a UsageError."""
    if pattern is None:
        pattern = DEFAULT_FRAMES_PATTERN if frames_mode else DEFAULT_PATTERN
    pattern = os.fspath(pattern)
    if several_scenes and "{scene}" not in pattern:
        raise UsageError(f"-o {pattern}: several scenes need {{scene}} in the pattern "
                         "(for example -o out/{scene}_####.png)")
    if several_frames and "#" not in pattern and "{frame}" not in pattern:
        root, ext = os.path.splitext(pattern)
        pattern = root + FRAME_RUN + ext
    return pattern


def expand(pattern, scene, frame):
    """The file name `pattern` gives the image of frame `frame` of scene file `scene`."""
    def field(m):
        text = m.group(0)
        if text == "{scene}":
            return scene_name(scene)
        if text == "{frame}":
            return str(frame)
        return f"{frame:0{len(text)}d}"
    return _FIELD.sub(field, pattern)


@dataclass(frozen=True)
class Image:
    """One image of a run: which scene file, which frame, where it goes."""
    scene: str                  # the scene file as given
    frame: int
    output: str                 # the image file
    files: tuple                # it and its AOV files beside it (output.files_for)


def name_images(requests, pattern, files_for=lambda path: [path]):
    """Images for `requests` [(scene file, frames)], named by `pattern`; a UsageError when two
    images would get one name."""
    images, owner = [], {}
    for scene, frames in requests:
        for frame in frames:
            output = expand(pattern, scene, frame)
            files = tuple(files_for(output))
            for f in files:
                key = os.path.normcase(os.path.abspath(f))
                if key in owner:
                    raise UsageError(f"-o {pattern}: {owner[key]} and {scene} frame {frame} "
                                     f"would both write {f}")
                owner[key] = f"{scene} frame {frame}"
            images.append(Image(scene, frame, output, files))
    return images


def resume(images, temporaries_of):
    """(images still to render, temporaries removed): every image whose files all exist is
    skipped; the temporaries `temporaries_of(file)` names beside any image's files are
    removed, whether the image is done or not."""
    removed = []
    for image in images:
        for f in image.files:
            for temp in temporaries_of(f):
                try:
                    os.remove(temp)
                    removed.append(temp)
                except FileNotFoundError:
                    pass
    todo = [im for im in images if not all(os.path.isfile(f) for f in im.files)]
    return todo, removed
