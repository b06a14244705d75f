"""[animation] and [[animation.tracks]] (SCENE_FORMAT.md): the value of a track at any frame
against an exact twin, a frame's scene against the same key set by --set, every way a track
can be wrong refused with its key path, a bad frame named by its number."""
import json
import pickle
from fractions import Fraction

import pytest
from click.testing import CliRunner
from hypothesis import given
from hypothesis import strategies as st

from cli.main import cli
from renderer import animation
from renderer.errors import SceneError
from renderer.scene import Track
from renderer.scene_file import check_scene, load_scene, parse_scene
from tests.images import read_spec

BASE = """
[render]
width = 32
height = 24
[camera]
position = [0.0, 0.0, 4.0]
fov = 40.0
[ambient]
intensity = 0.1
[materials.gold]
color = [0.9, 0.7, 0.2]
specular = 0.5
shininess = 20.0
[[lights]]
type = "point"
position = [3.0, 3.0, 4.0]
[[lights]]
type = "directional"
direction = [0.0, -1.0, -1.0]
intensity = 0.5
[[objects]]
primitive = "sphere"
segments = 12
rings = 6
material = "gold"
"""

ANIMATED = BASE + """
[animation]
start = 1
end = 9
fps = 12
[[animation.tracks]]
path = "objects[0].rotate"
frames = [1, 9]
values = [[0, 0, 0], [0, 80, 0]]
[[animation.tracks]]
path = "camera.position"
frames = [1, 5, 9]
values = [[0.0, 0.0, 4.0], [1.0, 0.5, 4.0], [0.0, 1.0, 5.0]]
interpolation = "smooth"
[[animation.tracks]]
path = "lights[1].intensity"
frames = [3, 6]
values = [0.5, 1.5]
interpolation = "step"
[[animation.tracks]]
path = "materials.gold.shininess"
frames = [1, 9]
values = [20, 100]
"""


# --- the value of a track, against an exact twin ---------------------------------------------

def twin_value(frames, values, interpolation, frame):
    """SCENE_FORMAT.md's rule in exact rational arithmetic."""
    if frame <= frames[0]:
        return Fraction(values[0])
    if frame >= frames[-1]:
        return Fraction(values[-1])
    k = max(i for i, f in enumerate(frames) if f <= frame)
    a, b = Fraction(values[k]), Fraction(values[k + 1])
    if interpolation == "step" or frame == frames[k]:
        return a
    t = Fraction(frame - frames[k], frames[k + 1] - frames[k])
    if interpolation == "linear":
        return a + (b - a) * t
    return a + (b - a) * (3 * t ** 2 - 2 * t ** 3)


keyed = st.lists(st.tuples(st.integers(-50, 50), st.floats(-1e3, 1e3, allow_nan=False)),
                 min_size=1, max_size=6, unique_by=lambda kv: kv[0]).map(sorted)


@given(keyed, st.sampled_from(["linear", "smooth", "step"]), st.integers(-60, 60))
def test_a_track_at_any_frame_is_the_contract_rule(keys, interpolation, frame):
    frames = tuple(k for k, _ in keys)
    values = tuple(v for _, v in keys)
    got = animation.value_at(Track("camera.fov", frames, values, interpolation), frame)
    exact = twin_value(frames, values, interpolation, frame)
    # Within a few roundings of the largest value involved (|a| + |b - a| w).
    bound = 4 * 2.0 ** -52 * max(1.0, max(abs(v) for v in values))
    assert abs(Fraction(got) - exact) <= bound
    if frame in frames:                           # a key frame: the key's value, exactly
        assert got == values[frames.index(frame)]


@given(st.lists(st.floats(-100, 100, allow_nan=False), min_size=3, max_size=3),
       st.lists(st.floats(-100, 100, allow_nan=False), min_size=3, max_size=3),
       st.integers(0, 10))
def test_a_vector_track_interpolates_each_component(a, b, frame):
    track = Track("camera.position", (0, 10), (tuple(a), tuple(b)), "smooth")
    got = animation.value_at(track, frame)
    for i in range(3):
        one = Track("camera.fov", (0, 10), (a[i], b[i]), "smooth")
        assert got[i] == animation.value_at(one, frame)


