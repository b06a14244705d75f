"""Which images a run makes and under which names (CLI.md, "Many images"): frame specs,
output patterns and their defaults, names two images would share, --resume."""
import os

import pytest
from hypothesis import given
from hypothesis import strategies as st

from renderer import frames
from renderer.frames import UsageError


@pytest.mark.parametrize("spec, expected", [
    ("7", [7]),
    ("1-5", [1, 2, 3, 4, 5]),
    ("1-12:4", [1, 5, 9]),
    ("1-48:4", list(range(1, 49, 4))),
    ("1,5,9-12", [1, 5, 9, 10, 11, 12]),
    ("9-12, 1 ,5", [1, 5, 9, 10, 11, 12]),
    ("3-3", [3]),
    ("0", [0]),
    ("-2-1", [-2, -1, 0, 1]),
    ("1-4,2-6:2", [1, 2, 3, 4, 6]),
])
def test_frame_specs(spec, expected):
    assert frames.parse_frames(spec) == expected


ranges = st.tuples(st.integers(-20, 200), st.integers(0, 60), st.integers(1, 9))


@given(st.lists(ranges, min_size=1, max_size=5))
def test_a_comma_list_is_the_union_of_its_ranges_in_order(parts):
    spec = ",".join(f"{a}-{a + n}:{k}" if k > 1 else f"{a}-{a + n}" for a, n, k in parts)
    expected = sorted({f for a, n, k in parts for f in range(a, a + n + 1, k)})
    assert frames.parse_frames(spec) == expected


@pytest.mark.parametrize("spec", ["", "a", "1-", "5-2", "1-9:0", "1..4", "1-4:", "1,,2",
                                  "1-4:2:3", "1.5", "1-1000000000"])
def test_a_malformed_spec_is_a_usage_error(spec):
    with pytest.raises(UsageError, match="--frames"):
        frames.parse_frames(spec)
    assert UsageError("x").exit_code == 2


@pytest.mark.parametrize("pattern, scene, frame, name", [
    ("out/f_####.png", "scenes/orbit.toml", 7, "out/f_0007.png"),
    ("out/f_#.png", "orbit.toml", 123, "out/f_123.png"),
    ("{scene}/{frame}.exr", "a/b/orbit.toml", 7, "orbit/7.exr"),
    ("{scene}_##_{frame}.png", "x.toml", 3, "x_03_3.png"),
    ("#-#.png", "x.toml", 5, "5-5.png"),
    ("f_####.png", "x.toml", -3, "f_-003.png"),
    ("{other}.png", "x.toml", 1, "{other}.png"),
])
def test_patterns_expand(pattern, scene, frame, name):
    assert frames.expand(pattern, scene, frame) == name


@pytest.mark.parametrize("pattern, several_scenes, several_frames, frames_mode, expected", [
    (None, False, False, False, "{scene}.png"),
    (None, False, True, True, "{scene}_####.png"),
    (None, False, False, True, "{scene}_####.png"),
    (None, True, False, False, "{scene}.png"),
    ("out.exr", False, False, False, "out.exr"),
    ("out.exr", False, False, True, "out.exr"),
    ("out.exr", False, True, True, "out_####.exr"),
    ("out/{scene}.png", True, True, True, "out/{scene}_####.png"),
    ("f_{frame}.png", False, True, True, "f_{frame}.png"),
    ("a.b/out", False, True, True, "a.b/out_####"),
])
def test_patterns_and_their_defaults(pattern, several_scenes, several_frames, frames_mode,
                                     expected):
    assert frames.output_pattern(pattern, several_scenes, several_frames, frames_mode) == \
        expected


def test_several_scenes_need_scene_in_the_pattern():
    with pytest.raises(UsageError, match=r"-o out_####.png: several scenes need \{scene\}"):
        frames.output_pattern("out_####.png", True, True, True)


def test_two_images_of_one_name_are_refused():
    with pytest.raises(UsageError, match="a/x.toml frame 1 and b/x.toml frame 1 would both "
                                         "write x.png"):
        frames.name_images([("a/x.toml", [1]), ("b/x.toml", [1])], "{scene}.png")
    # An AOV file beside one image is another's image: refused too.
    with pytest.raises(UsageError, match="would both write"):
        frames.name_images([("x.toml", [1, 2])], "{frame}.png",
                           files_for=lambda p: [p, p.replace(".png", ".depth.exr")] if p ==
                           "1.png" else [p, "1.depth.exr"])
    images = frames.name_images([("x.toml", [1, 2])], "f_#.png")
    assert [(i.frame, i.output, i.files) for i in images] == [(1, "f_1.png", ("f_1.png",)),
                                                              (2, "f_2.png", ("f_2.png",))]


def test_default_output_is_the_scene_name_with_png():
    assert frames.default_output("scenes/orbit.toml") == "orbit.png"
    assert frames.default_output("a.b.toml") == "a.b.png"
    assert frames.default_output("noext") == "noext.png"


def test_resume_skips_complete_images_and_removes_leftovers(tmp_path):
    from renderer.output import temporaries_of
    images = frames.name_images([("x.toml", [1, 2, 3])], str(tmp_path / "f_#.png"),
                                files_for=lambda p: [p, p[:-4] + ".depth.exr"])
    for name in ("f_1.png", "f_1.depth.exr", "f_2.png"):          # 2 lacks its AOV file
        (tmp_path / name).write_bytes(b"done")
    leftovers = [".f_2.depth.exr.tmp-0123456789ab.exr", ".f_3.png.tmp-abcdefabcdef.png",
                 ".f_1.png.tmp-000000000000.png"]
    for name in leftovers:
        (tmp_path / name).write_bytes(b"half")
    kept = [".f_3.png.tmp-short.png", ".other.png.tmp-000000000000.png", "f_9.png"]
    for name in kept:
        (tmp_path / name).write_bytes(b"not ours")
    todo, removed = frames.resume(images, temporaries_of)
    assert [im.frame for im in todo] == [2, 3]
    assert sorted(os.path.basename(p) for p in removed) == sorted(leftovers)
    assert sorted(os.listdir(tmp_path)) == sorted(["f_1.png", "f_1.depth.exr", "f_2.png"]
                                                  + kept)
