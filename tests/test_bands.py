"""Images in bands (renderer/bands.py) and written in parts (output.ImageStream): the plan
within a budget, streamed files byte-identical to files written in one piece, bands
identical to the whole, nothing left behind by a failure, and bands on a Dask cluster."""
import os

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from renderer import bands, output, pipeline, raster, render_file
from renderer.errors import OutputError, ResourceError
from renderer.scene_file import parse_scene
from tests.images import read_image as read

oiio = pytest.importorskip("OpenImageIO")

SCENE = """
[render]
width = {width}
height = {height}
samples = {samples}
[camera]
position = [0.0, 1.0, 4.0]
[ambient]
intensity = 0.2
[materials.glass]
color = [0.2, 0.5, 0.9]
opacity = 0.5
specular = 0.3
[[lights]]
type = "directional"
direction = [-0.3, -1.0, -0.4]
shadows = true
shadow_map_size = 128
[[objects]]
primitive = "icosphere"
subdivisions = 2
[[objects]]
primitive = "plane"
scale = [3.0, 1.0, 3.0]
translate = [0.0, -1.0, 0.0]
[[objects]]
primitive = "cube"
material = "glass"
scale = [0.3, 0.3, 0.3]
translate = [0.9, 0.2, 1.0]
"""
AOVS = ("depth", "normal", "fragments")


def scene(width=48, height=90, samples=1):
    return parse_scene(SCENE.format(width=width, height=height, samples=samples))


# ---- sizes and regions ----

@pytest.mark.parametrize("text, value", [("512M", 512 * 2 ** 20), ("2G", 2 * 2 ** 30),
                                         ("2g", 2 * 2 ** 30), ("1.5G", 3 * 2 ** 29),
                                         ("64K", 65536), ("100", 100), ("2GiB", 2 * 2 ** 30),
                                         ("3MB", 3 * 2 ** 20), (" 1T ", 2 ** 40)])
def test_sizes(text, value):
    assert bands.parse_size(text) == value


@pytest.mark.parametrize("text", ["", "M", "12X", "-1G", "0", "0.0001", "1.2.3G", "G2", "1 G B"])
def test_bad_sizes(text):
    with pytest.raises(ValueError):
        bands.parse_size(text)


@given(st.integers(1, 2 ** 50))
def test_a_formatted_size_reads_back_within_its_rounding(n):
    back = bands.parse_size(bands.format_size(n))
    assert abs(back - n) <= 0.05 * n + 1


def test_regions():
    assert bands.parse_region("0,1,20,30") == (0, 1, 20, 30)
    assert bands.parse_region(" 3, 4 ,5,6") == (3, 4, 5, 6)
    for bad in ("1,2,3", "1,2,3,4,5", "a,b,c,d", "1.5,2,3,4", "4,2,4,6", "1,6,2,6", ""):
        with pytest.raises(ValueError):
            bands.parse_region(bad)


# ---- the plan ----

@pytest.fixture
def memory(monkeypatch):
    """A machine with 8 GiB available and 2 threads, whatever this one has."""
    monkeypatch.setattr(pipeline, "available_bytes", lambda: 8 * 2 ** 30)
    monkeypatch.setattr(pipeline, "_threads", lambda: 2)


def test_an_image_that_fits_is_one_piece(memory):
    plan = bands.plan(scene(), AOVS)
    assert plan.bands == ((0, 90),) and not plan.banded and plan.whole and plan.window is None
    assert plan.budget == 4 * 2 ** 30                 # half the available memory
    assert plan.peak_bytes == plan.whole_bytes <= plan.allowed


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 30000), st.integers(1, 30000), st.sampled_from([1, 4, 9]),
       st.sampled_from([(), ("depth",), AOVS]), st.integers(1, 64), st.data())