def test_smooth_eases_in_and_out_and_step_holds():
    smooth = Track("camera.fov", (0, 10), (0.0, 1.0), "smooth")
    steps = [animation.value_at(smooth, f) for f in range(11)]
    deltas = [b - a for a, b in zip(steps, steps[1:])]
    assert deltas[0] < deltas[4] and deltas[-1] < deltas[5]        # slow at both ends
    assert steps[5] == 0.5 and steps[0] == 0.0 and steps[10] == 1.0
    step = Track("camera.fov", (0, 4, 8), (1.0, 5.0, 9.0), "step")
    assert [animation.value_at(step, f) for f in (-3, 0, 3, 4, 7, 8, 20)] == \
        [1.0, 1.0, 1.0, 5.0, 5.0, 9.0, 9.0]


# --- the scene of a frame is the file's scene with each track set as by --set ----------------

def records(scene):
    return (scene.render, scene.camera, scene.ambient, dict(scene.materials), scene.lights,
            scene.objects, scene.fog)


@pytest.mark.parametrize("frame", [-3, 1, 2, 4, 5, 7, 9, 14])
def test_a_frame_is_the_scene_with_each_track_applied_as_a_set(frame):
    scene = parse_scene(ANIMATED, "a.toml")
    framed = animation.frame_scene(scene, frame)
    sets = []
    for track in scene.animation.tracks:
        value = animation.value_at(track, frame)
        text = "[" + ", ".join(repr(v) for v in value) + "]" if isinstance(value, tuple) \
            else repr(value)
        sets.append(f"{track.path}={text}")
    by_hand = parse_scene(BASE, "a.toml", sets)
    assert records(framed) == records(by_hand)
    assert framed.frame == frame and framed.animation == scene.animation


def test_the_first_frame_is_what_load_scene_gives(tmp_path):
    path = tmp_path / "a.toml"
    path.write_text(ANIMATED.replace("start = 1", "start = 3"))
    scene = load_scene(path)
    assert scene.frame == 3 and scene.objects[0].rotate_degrees == (0.0, 20.0, 0.0)
    assert records(load_scene(path, frame=3)) == records(scene)
    assert load_scene(path, frame=9).objects[0].rotate_degrees == (0.0, 80.0, 0.0)


def test_a_set_of_a_tracked_key_wins_on_every_frame():
    scene = parse_scene(ANIMATED, "a.toml", ["objects[0].rotate=[10, 0, 0]",
                                             "lights[1].intensity=2"])
    for frame in range(1, 10):
        framed = animation.frame_scene(scene, frame)
        assert framed.objects[0].rotate_degrees == (10.0, 0.0, 0.0)
        assert framed.lights[1].intensity == 2.0
    # ... and only that key: the camera still moves.
    assert animation.frame_scene(scene, 5).camera.position == (1.0, 0.5, 4.0)


def test_a_set_may_change_the_animation_itself():
    scene = parse_scene(ANIMATED, "a.toml", ["animation.end=20",
                                             "animation.tracks[0].values=[[0,0,0],[0,0,40]]"])
    assert scene.animation.end == 20
    assert animation.frame_scene(scene, 5).objects[0].rotate_degrees == (0.0, 0.0, 20.0)


def test_no_animation_is_frame_one_and_the_time_is_kept():
    scene = parse_scene(BASE)
    assert scene.animation is None and scene.frame == 1 and animation.frame_time(scene) is None
    framed = animation.frame_scene(parse_scene(ANIMATED), 7)
    assert animation.frame_time(framed) == pytest.approx(0.5)      # (7 - 1) / 12


def test_scenes_pickle_for_worker_processes():
    scene = parse_scene(ANIMATED, "a.toml", ["camera.fov=35"])
    again = pickle.loads(pickle.dumps(animation.frame_scene(scene, 4)))
    assert again == animation.frame_scene(scene, 4)
    assert records(animation.frame_scene(again, 6)) == records(animation.frame_scene(scene, 6))


# --- a track that breaks the contract --------------------------------------------------------

TRACK = '\n[animation]\nend = 4\n[[animation.tracks]]\n'


