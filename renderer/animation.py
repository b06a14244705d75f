"""[animation] tracks -> the scene of frame f: pure, records in and records out.

A track holds its first value before its first key frame and its last after the last;
between two key frames a and b (values va, vb) at t = (f - a) / (b - a) it is
    linear   va + (vb - va) t
    smooth   va + (vb - va) (3t² - 2t³)
    step     va
and exactly the key's value at a key frame. Vectors are interpolated component by component.
The scene of frame f is the file's tables with every track's value assigned as a `--set` of
its path, then the command line's overrides, then validated (scene_file.SceneSource).
"""
from bisect import bisect_right


def value_at(track, frame):
    """The value of `track` (a scene.Track) at frame `frame`: a float, or a tuple of floats."""
    frames, values = track.frames, track.values
    if frame <= frames[0]:
        return values[0]
    if frame >= frames[-1]:
        return values[-1]
    k = bisect_right(frames, frame) - 1             # frames[k] <= frame < frames[k + 1]
    if frame == frames[k] or track.interpolation == "step":
        return values[k]
    t = (frame - frames[k]) / (frames[k + 1] - frames[k])
    w = t if track.interpolation == "linear" else 3.0 * t * t - 2.0 * t * t * t
    a, b = values[k], values[k + 1]
    if isinstance(a, tuple):
        return tuple(x + (y - x) * w for x, y in zip(a, b))
    return a + (b - a) * w


def track_values(animation, frame):
    """(key path parts, value) of every track of `animation` at frame `frame`, in file order."""
    from .scene_file import parse_key
    return [(parse_key(track.path), value_at(track, frame)) for track in animation.tracks]


def frames_of(scene):
    """The frames a render of `scene` covers without --frames: [animation] start..end, or 1."""
    return scene.animation.frames if scene.animation is not None else range(1, 2)


def frame_scene(scene, frame):
    """The scene of frame `frame` of the file `scene` was read from (its file tables, tracks
    and overrides), validated; a problem raises a SceneError naming the frame."""
    if frame == scene.frame:
        return scene
    from .scene_file import scene_of_frame
    return scene_of_frame(scene, frame)


def frame_time(scene):
    """The time of `scene`'s frame in seconds, (frame - start) / fps; None without [animation]."""
    return None if scene.animation is None else scene.animation.time_of(scene.frame)