def test_bands_cover_the_region_in_order_within_the_budget(width, height, samples, aovs, mib,
                                                           data):
    import renderer.pipeline as p
    p_avail, p_threads = p.available_bytes, p._threads
    p.available_bytes, p._threads = (lambda: 8 * 2 ** 30), (lambda: 2)
    try:
        s = scene(width, height, samples)
        x0 = data.draw(st.integers(0, width - 1))
        x1 = data.draw(st.integers(x0 + 1, width))
        y0 = data.draw(st.integers(0, height - 1))
        y1 = data.draw(st.integers(y0 + 1, height))
        budget = mib * 2 ** 20
        try:
            plan = bands.plan(s, aovs, region=(x0, y0, x1, y1), max_memory=budget)
        except ResourceError as e:
            # Refused only when neither the region in one piece nor three bands of 16 rows
            # in flight (each pixel's buffers, and the writer's copy of one band) fit.
            assert "bands of 16 rows" in str(e)
            w, h = x1 - x0, y1 - y0
            fixed = pipeline.fixed_bytes(s, aovs, w)
            pixel, write = pipeline.pixel_bytes(aovs), bands.write_bytes(aovs)
            counts = 4 * width if "fragments" in aovs and w < width else 0
            assert fixed + h * (w * (pixel + write) + counts) > budget
            assert fixed + 16 * (w * (3 * pixel + write) + 3 * counts) > budget
            return
    finally:
        p.available_bytes, p._threads = p_avail, p_threads
    edges = [b for band in plan.bands for b in band]
    assert edges[0] == y0 and edges[-1] == y1
    assert all(a < b for a, b in plan.bands)
    assert all(plan.bands[i][1] == plan.bands[i + 1][0] for i in range(len(plan.bands) - 1))
    assert plan.peak_bytes <= plan.allowed == budget
    if plan.banded:
        assert plan.whole_bytes > budget
        # Inner edges on multiples of one band's rows, a multiple of 16: no rasterizer band
        # is split, and only the first and the last band are shorter.
        sizes = [b - a for a, b in plan.bands]
        step = max(sizes)
        assert step % 16 == 0 and all(e % step == 0 for e in edges[1:-1])
        assert all(n == step for n in sizes[1:-1])
    else:
        assert plan.whole_bytes <= budget


def test_a_region_outside_the_image_is_refused(memory):
    for region in [(0, 0, 49, 90), (0, 0, 48, 91), (-1, 0, 4, 4), (5, 5, 5, 6)]:
        with pytest.raises(bands.RegionError, match="--region"):
            bands.plan(scene(), region=region)


def test_a_budget_below_one_band_is_refused_naming_it(memory):
    with pytest.raises(ResourceError, match=r"render.width.*GiB.*--max-memory 1M"):
        bands.plan(scene(20000, 20000), max_memory=2 ** 20)


def test_the_budget_is_capped_by_the_memory_available(memory):
    plan = bands.plan(scene(40000, 40000), max_memory=2 ** 40)
    assert plan.allowed == int(0.8 * 8 * 2 ** 30) and plan.banded


# ---- writing in parts ----

def image(h, w, seed=0):
    rng = np.random.default_rng(seed)
    rgba = rng.uniform(-0.1, 1.4, (h, w, 4)).astype(np.float32)
    rgba[..., 3] = rng.uniform(0, 1, (h, w))
    aovs = {"depth": rng.uniform(0.5, 9, (h, w, 1)).astype(np.float32),
            "normal": rng.normal(size=(h, w, 3)).astype(np.float32),
            "fragments": rng.integers(0, 4, (h, w, 1)).astype(np.float32)}
    return rgba, aovs


FORMATS = [("exr", {}), ("exr", {"half": True}), ("png", {}), ("png", {"bits": 16}),
           ("tif", {"bits": 16}), ("hdr", {}), ("jpg", {}), ("tga", {})]


@settings(max_examples=30, deadline=None)
@given(st.sampled_from(FORMATS), st.lists(st.integers(1, 20), min_size=1, max_size=6),
       st.booleans(), st.booleans())