@pytest.mark.parametrize("track, key, words", [
    ('path = "render.width"\nframes = [1]\nvalues = [64]', "animation.tracks[0].path",
     "no number or vector"),
    ('path = "render.shading"\nframes = [1]\nvalues = ["flat"]', "animation.tracks[0].path",
     "no number or vector"),
    ('path = "objects[0].segments"\nframes = [1]\nvalues = [8]', "animation.tracks[0].path",
     "no number or vector"),
    ('path = "camera.fob"\nframes = [1]\nvalues = [30]', "animation.tracks[0].path",
     "did you mean 'fov'"),
    ('path = "objects[3].rotate"\nframes = [1]\nvalues = [[0, 0, 0]]',
     "animation.tracks[0].path", "past the end of objects"),
    ('path = "camera..fov"\nframes = [1]\nvalues = [30]', "animation.tracks[0].path",
     "malformed key"),
    ('path = "animation.end"\nframes = [1]\nvalues = [3]', "animation.tracks[0].path",
     "a track can animate"),
    ('path = "camera.fov"\nframes = [1, 1]\nvalues = [30, 40]', "animation.tracks[0].frames",
     "strictly increasing"),
    ('path = "camera.fov"\nframes = [3, 1]\nvalues = [30, 40]', "animation.tracks[0].frames",
     "strictly increasing"),
    ('path = "camera.fov"\nframes = [1.5]\nvalues = [30]', "animation.tracks[0].frames",
     "array of integers"),
    ('path = "camera.fov"\nframes = []\nvalues = []', "animation.tracks[0].frames",
     "non-empty"),
    ('path = "camera.fov"\nframes = [1, 2]\nvalues = [30]', "animation.tracks[0].values",
     "2 values"),
    ('path = "camera.fov"\nframes = [1, 2]\nvalues = [30, 190]',
     "animation.tracks[0].values[1]", "in (0, 180)"),
    ('path = "camera.position"\nframes = [1, 2]\nvalues = [[0, 0, 4], [0, "a", 4]]',
     "animation.tracks[0].values[1][1]", "expected a number"),
    ('path = "objects[0].scale"\nframes = [1, 2]\nvalues = [1, [1, 2, 1]]',
     "animation.tracks[0].values[1]", "same kind of value"),
    ('path = "camera.fov"\nframes = [1]\nvalues = [30]\ninterpolation = "cubic"',
     "animation.tracks[0].interpolation", '"linear", "smooth", "step"'),
    ('path = "camera.fov"\nframes = [1]\nvalues = [30]\nvalue = 3',
     "animation.tracks[0].value", "did you mean 'values'"),
    ('frames = [1]\nvalues = [30]', "animation.tracks[0].path", "missing required key"),
    ('path = "camera.fov"\nframes = [1]\nvalues = [30]\n[[animation.tracks]]\n'
     'path = "camera . fov"\nframes = [2]\nvalues = [40]', "animation.tracks[1].path",
     "two tracks of one path"),
])
def test_a_bad_track_is_refused_naming_its_key(track, key, words):
    with pytest.raises(SceneError) as info:
        parse_scene(BASE + TRACK + track, "a.toml")
    assert info.value.key_path == key, str(info.value)
    assert words in info.value.message and info.value.frame is None, str(info.value)


@pytest.mark.parametrize("table, key, words", [
    ("start = 5\nend = 2", "animation.end", "start <= end"),
    ("fps = 0", "animation.fps", "> 0"),
    ("start = 1.5", "animation.start", "an integer"),
    ("ends = 3", "animation.ends", "did you mean 'end'"),
    ('tracks = 3', "animation.tracks", "array of tables"),
])
def test_a_bad_animation_table_is_refused(table, key, words):
    with pytest.raises(SceneError) as info:
        parse_scene(BASE + "\n[animation]\n" + table + "\n", "a.toml")
    assert info.value.key_path == key and words in info.value.message, str(info.value)


def test_a_component_of_a_vector_may_be_animated():
    # Applied to the file's tables as a --set: the vector must be in the file.
    with pytest.raises(SceneError, match=r"tracks\[0\]\.path: index 1 is past the end of "
                                         r"objects\[0\]\.rotate"):
        parse_scene(BASE + TRACK + 'path = "objects[0].rotate[1]"\nframes = [1, 4]\n'
                    'values = [0, 30]', overrides=["objects[0].rotate=[5, 0, 0]"])
    text = BASE.replace('material = "gold"', 'material = "gold"\nrotate = [5, 0, 0]')
    scene = parse_scene(text + TRACK + 'path = "objects[0].rotate[1]"\nframes = [1, 4]\n'
                        'values = [0, 30]')
    assert animation.frame_scene(scene, 3).objects[0].rotate_degrees == (5.0, 20.0, 0.0)


