"""Issue 3, bad input: a clear error, exit 2, nothing lost, end to end through the CLI.

Every case runs `shadeline render` through click's CliRunner in a folder holding the scene,
its mesh and an output file that already exists, and asserts: exit 2; exactly one line on
standard error, starting with `error:`; the file (scene, mesh or output path) and the key
path where there is one named in it; no traceback; every file in the folder keeps its bytes
and no file appears. Then a hypothesis fuzz of whole scene documents through the CLI: the
only outcomes allowed are an image (exit 0) or exit 2 with one `error:` line.
"""
import math
import os

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, event, given, settings, strategies as st

from cli.main import cli
from tests.test_scene_file_fuzz import emit_document

GOOD_OBJ = "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n"
PRECIOUS = b"precious bytes of an earlier render"

SCENE = """
[render]
width = 16
height = 12
{render}
[camera]
position = [0.0, 0.0, 4.0]
{camera}
[ambient]
intensity = 0.1
{ambient}
[materials.m]
color = [0.8, 0.5, 0.2]
{material}
[[lights]]
type = "directional"
direction = [0.0, 0.0, -1.0]
{light}
[[objects]]
mesh = "m.obj"
material = "m"
{obj}
"""


def scene(render="", camera="", ambient="", material="", light="", obj=""):
    return SCENE.format(render=render, camera=camera, ambient=ambient, material=material,
                        light=light, obj=obj)


def case(name, *words, text=None, files=None, args=(), target="out.png", **tables):
    """One bad input: the scene text (or SCENE with extra lines per table), extra files,
    extra CLI arguments, the output target, and the words the error line must hold."""
    return pytest.param(text if text is not None else scene(**tables), dict(files or {}),
                        list(args), target, words, id=name)