def test_a_file_written_in_parts_is_the_file_written_in_one(tmp_path_factory, fmt, cuts,
                                                            with_aovs, windowed):
    ext, depth = fmt
    folder = tmp_path_factory.mktemp("stream")
    h, w = sum(cuts), 13
    rgba, aovs = image(h, w)
    aovs = aovs if with_aovs else {}
    window = (5, 7, w + 9, h + 11) if windowed else None
    # A fixed DateTime: an EXR's capDate is the time of writing otherwise.
    metadata = {"shadeline:scene": "x.toml", "shadeline:bands": len(cuts),
                "DateTime": "2024:01:02 03:04:05"}
    one = output.write_image(folder / f"one.{ext}", rgba, aovs=aovs, metadata=metadata,
                             window=window, **depth)
    with output.ImageStream(folder / f"parts.{ext}", (w, h), aovs=tuple(aovs),
                            metadata=metadata, window=window, **depth) as out:
        y = 0
        for cut in cuts:
            out.write(rgba[y:y + cut], {k: v[y:y + cut] for k, v in aovs.items()})
            y += cut
        parts = out.finish()
    assert len(one) == len(parts) == (1 if ext == "exr" or not aovs else 1 + len(aovs))
    for a, b in zip(one, parts):
        assert open(a, "rb").read() == open(b, "rb").read(), (a, b)
    if ext == "exr" and windowed:
        _, spec = read(parts[0])
        assert (spec.x, spec.y, spec.width, spec.height) == (5, 7, w, h)
        assert (spec.full_x, spec.full_y, spec.full_width, spec.full_height) == (0, 0, w + 9,
                                                                               h + 11)
    assert sorted(os.listdir(folder)) == sorted(os.path.basename(p) for p in one + parts)


def test_a_stream_left_by_an_exception_leaves_the_old_file_and_no_temporaries(tmp_path):
    target = tmp_path / "keep.exr"
    target.write_bytes(b"precious")
    rgba, aovs = image(8, 5)
    with pytest.raises(KeyError):
        with output.ImageStream(target, (5, 8), aovs=("depth",)) as out:
            out.write(rgba[:4], {"depth": aovs["depth"][:4]})
            assert len(output.temporaries_of(target)) == 1
            raise KeyError("interrupted")
    assert target.read_bytes() == b"precious" and os.listdir(tmp_path) == ["keep.exr"]


def test_a_stream_refuses_rows_past_the_end_and_an_unfinished_image(tmp_path):
    rgba, _ = image(8, 5)
    out = output.ImageStream(tmp_path / "a.png", (5, 8))
    out.write(rgba[:6])
    with pytest.raises(ValueError, match="rows 6..10"):
        out.write(rgba[:4])
    assert os.listdir(tmp_path) == []                  # the failed write removed the temporary
    out = output.ImageStream(tmp_path / "a.png", (5, 8))
    out.write(rgba[:6])
    with pytest.raises(ValueError, match="6 of the image's 8 rows"):
        out.finish()
    assert os.listdir(tmp_path) == []
    with pytest.raises(ValueError, match="width 4"):
        output.ImageStream(tmp_path / "a.png", (5, 8)).write(rgba[:, :4])
    assert os.listdir(tmp_path) == []


def test_temporaries_of_a_target_are_its_own_only(tmp_path):
    target = tmp_path / "out.exr"
    mine = [output._temp_name(str(target)) for _ in range(2)]
    others = [output._temp_name(str(tmp_path / "out.ex")), str(tmp_path / ".out.exr.tmp-zz.exr"),
              str(tmp_path / "out.exr"), str(tmp_path / ".out.exr.tmp-12.png"),
              output._temp_name(str(tmp_path / "xout.exr"))]
    for name in mine + others:
        open(name, "w").close()
    assert output.temporaries_of(target) == sorted(mine)
    assert output.temporaries_of(tmp_path / "missing" / "out.exr") == []


@pytest.mark.parametrize("ext, streams", [("exr", True), ("png", True), ("tif", True),
                                          ("jpg", True), ("hdr", True), ("webp", False),
                                          ("gif", False), ("jp2", False), ("dpx", False)])
def test_formats_that_cannot_be_written_in_parts_are_refused(tmp_path, ext, streams):
    path = tmp_path / f"x.{ext}"
    if oiio.ImageOutput.create(str(path)) is None:
        pytest.skip(f"this OpenImageIO writes no .{ext}")
    if streams:
        output.check_streamable(path)
    else:
        with pytest.raises(OutputError, match=r"cannot be written in parts.*exr.*png"):
            output.check_streamable(path, "it is large")