# --- a bad frame: its number, and nothing rendered -------------------------------------------

# Each key value is valid, but from frame 9 on the near plane is past the far one (8).
NEAR_RUNS_PAST = BASE.replace("fov = 40.0", "fov = 40.0\nfar = 8.0") + TRACK.replace(
    "end = 4", "end = 11") + 'path = "camera.near"\nframes = [1, 11]\nvalues = [0.1, 10.0]'


def test_only_the_frames_that_break_the_contract_are_named():
    scene = parse_scene(NEAR_RUNS_PAST, "a.toml")
    assert animation.frame_scene(scene, 8).camera.near == pytest.approx(7.03)
    with pytest.raises(SceneError) as info:
        animation.frame_scene(scene, 9)
    e = info.value
    assert (e.frame, e.key_path) == (9, "camera.far") and str(e).startswith("a.toml: frame 9: ")
    assert "expected near < far" in e.message


def test_check_names_a_frame_problem_once_and_a_file_problem_without_a_frame(tmp_path):
    path = tmp_path / "a.toml"
    path.write_text(NEAR_RUNS_PAST.replace("[ambient]", "[ambient]\ncolor = [1, -1, 1]"))
    problems = check_scene(path)
    assert [(p.key_path, p.frame) for p in problems] == [("ambient.color[1]", None),
                                                         ("camera.far", 9)]
    assert "(and in 2 more frames)" in problems[1].message
    assert check_scene(path, frames=range(1, 9))[1:] == []


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_render_refuses_a_bad_frame_before_rendering_any(tmp_path):
    path = tmp_path / "a.toml"
    path.write_text(NEAR_RUNS_PAST)
    out = tmp_path / "out"
    out.mkdir()
    r = invoke("render", path, "-o", out / "f_##.png", "-q")
    assert r.exit_code == 2, r.output
    line, = r.stderr.strip().splitlines()
    assert line.startswith(f"error: {path}: frame 9: camera.far: expected near < far"), line
    assert list(out.iterdir()) == []
    # The frames that are good render.
    assert invoke("render", path, "-o", out / "f_##.png", "-q", "--frames", "1-8").exit_code == 0
    assert len(list(out.iterdir())) == 8


def test_validate_and_explain_understand_frames(tmp_path):
    path = tmp_path / "a.toml"
    path.write_text(NEAR_RUNS_PAST)
    r = invoke("validate", path)
    assert r.exit_code == 2 and "frame 9: camera.far" in r.stderr, r.output
    assert invoke("validate", path, "--frames", "1-8").exit_code == 0
    assert invoke("validate", path, "--set", "camera.far=20").exit_code == 0
    r = invoke("explain", path, "--frame", 6)
    assert r.exit_code == 0, r.output
    assert "animation: frame 6 of 1-11" in r.stdout
    assert "tracks[0] camera.near = 5.05 (linear between 1: 0.1, 11: 10)" in r.stdout
    r = invoke("explain", path, "--frame", 10)
    assert r.exit_code == 2 and "frame 10: camera.far" in r.stderr


def test_each_frame_records_its_frame_time_and_rate(tmp_path):
    import OpenImageIO as oiio
    path = tmp_path / "a.toml"
    path.write_text(ANIMATED)
    r = invoke("render", path, "-o", tmp_path / "f_#.exr", "--frames", "4", "-q")
    assert r.exit_code == 0, r.output
    spec = read_spec(tmp_path / "f_4.exr")
    assert spec.getattribute("shadeline:frame") == 4
    assert spec.getattribute("shadeline:time") == pytest.approx(0.25)   # (4 - 1) / 12
    assert spec.getattribute("shadeline:fps") == 12.0
    settings = json.loads(spec.getattribute("shadeline:settings"))
    assert settings["frame"] == 4 and settings["objects"][0]["rotate_degrees"] == [0, 30, 0]
