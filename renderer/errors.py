"""The errors the library raises; the CLI turns each into one `error:` line and an exit code.

Every error a user can cause is a `ShadelineError` with exit code 2 and a message that names
the file (and, for scenes, the key path). `RenderError` (exit 1) is a failure that is not the
input's fault.
"""


class ShadelineError(Exception):
    """Base of every error the CLI reports without a traceback."""

    exit_code = 2


class SceneError(ShadelineError):
    """A scene file that breaks the contract: names the file, the key path and what was expected."""

    def __init__(self, file, key_path, message, frame=None):
        self.file = str(file)
        self.key_path = key_path
        self.message = message
        self.frame = frame               # the animation frame whose scene breaks it, if any
        where = self.file + (f": frame {frame}" if frame is not None else "")
        where += f": {key_path}" if key_path else ""
        super().__init__(f"{where}: {message}")

    def at_frame(self, frame):
        """The same problem, found in the scene of animation frame `frame`."""
        return SceneError(self.file, self.key_path, self.message, frame)


class MeshError(ShadelineError):
    """A mesh file that is missing, unreadable, empty or holds non-finite coordinates.

    Within a scene (`in_scene`) the message names the scene file, the key path and the mesh:
    `scene.toml: objects[0].mesh: bunny.obj: file not found`."""

    def __init__(self, file, message, key_path=None, scene=None):
        self.file = str(file)
        self.key_path = key_path
        self.message = message
        self.scene = None if scene is None else str(scene)
        if self.scene is not None:
            where = ": ".join(w for w in (self.scene, key_path, self.file) if w)
        else:
            where = f"{self.file} ({key_path})" if key_path else self.file
        super().__init__(f"{where}: {message}")

    def in_scene(self, scene):
        """The same error, its message naming the scene file `scene` first."""
        return MeshError(self.file, self.message, self.key_path, scene)


class OutputError(ShadelineError):
    """An output path that cannot be written (missing folder, not writable, unknown format)."""

    def __init__(self, path, message):
        self.path = str(path)
        self.message = message
        super().__init__(f"{self.path}: {message}")


class ResourceError(ShadelineError):
    """A render whose buffers would not fit in the memory available; raised before allocating."""


class RenderError(ShadelineError):
    """The render failed for a reason that is not the input's fault."""

    exit_code = 1