# ---- bands of a render ----

def test_fragments_counted_over_some_rows_are_those_rows_of_the_whole():
    from renderer.pack import pack_scene
    s = scene(37, 61)
    packed = pack_scene(s, pipeline.load_meshes(s))
    whole = raster.count_fragments(packed.positions_world, packed.faces, packed.clip_from_world,
                                   37, 61, cull_backfaces=True).reshape(61, 37)
    assert whole.sum() > 0
    for rows in [(0, 61), (0, 1), (15, 17), (16, 32), (3, 60), (60, 61)]:
        part = raster.count_fragments(packed.positions_world, packed.faces,
                                      packed.clip_from_world, 37, 61, rows=rows)
        assert np.array_equal(part.reshape(-1, 37), whole[rows[0]:rows[1]]), rows


@pytest.mark.parametrize("samples", [1, 4])
def test_streamed_bands_are_the_image_in_one_piece(tmp_path, memory, samples):
    s = scene(samples=samples)
    region = (3, 5, 41, 83)
    whole_bytes = bands.plan(s, AOVS, region=region).whole_bytes
    plan = bands.plan(s, AOVS, region=region, max_memory=whole_bytes - 1)
    assert plan.banded
    # Bands of 16 rows or so: more of them than the budget makes on this small image.
    plan = bands.BandPlan(**{**plan.__dict__, "bands": ((5, 16), (16, 32), (32, 48),
                                                         (48, 83))})
    whole = pipeline.render(s, aovs=AOVS, reuse=None)
    before = dict(pipeline.REUSE.builds)
    stats = render_file.render_to_file(s, tmp_path / "b.exr",
                                       render_file.ImageOptions(aovs=AOVS, region=region),
                                       band_plan=plan)
    files = [stats["output"]]
    assert stats["bands"] == 4 and stats["region"] == list(region)
    assert {"shadows", "transparency"} <= set(stats["effects"])
    assert stats["transparent_fragments"] > 0 and stats["samples"] == samples
    built = {k: pipeline.REUSE.builds[k] - before[k] for k in before}
    assert built["geometry"] <= 1 and built["mesh"] <= 3     # once for all the bands
    pixels, spec = read(files[0])
    names = list(spec.channelnames)
    x0, y0, x1, y1 = region
    expect = {"R": whole.rgba[..., 0], "G": whole.rgba[..., 1], "B": whole.rgba[..., 2],
              "A": whole.rgba[..., 3], "Z": whole.aovs["depth"][..., 0],
              "N.X": whole.aovs["normal"][..., 0], "N.Y": whole.aovs["normal"][..., 1],
              "N.Z": whole.aovs["normal"][..., 2], "fragments": whole.aovs["fragments"][..., 0]}
    for name, full in expect.items():
        got = pixels[..., names.index(name)]
        assert got.tobytes() == full[y0:y1, x0:x1].tobytes(), name
    assert (spec.x, spec.y, spec.full_width, spec.full_height) == (3, 5, 48, 90)
    assert stats["pixels_shaded"] == int(np.count_nonzero(whole.rgba[y0:y1, x0:x1, 3]))
    assert os.listdir(tmp_path) == ["b.exr"]