def truncated(ext):
    """The first half of a binary mesh file."""
    import trimesh
    data = trimesh.creation.icosphere(subdivisions=2).export(file_type=ext)
    return data[: len(data) // 2]


GARBAGE = np.random.default_rng(11).integers(0, 256, 600, dtype=np.uint8).tobytes()
NAN_NORMAL_OBJ = ("v -1 -1 0\nv 1 -1 0\nv 0 1 0\nvn 0 0 1\nvn nan 0 1\nvn 0 0 1\n"
                  "f 1//1 2//2 3//3\n")

CASES = [
    # --- the TOML itself
    case("malformed TOML", "scene.toml", "invalid TOML", "line 1", text="[render\nwidth = 16\n"),
    case("unterminated string", "scene.toml", "invalid TOML",
         text='[[objects]]\nmesh = "m.obj\n'),
    case("binary garbage scene", "scene.toml", "not UTF-8", text=GARBAGE),
    case("duplicate key", "scene.toml", "invalid TOML", render="width = 20"),
    # --- unknown keys
    case("unknown key", "scene.toml", "render.widht", "unknown key", "width", render="widht = 9"),
    case("unknown table", "scene.toml", "rendr", "unknown key", text="[rendr]\nwidth = 3\n"),
    case("unknown material key", "scene.toml", "materials.m.shinines", "shininess",
         material="shinines = 3.0"),
    # --- wrong types
    case("height not an integer", "scene.toml", "render.height", "integer",
         text=scene().replace("height = 12", "height = 12.5")),
    case("fov a string", "scene.toml", "camera.fov", camera='fov = "wide"'),
    case("position of 2 numbers", "scene.toml", "camera.position", "3 numbers",
         text=scene().replace("position = [0.0, 0.0, 4.0]", "position = [0.0, 4.0]")),
    case("colour a string", "scene.toml", "materials.m.color",
         text=scene().replace("color = [0.8, 0.5, 0.2]", 'color = "red"')),
    case("boolean for a number", "scene.toml", "lights[0].intensity", light="intensity = true"),
    case("shading unknown", "scene.toml", "render.shading", render='shading = "toon"'),
    case("newline in a string value", "scene.toml", "camera.fov", camera='fov = "wide\\nangle"'),
    case("line separator in a string value", "scene.toml", "render.shading",
         render='shading = "to\\u2028on"'),
    # --- out-of-range values
    case("negative coefficient", "scene.toml", "materials.m.diffuse", "[0, 1]",
         material="diffuse = -0.5"),
    case("coefficient above 1", "scene.toml", "materials.m.specular", material="specular = 1.5"),
    case("negative intensity", "scene.toml", "ambient.intensity",
         text=scene().replace("intensity = 0.1", "intensity = -1.0")),
    case("negative shininess", "scene.toml", "materials.m.shininess",
         material="shininess = -2.0"),
    case("zero width", "scene.toml", "render.width",
         text=scene().replace("width = 16", "width = 0")),
    case("negative height", "scene.toml", "render.height",
         text=scene().replace("height = 12", "height = -5")),
    case("zero primitive size", "scene.toml", "objects[0].size",
         text=scene().replace('mesh = "m.obj"', 'primitive = "cube"\nsize = 0.0')),
    case("negative radius", "scene.toml", "objects[0].radius",
         text=scene().replace('mesh = "m.obj"', 'primitive = "sphere"\nradius = -1.0')),
    case("zero scale", "scene.toml", "objects[0].scale", obj="scale = 0.0"),
    case("samples not a square", "scene.toml", "render.samples", render="samples = 3"),
    case("fov 0", "scene.toml", "camera.fov", "(0, 180)", camera="fov = 0.0"),
    case("fov 180", "scene.toml", "camera.fov", "(0, 180)", camera="fov = 180.0"),
    case("fov negative", "scene.toml", "camera.fov", camera="fov = -10.0"),
    case("fov 200", "scene.toml", "camera.fov", camera="fov = 200.0"),
    case("near equals far", "scene.toml", "camera.far", "near < far",
         camera="near = 10.0\nfar = 10.0"),
    case("near beyond far", "scene.toml", "camera.far", "near < far",
         camera="near = 20.0\nfar = 10.0"),
    case("near zero", "scene.toml", "camera.near", camera="near = 0.0"),
    case("up parallel to the view", "scene.toml", "camera.up", "parallel",
         camera="up = [0.0, 0.0, 1.0]"),
    case("up antiparallel, not unit", "scene.toml", "camera.up", "parallel",
         camera="up = [0.0, 0.0, -3.0]"),
    case("up zero", "scene.toml", "camera.up", camera="up = [0.0, 0.0, 0.0]"),
    case("look_at at the eye", "scene.toml", "camera.look_at",
         camera="look_at = [0.0, 0.0, 4.0]"),
    case("zero light direction", "scene.toml", "lights[0].direction",
         text=scene().replace("direction = [0.0, 0.0, -1.0]", "direction = [0.0, 0.0, 0.0]")),
    # --- NaN or infinity anywhere in the scene
    case("NaN position", "scene.toml", "camera.position[0]", "finite",
         text=scene().replace("position = [0.0, 0.0, 4.0]", "position = [nan, 0.0, 4.0]")),
    case("inf light direction", "scene.toml", "lights[0].direction[2]", "finite",
         text=scene().replace("direction = [0.0, 0.0, -1.0]", "direction = [0.0, 0.0, -inf]")),
    case("NaN intensity", "scene.toml", "ambient.intensity", "finite",
         text=scene().replace("intensity = 0.1", "intensity = nan")),
    case("inf shininess", "scene.toml", "materials.m.shininess", "finite",
         material="shininess = inf"),
    case("-inf exposure", "scene.toml", "render.exposure", "finite", render="exposure = -inf"),
    case("NaN translate", "scene.toml", "objects[0].translate[1]", "finite",
         obj="translate = [0.0, nan, 0.0]"),
    case("inf rotate", "scene.toml", "objects[0].rotate[0]", "finite",
         obj="rotate = [inf, 0.0, 0.0]"),
    case("NaN scale", "scene.toml", "objects[0].scale", "finite", obj="scale = nan"),
    case("NaN background", "scene.toml", "render.background[2]", "finite",
         render="background = [0.0, 0.0, nan]"),
    case("inf colour", "scene.toml", "materials.m.color[0]", "finite",
         text=scene().replace("color = [0.8, 0.5, 0.2]", "color = [inf, 0.5, 0.2]")),
    case("NaN attenuation", "scene.toml", "lights[1].attenuation[1]", "finite",
         light='[[lights]]\ntype = "point"\nposition = [1.0, 1.0, 1.0]\n'
               "attenuation = [1.0, nan, 0.0]"),
    case("NaN crease angle", "scene.toml", "objects[0].crease_angle", obj="crease_angle = nan"),
    case("--set NaN", "scene.toml", "camera.fov", "finite", args=["--set", "camera.fov=nan"]),
    # --- NaN or infinity in a mesh
    case("NaN vertex", "m.obj", "objects[0].mesh", "non-finite",
         files={"m.obj": "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"}),
    case("inf vertex", "m.obj", "objects[0].mesh", "non-finite",
         files={"m.obj": "v 0 0 0\nv 1 inf 0\nv 0 1 0\nf 1 2 3\n"}),
    case("overflowing vertex", "m.obj", "objects[0].mesh", "non-finite",
         files={"m.obj": "v 0 0 0\nv 1e999 0 0\nv 0 1 0\nf 1 2 3\n"}),
    case("NaN vertex in a PLY", "m.ply", "objects[0].mesh", "non-finite",
         files={"m.ply": "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                         "property float y\nproperty float z\nelement face 1\n"
                         "property list uchar int vertex_indices\nend_header\n"
                         "0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n"},
         text=scene().replace('"m.obj"', '"m.ply"')),
    case("NaN file normal", "m.obj", "objects[0].mesh", files={"m.obj": NAN_NORMAL_OBJ},
         obj='normals = "file"'),
    # --- mesh files that cannot be used
    case("missing mesh", "scene.toml", "objects[0].mesh", "not found", "missing.obj",
         text=scene().replace('"m.obj"', '"missing.obj"')),
    case("newline in a mesh name", "scene.toml", "objects[0].mesh", "not found",
         text=scene().replace('"m.obj"', '"x\\ny.obj"')),
    case("mesh is a folder", "scene.toml", "objects[0].mesh", "not a file",
         files={"dir.obj/": None}, text=scene().replace('"m.obj"', '"dir.obj"')),
    case("unreadable mesh", "m.obj", "objects[0].mesh", "permission denied",
         files={"m.obj": GOOD_OBJ, "!unreadable": "m.obj"}),
    case("empty mesh", "m.obj", "objects[0].mesh", "empty", files={"m.obj": ""}),
    case("truncated binary STL", "m.stl", "objects[0].mesh", files={"m.stl": truncated("stl")},
         text=scene().replace('"m.obj"', '"m.stl"')),
    case("truncated binary PLY", "m.ply", "objects[0].mesh", files={"m.ply": truncated("ply")},
         text=scene().replace('"m.obj"', '"m.ply"')),
    case("truncated GLB", "m.glb", "objects[0].mesh", files={"m.glb": truncated("glb")},
         text=scene().replace('"m.obj"', '"m.glb"')),
    case("garbage OBJ", "m.obj", "objects[0].mesh", files={"m.obj": GARBAGE}),
    case("garbage STL", "m.stl", "objects[0].mesh", files={"m.stl": GARBAGE},
         text=scene().replace('"m.obj"', '"m.stl"')),
    case("garbage PLY", "m.ply", "objects[0].mesh", files={"m.ply": GARBAGE},
         text=scene().replace('"m.obj"', '"m.ply"')),
    case("garbage GLB", "m.glb", "objects[0].mesh", files={"m.glb": b"glTF" + GARBAGE},
         text=scene().replace('"m.obj"', '"m.glb"')),
    case("mesh of points only", "m.obj", "objects[0].mesh", "no triangle faces",
         files={"m.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\n"}),
    case("mesh of a line", "m.obj", "objects[0].mesh", "no triangle faces",
         files={"m.obj": "v 0 0 0\nv 1 0 0\nl 1 2\n"}),
    case("mesh face out of range", "m.obj", "objects[0].mesh",
         files={"m.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"}),
    case("file normals missing", "m.obj", "objects[0].mesh", "no vertex normals",
         obj='normals = "file"'),
    # --- a resolution the memory cannot hold even in bands, refused before allocating
    case("too large for memory", "scene.toml", "render.width", "GiB", "--max-memory 64M",
         args=["--width", "200000", "--height", "200000", "--max-memory", "64M"]),
    case("too large with samples", "scene.toml", "render.width", "GiB",
         args=["--width", "40000", "--height", "40000", "--samples", "64",
               "--max-memory", "64M"]),
    # --- a part of the image, a budget, and a format that cannot take the image in parts
    case("region outside the image", "scene.toml", "--region", "render.width",
         args=["--region", "0,0,17,12"]),
    case("region malformed", "--region", "X0,Y0,X1,Y1", args=["--region", "1,2,3"]),
    case("region empty", "--region", "x0 < x1", args=["--region", "4,2,4,6"]),
    case("budget malformed", "--max-memory", "size", args=["--max-memory", "12X"]),
    case("budget zero", "--max-memory", "larger than zero", args=["--max-memory", "0"]),
    case("format that cannot stream", "out.webp", "cannot be written in parts", "bands",
         args=["--width", "2000", "--height", "2000", "--max-memory", "8M"],
         target="out.webp"),
    case("too many samples per side", "scene.toml", "render.width", "1048576",
         args=["--width", "1048577", "--height", "1"]),
    # --- the output path
    case("output folder missing", "missing/out.png", "does not exist", target="missing/out.png"),
    case("output folder not writable", "locked/out.png", "not writable",
         files={"locked/": None, "!unwritable": "locked"}, target="locked/out.png"),
    case("unknown output extension", "out.xyz123", "unknown output format", target="out.xyz123"),
    case("no output extension", "out", "no file extension", target="out"),
    case("output is a folder", "folder.png", "directory", files={"folder.png/": None},
         target="folder.png"),
    case("--bits 16 for a JPEG", "out.jpg", "16-bit", args=["--bits", "16"], target="out.jpg"),
    # --- depth options the format cannot take: refused like --bits 16 for a JPEG
    case("--bits 16 for an EXR", "out.exr", "--bits 16", "--half", args=["--bits", "16"],
         target="out.exr"),
    case("--bits 16 for an HDR", "out.hdr", "--bits 16", args=["--bits", "16"], target="out.hdr"),
    case("--half for a PNG", "out.png", "--half", "exr", args=["--half"], target="out.png"),
    case("--half for a TIFF", "out.tif", "--half", "exr", args=["--half"], target="out.tif"),
    case("--half for a JPEG", "out.jpg", "--half", "exr", args=["--half"], target="out.jpg"),
]


def snapshot(folder):
    """Every file and folder under `folder` with its bytes (None for folders)."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for d in dirs:
            out[os.path.relpath(os.path.join(root, d), folder) + "/"] = None
        for f in files:
            path = os.path.join(root, f)
            with open(path, "rb") as handle:
                out[os.path.relpath(path, folder)] = handle.read()
    return out


def deny(monkeypatch, path, mode):
    """Make os.access say no to `mode` on `path` (root can read and write anything, so chmod
    cannot make the case on every machine)."""
    real = os.access
    path = os.path.abspath(path)

    def access(p, m, *args, **kwargs):
        if os.path.abspath(os.fspath(p)) == path and m & mode:
            return False
        return real(p, m, *args, **kwargs)
    monkeypatch.setattr(os, "access", access)


def prepare(folder, text, files, target, monkeypatch):
    (folder / "scene.toml").write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    if "m.obj" not in files:
        (folder / "m.obj").write_text(GOOD_OBJ)
    for name, content in files.items():
        if name == "!unreadable":
            deny(monkeypatch, folder / content, os.R_OK)
        elif name == "!unwritable":
            deny(monkeypatch, folder / content, os.W_OK)
        elif name.endswith("/"):
            (folder / name).mkdir()
        else:
            data = content.encode("utf-8") if isinstance(content, str) else content
            (folder / name).write_bytes(data)
    # An earlier render under the default name and under the target name (when it can be).
    (folder / "out.png").write_bytes(PRECIOUS)
    t = folder / target
    if t.parent.is_dir() and not t.exists():
        t.write_bytes(PRECIOUS)


def assert_one_error_line(result, words):
    lines = result.stderr.splitlines()
    assert result.exit_code == 2, (result.exit_code, result.output)
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    for word in words:
        assert word in lines[0], (word, lines[0])
    assert "Traceback" not in result.output and result.stdout == ""


def forbid_rendering(monkeypatch):
    """Make the rasterizer's first stages (projecting the vertices, setting up the triangle
    lists) and the image's buffers refuse to be made; returns the list of what was attempted
    (empty when the input was refused before rendering)."""
    from renderer import pipeline, raster
    attempted = []

    def refuse(module, name):
        def made(*args, **kwargs):
            attempted.append(name)
            raise AssertionError(f"bad input reached {name}: it should be refused first")
        monkeypatch.setattr(module, name, made)
    for name in ("project", "prepare", "rasterize"):
        refuse(raster, name)
    for name in ("_output", "_scratch"):
        refuse(pipeline, name)
    return attempted


@pytest.mark.parametrize("text, files, args, target, words", CASES)
def test_bad_input_is_one_error_line_exit_2_and_nothing_lost(tmp_path, monkeypatch, text, files,
                                                             args, target, words):
    prepare(tmp_path, text, files, target, monkeypatch)
    before = snapshot(tmp_path)
    attempted = forbid_rendering(monkeypatch)
    result = CliRunner().invoke(cli, ["render", str(tmp_path / "scene.toml"), "-o",
                                      str(tmp_path / target), *args])
    assert attempted == []                # refused before anything is allocated or rendered
    assert_one_error_line(result, words)
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("text, files, args, target, words", CASES)
def test_validate_refuses_everything_render_refuses(tmp_path, monkeypatch, text, files, args,
                                                    target, words):
    # The same scene, files and options: render's one error line is among validate's.
    prepare(tmp_path, text, files, target, monkeypatch)
    before = snapshot(tmp_path)
    command = [str(tmp_path / "scene.toml"), "-o", str(tmp_path / target), *args]
    rendered = CliRunner().invoke(cli, ["render", *command])
    validated = CliRunner().invoke(cli, ["validate", *command])
    assert rendered.exit_code == validated.exit_code == 2, validated.output
    assert rendered.stderr.strip() in validated.stderr.splitlines(), validated.stderr
    assert all(line.startswith("error: ") for line in validated.stderr.splitlines())
    assert "Traceback" not in validated.output and validated.stdout == ""
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("args, words", [
    (["--set", "render.width=1000000000"], ["render.width", "1048576"]),
    (["--width", "60000", "--height", "60000", "--max-memory", "16M"], ["render.width", "GiB"]),
    (["--set", "render.width=60000", "--set", "render.height=60000", "--max-memory", "16M"],
     ["render.width", "GiB"]),
    (["--samples", "64", "--width", "40000", "--height", "40000", "--max-memory", "256M"],
     ["render.width", "GiB"]),
    (["--region", "0,0,16,13"], ["--region", "render.width"]),
])
def test_validate_refuses_a_frame_render_cannot_hold(tmp_path, args, words):
    # No output named: the frame's size is still checked, as render checks it first.
    (tmp_path / "scene.toml").write_text(scene())
    (tmp_path / "m.obj").write_text(GOOD_OBJ)
    result = CliRunner().invoke(cli, ["validate", str(tmp_path / "scene.toml"), *args])
    assert_one_error_line(result, [str(tmp_path / "scene.toml")] + words)
    assert CliRunner().invoke(cli, ["validate", str(tmp_path / "scene.toml")]).exit_code == 0


def test_validate_reports_the_same_problems_without_rendering(tmp_path):
    # `shadeline validate` on a few of the same files: exit 2, one line per problem.
    (tmp_path / "m.obj").write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "a.toml").write_text(scene(camera="fov = 200.0"))
    (tmp_path / "b.toml").write_text(scene())
    result = CliRunner().invoke(cli, ["validate", str(tmp_path / "a.toml"),
                                      str(tmp_path / "b.toml")])
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 2 and all(line.startswith("error: ") for line in lines)
    assert "camera.fov" in lines[0] and "m.obj" in lines[1] and "objects[0].mesh" in lines[1]


@pytest.mark.parametrize("files, words", [
    ({"m.obj": ""}, "empty file"),
    ({"m.obj": "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"}, "non-finite"),
    ({"m.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\n"}, "no triangle faces"),
], ids=["empty", "nan", "no faces"])
@pytest.mark.parametrize("command", ["render", "validate"])
def test_a_mesh_error_names_the_scene_file_the_key_and_the_mesh(tmp_path, files, words, command):
    # scene.toml: objects[0].mesh: .../m.obj: what is wrong, in that order.
    (tmp_path / "scene.toml").write_text(scene())
    for name, content in files.items():
        (tmp_path / name).write_text(content)
    args = ["-o", str(tmp_path / "out.png")] if command == "render" else []
    result = CliRunner().invoke(cli, [command, str(tmp_path / "scene.toml"), *args])
    assert_one_error_line(result, [words])
    line = result.stderr.strip()
    assert line.startswith(f"error: {tmp_path / 'scene.toml'}: objects[0].mesh: "
                           f"{tmp_path / 'm.obj'}: "), line


# ---------------------------------------------------------------------------------------
# Fuzz: whole documents through the CLI; only an image (exit 0) or exit 2 with `error:`
# ---------------------------------------------------------------------------------------

#: Numbers reach past float32's range (colours, intensities and 2^exposure multiply: the
#: kernels clamp to float32's largest value), exposures to +-200 stops.
LIMIT = 1e39
MAX_EXPOSURE = 200.0
numbers = st.one_of(
    st.integers(-3, 12), st.sampled_from([0, 1, 4, 9, 16, 0.0, -0.0, 0.5, 1.0, 1e-30, LIMIT,
                                          -LIMIT, 180.0, 360.0, math.nan, math.inf, -math.inf]),
    st.floats(-LIMIT, LIMIT), st.floats(-2.0, 2.0))
words = st.sampled_from(["flat", "gouraud", "phong", "blinn", "none", "schlick", "point",
                         "directional", "spot", "area", "sphere", "icosphere", "cube", "plane",
                         "cylinder", "torus", "smooth", "faceted", "file", "default", "m",
                         "m.obj", "missing.obj", "", "linear", "exp"])
#: Text of any characters but surrogates: line breaks are escaped in the one error line.
text = st.text(st.characters(blacklist_categories=("Cs",)), max_size=4)
scalars = st.one_of(numbers, st.booleans(), words, text)
vec3 = st.lists(numbers, min_size=3, max_size=3)
values = st.one_of(scalars, vec3, st.lists(numbers, max_size=4),
                   st.dictionaries(st.sampled_from(["x", "width"]), numbers, max_size=2))

unit = st.floats(0.0, 1.0)
vec01 = st.lists(unit, min_size=3, max_size=3)


def box(r):
    return st.lists(st.floats(-r, r), min_size=3, max_size=3)


#: per table, each key with mostly sensible values (so that many documents render), and a
#: few misspelt keys; every value may also be anything from `values`
KEYS = {
    "render": {"width": st.integers(1, 8), "height": st.integers(1, 8),
               "shading": st.sampled_from(["flat", "gouraud", "phong"]),
               "samples": st.sampled_from([1, 4]), "perspective_correct": st.booleans(),
               "background": vec01, "cull_backfaces": st.booleans(),
               "exposure": st.floats(-3.0, 3.0), "widht": values},
    "camera": {"position": box(6.0), "look_at": box(1.0), "up": box(1.0),
               "fov": st.floats(1.0, 179.0), "near": st.floats(0.01, 1.0),
               "far": st.floats(2.0, 100.0), "fvo": values},
    "ambient": {"color": vec01, "intensity": unit},
    "material": {"color": vec01, "ambient": unit, "diffuse": unit, "specular": unit,
                 "specular_color": vec01,
                 "shininess": st.one_of(st.floats(0.0, 200.0), st.sampled_from([0.0, 1e4, 1e6])),
                 "highlight": st.sampled_from(["phong", "blinn"]), "fresnel": st.just("none"),
                 "ior": st.floats(0.5, 3.0), "k": st.floats(0.0, 3.0), "emission": vec01,
                 "opacity": st.just(1.0), "shinines": values},
    "light": {"color": vec01, "intensity": st.floats(0.0, 5.0), "position": box(5.0),
              "direction": box(1.0),
              "attenuation": st.sampled_from([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.5, 0.2],
                                              [0.0, 1.0, 0.0]]),
              "cutoff": st.floats(1.0, 90.0), "exponent": st.floats(0.0, 100.0),
              "shadows": st.just(False), "samples": st.sampled_from([1, 4]),
              "edge1": box(1.0), "edge2": box(1.0)},
    "object": {"name": text, "material": st.sampled_from(["m", "default"]),
               "translate": box(2.0), "rotate": box(360.0),
               "scale": st.one_of(st.floats(0.1, 3.0), box(3.0)),
               "shading": st.sampled_from(["flat", "gouraud", "phong"]),
               "normals": st.sampled_from(["smooth", "faceted"]),
               "crease_angle": st.floats(0.0, 180.0), "radius": st.floats(0.1, 2.0),
               "size": st.floats(0.1, 2.0), "height": st.floats(0.1, 2.0),
               "major_radius": st.floats(0.1, 2.0), "minor_radius": st.floats(0.1, 2.0),
               "segments": st.integers(3, 12), "rings": st.integers(3, 8),
               "subdivisions": st.integers(0, 2), "divisions": st.integers(1, 4),
               "mesh": st.just("m.obj")},
}


def table(kind, n=4, nasty=True):
    keys = KEYS[kind]
    value = (lambda k: st.one_of(keys[k], keys[k], keys[k], values)) if nasty else keys.get
    entry = st.sampled_from(sorted(keys)).flatmap(lambda k: st.tuples(st.just(k), value(k)))
    return st.lists(entry, max_size=n, unique_by=lambda kv: kv[0]).map(dict)


def bounded(doc):
    """Keep the fuzz renders small and the values within the limits above."""
    render = doc.get("render")
    if isinstance(render, dict) and "exposure" in render:
        e = render["exposure"]
        if isinstance(e, (int, float)) and not isinstance(e, bool) and abs(e) > MAX_EXPOSURE:
            render["exposure"] = math.copysign(MAX_EXPOSURE, e)
    for obj in doc.get("objects", []):
        if not isinstance(obj, dict):
            continue
        for key in ("segments", "rings", "divisions"):
            if isinstance(obj.get(key), int) and not isinstance(obj[key], bool):
                obj[key] = min(obj[key], 24)
        if isinstance(obj.get("subdivisions"), int) and not isinstance(obj["subdivisions"], bool):
            obj["subdivisions"] = min(obj["subdivisions"], 3)
    return doc


PRIMS = st.sampled_from(["sphere", "icosphere", "cube", "plane", "cylinder", "torus"])


def scene_documents(nasty):
    """Whole documents: with `nasty`, any value may be anything and any table may hold
    misspelt keys, odd light types, fog or an unknown top-level key; without, every value is
    sensible (most of them render)."""
    prims = st.one_of(PRIMS, words) if nasty else PRIMS
    kinds = st.sampled_from(["directional", "point", "spot"] + (["area", "x"] if nasty else []))
    optional = {
        "render": table("render", nasty=nasty),
        "camera": table("camera", nasty=nasty),
        "ambient": table("ambient", nasty=nasty),
        "materials": st.dictionaries(st.sampled_from(["m", "default"] + (["x y"] if nasty else [])),
                                     table("material", nasty=nasty), max_size=2),
        "lights": st.lists(st.builds(lambda kind, rest: {"type": kind, **rest}, kinds,
                                     table("light", 5, nasty)), max_size=3),
        "objects": st.lists(st.one_of(
            st.builds(lambda prim, rest: {"primitive": prim, **{k: v for k, v in rest.items()
                                                                 if k != "mesh"}},
                      prims, table("object", 3, nasty)),
            st.builds(lambda rest: {**rest, "mesh": "m.obj"}, table("object", 2, nasty))),
            max_size=2),
    }
    if nasty:
        optional["fog"] = st.dictionaries(st.sampled_from(["mode", "density"]), values,
                                          max_size=1)
        optional["extra"] = values
    return st.fixed_dictionaries({}, optional=optional).map(bounded)


@st.composite
def one_mutation(draw, doc):
    """A sensible document with one value replaced by anything, or one key added."""
    tables = [k for k in ("render", "camera", "ambient") if k in doc]
    tables += [("materials", n) for n in doc.get("materials", {})]
    tables += [(k, i) for k in ("lights", "objects") for i in range(len(doc.get(k, [])))]
    if not tables:
        return doc
    where = draw(st.sampled_from(tables))
    t = doc[where] if isinstance(where, str) else doc[where[0]][where[1]]
    kind = {"materials": "material", "lights": "light", "objects": "object"}.get(
        where if isinstance(where, str) else where[0], where)
    t[draw(st.sampled_from(sorted(KEYS[kind])))] = draw(values)
    return bounded(doc)


documents = st.one_of(scene_documents(False), scene_documents(False).flatmap(one_mutation),
                      scene_documents(True))


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    (folder / "m.obj").write_text(GOOD_OBJ)
    return folder


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(doc=documents)
def test_fuzzed_documents_render_or_exit_2_with_one_error_line(fuzz_dir, doc):
    scene_file = fuzz_dir / "fuzz.toml"
    scene_file.write_text(emit_document(doc))
    out = fuzz_dir / "fuzz.png"
    if out.exists():
        out.unlink()
    result = CliRunner().invoke(cli, ["render", str(scene_file), "-o", str(out), "-q",
                                      "--set", "render.width=8", "--set", "render.height=6"])
    assert "Traceback" not in result.output
    event(f"exit {result.exit_code}")
    if result.exit_code == 0:
        assert out.exists() and out.stat().st_size > 0
    else:
        assert_one_error_line(result, [])
        assert not out.exists()
    assert sorted(p.name for p in fuzz_dir.iterdir()) == sorted(
        ["m.obj", "fuzz.toml"] + (["fuzz.png"] if result.exit_code == 0 else []))