def test_a_spectral_image_in_bands_is_the_image_in_one_piece(tmp_path, memory):
    # 8 wavelengths and a gold conductor: the spectral variant, band by band.
    text = SCENE.format(width=40, height=70, samples=4).replace(
        "samples = 4", "samples = 4\nwavelengths = 8").replace(
        "[[objects]]\nprimitive = \"icosphere\"",
        "[materials.gold]\ncolor = [0.0, 0.0, 0.0]\ndiffuse = 0.2\nspecular = 1.0\n"
        "fresnel = \"conductor\"\nior = \"gold\"\n[[objects]]\nmaterial = \"gold\"\n"
        "primitive = \"icosphere\"")
    s = parse_scene(text)
    plan = bands.BandPlan(**{**bands.plan(s, ("depth",)).__dict__,
                             "bands": ((0, 16), (16, 48), (48, 70))})
    whole = pipeline.render(s, aovs=("depth",), reuse=None)
    stats = render_file.render_to_file(s, tmp_path / "s.exr",
                                       render_file.ImageOptions(aovs=("depth",)),
                                       band_plan=plan)
    assert "spectral" in stats["effects"] and stats["bands"] == 3
    pixels, spec = read(tmp_path / "s.exr")
    assert pixels[..., :4].tobytes() == whole.rgba.tobytes()
    assert pixels[..., 4].tobytes() == whole.aovs["depth"][..., 0].tobytes()


class Counting:
    """A progress display that keeps the band counts it is given."""

    def __init__(self, counts):
        self.counts = counts

    def __call__(self, stage):
        pass

    def bands(self, done, total):
        self.counts.append((done, total))


def test_a_band_that_fails_leaves_no_file(tmp_path, memory, monkeypatch):
    s = scene()
    plan = bands.BandPlan(**{**bands.plan(s).__dict__, "bands": ((0, 32), (32, 64), (64, 90))})
    target = tmp_path / "keep.png"
    target.write_bytes(b"precious")
    real = pipeline.render

    def failing(scene, **kw):
        if kw["rows"][0] == 64:
            raise MemoryError("the third band")
        return real(scene, **kw)
    monkeypatch.setattr(pipeline, "render", failing)
    written = []
    with pytest.raises(MemoryError, match="third band"):
        render_file.render_to_file(s, target, render_file.ImageOptions(aovs=("depth",)),
                                   band_plan=plan, progress=Counting(written))
    assert written == [(1, 3), (2, 3)]
    assert target.read_bytes() == b"precious" and os.listdir(tmp_path) == ["keep.png"]


def test_time_left_is_the_pace_so_far():
    assert bands.time_left(0, 10, 5.0) is None
    assert bands.time_left(2, 10, 4.0) == 16.0
    assert bands.time_left(2, 10, 4.0, since=1.5) == 14.5
    assert bands.time_left(10, 10, 30.0) == 0.0
    assert bands.time_left(1, 2, 1.0, since=9.0) == 0.0


# ---- bands on a Dask cluster ----

def test_bands_rendered_on_a_dask_cluster_are_the_bands_rendered_here(tmp_path, memory):
    # The sphere from a mesh file: the workers get its arrays with the tasks, not its path.
    import distributed
    import trimesh
    trimesh.creation.icosphere(subdivisions=2).export(str(tmp_path / "m.obj"))
    text = SCENE.format(width=40, height=70, samples=4).replace(
        'primitive = "icosphere"\nsubdivisions = 2', 'mesh = "m.obj"')
    s = parse_scene(text, path=str(tmp_path / "scene.toml"))
    plan = bands.BandPlan(**{**bands.plan(s, AOVS).__dict__,
                             "bands": ((0, 16), (16, 32), (32, 48), (48, 64), (64, 70))})
    here = list(bands.local_bands(s, plan, AOVS))
    environ = dict(os.environ)            # a Nanny sets its workers' variables here too
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                  silence_logs=40) as cluster, \
            distributed.Client(cluster) as client:
        there = list(bands.cluster_bands(client, s, plan, AOVS, lookahead=2))
        stats = render_file.render_to_file(s, tmp_path / "c.exr",
                                           render_file.ImageOptions(aovs=AOVS),
                                           band_plan=plan, client=client)
        files = [stats["output"]]
    os.environ.clear()
    os.environ.update(environ)
    assert len(there) == len(here) == 5
    for a, b in zip(here, there):
        assert a.rgba.tobytes() == b.rgba.tobytes()
        for name in AOVS:
            assert a.aovs[name].tobytes() == b.aovs[name].tobytes()
    assert stats["bands"] == 5
    pixels, spec = read(files[0])
    assert pixels[..., :4].tobytes() == np.concatenate([r.rgba for r in here]).tobytes()
