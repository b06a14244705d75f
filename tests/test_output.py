"""Tests of renderer.output: round trips through OpenImageIO, sRGB encoding, atomic writes, paths."""
import os
import re

import numpy as np
import pytest
from hypothesis import given, strategies as st

oiio = pytest.importorskip("OpenImageIO")

from renderer import output  # noqa: E402
from renderer.errors import OutputError  # noqa: E402
from renderer.output import AOV_CHANNELS, check_output_path, srgb_encode, write_image  # noqa: E402
from tests.images import read_image

H, W = 7, 11


def srgb_ref(x):
    """The sRGB transfer function written out independently of the module."""
    x = np.asarray(x, dtype=np.float64)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.abs(x) ** (1 / 2.4) - 0.055)


def read(path, raw=True):
    """Pixels in the file's own type, channel names and spec; raw: as stored, colour not
    multiplied by alpha (OpenImageIO's PNG/TGA reader otherwise premultiplies on read)."""
    native, spec = read_image(path, "native", raw=raw)
    return native, list(spec.channelnames), spec


@pytest.fixture
def rgba():
    """Colours spanning below 0, the sRGB toe, mid-tones and above 1, with varied coverage."""
    rng = np.random.default_rng(7)
    img = rng.uniform(-0.2, 1.3, (H, W, 4)).astype(np.float32)
    img[0, :4, :3] = [[0.0] * 3, [0.002] * 3, [0.0031308] * 3, [1.0] * 3]
    img[..., 3] = rng.uniform(0, 1, (H, W))
    img[1, 0, 3], img[1, 1, 3] = 0.0, 1.0
    return img


@pytest.fixture
def aovs():
    rng = np.random.default_rng(3)
    n = rng.normal(size=(H, W, 3))
    return {"depth": rng.uniform(0.5, 100, (H, W, 1)).astype(np.float32),
            "normal": (n / np.linalg.norm(n, axis=2, keepdims=True)).astype(np.float32),
            "fragments": rng.integers(0, 5, (H, W, 1)).astype(np.float32)}


# ---- round trips ----

def test_exr_float_is_bit_exact_with_channels_and_aovs(tmp_path, rgba, aovs):
    out = tmp_path / "o.exr"
    assert write_image(out, rgba, aovs=aovs) == [str(out)]
    px, names, spec = read(out)
    assert px.dtype == np.float32 and spec.format == oiio.FLOAT
    assert names[:4] == ["R", "G", "B", "A"]
    assert set(names) == {"R", "G", "B", "A", "Z", "N.X", "N.Y", "N.Z", "fragments"}
    assert np.array_equal(px[..., :4], rgba)
    # OpenEXR stores channels sorted, so read the AOVs back by name.
    for aov, chans in AOV_CHANNELS.items():
        got = np.stack([px[..., names.index(c)] for c in chans], axis=2)
        assert np.array_equal(got, aovs[aov]), aov
    assert os.listdir(tmp_path) == ["o.exr"]


def test_exr_half(tmp_path, rgba, aovs):
    out = tmp_path / "h.exr"
    write_image(out, rgba, half=True, aovs={"depth": aovs["depth"]})
    px, names, spec = read(out)
    formats = [str(f) for f in spec.channelformats] or [str(spec.format)] * spec.nchannels
    assert formats[:4] == ["half"] * 4
    assert formats[names.index("Z")] == "float"   # AOVs stay 32-bit
    got = px[..., :4].astype(np.float32)
    assert np.array_equal(got, rgba.astype(np.float16).astype(np.float32))
    assert np.allclose(got, rgba, rtol=2 ** -11, atol=2 ** -24)


@pytest.mark.parametrize("bits, scale, dtype", [(8, 255, np.uint8), (16, 65535, np.uint16)])
def test_png_is_srgb_quantized_exactly_with_linear_alpha(tmp_path, rgba, bits, scale, dtype):
    out = tmp_path / f"p{bits}.png"
    write_image(out, rgba, bits=bits)
    px, names, spec = read(out)
    assert names == ["R", "G", "B", "A"] and px.dtype == dtype
    x = np.clip(rgba.astype(np.float64), 0, 1)
    assert np.array_equal(px[..., :3], np.round(srgb_ref(x[..., :3]) * scale).astype(dtype))
    assert np.array_equal(px[..., 3], np.round(x[..., 3] * scale).astype(dtype))


@pytest.mark.parametrize("ext", ["png", "tga", "tif"])
def test_default_reader_sees_srgb_where_coverage_is_0_or_1(tmp_path, rgba, ext):
    # What the contract test does: a plain ImageInput read, compared to srgb of the linear colour.
    img = rgba.copy()
    img[..., 3] = (img[..., 3] > 0.5).astype(np.float32)
    img[..., :3] *= img[..., 3:]            # black background under uncovered pixels
    write_image(tmp_path / f"c.{ext}", img)
    px, names, _ = read(tmp_path / f"c.{ext}", raw=False)
    assert names == ["R", "G", "B", "A"]
    expected = np.round(srgb_ref(np.clip(img, 0, 1)) * 255)
    assert np.array_equal(px[..., :3], expected[..., :3])


def test_tiff_16_bit(tmp_path, rgba):
    out = tmp_path / "t.tif"
    write_image(out, rgba, bits=16)
    px, names, _ = read(out)
    assert px.dtype == np.uint16 and names == ["R", "G", "B", "A"]
    x = np.clip(rgba.astype(np.float64), 0, 1)
    assert np.array_equal(px[..., :3], np.round(srgb_ref(x[..., :3]) * 65535).astype(np.uint16))


@pytest.mark.parametrize("ext", ["jpg", "ppm"])
def test_no_alpha_formats_get_rgb(tmp_path, rgba, ext):
    out = tmp_path / f"j.{ext}"
    write_image(out, rgba)
    px, names, _ = read(out)
    assert names == ["R", "G", "B"] and px.shape == (H, W, 3)


def test_hdr_is_linear_rgb_within_rgbe_precision(tmp_path, rgba):
    out = tmp_path / "r.hdr"
    rgb = np.abs(rgba) + 0.05            # RGBE holds no negatives; keep values away from 0
    write_image(out, rgb)
    px, names, spec = read(out)
    assert spec.nchannels == 3 and names == ["R", "G", "B"]
    # RGBE shares one exponent per pixel: error relative to the pixel's largest component.
    peak = rgb[..., :3].max(axis=2, keepdims=True)
    assert (np.abs(px - rgb[..., :3]) <= 0.01 * peak).all()


def test_aovs_beside_png(tmp_path, rgba, aovs):
    out = tmp_path / "out.png"
    files = write_image(out, rgba, aovs=aovs)
    expected = [out] + [tmp_path / f"out.{n}.exr" for n in ("depth", "normal", "fragments")]
    assert files == [str(p) for p in expected]
    assert sorted(os.listdir(tmp_path)) == sorted(p.name for p in expected)
    for aov, chans in AOV_CHANNELS.items():
        px, names, spec = read(tmp_path / f"out.{aov}.exr")
        assert names == list(chans) and spec.format == oiio.FLOAT
        assert np.array_equal(px, aovs[aov])


def test_metadata_in_exr_and_png(tmp_path, rgba):
    meta = {"Software": "shadeline 0.1", "shadeline:scene": "scenes/a.toml",
            "shadeline:settings": '{"samples": 4}', "shadeline:render_seconds": 1.5}
    write_image(tmp_path / "m.exr", rgba, metadata=meta)
    _, _, spec = read(tmp_path / "m.exr")
    for key, value in meta.items():
        assert spec.getattribute(key) == value, key
    write_image(tmp_path / "m.png", rgba, metadata=meta)
    _, _, spec = read(tmp_path / "m.png")
    for key, value in meta.items():
        assert spec.getattribute(key) == str(value), key   # PNG text chunks hold strings


def test_bad_arrays_are_value_errors(tmp_path, rgba, aovs):
    bad = rgba.copy()
    bad[2, 3, 1] = np.nan
    with pytest.raises(ValueError):
        write_image(tmp_path / "n.exr", bad)
    with pytest.raises(ValueError):
        write_image(tmp_path / "s.exr", rgba[..., :3])
    with pytest.raises(ValueError):
        write_image(tmp_path / "a.exr", rgba, aovs={"depth": aovs["depth"][:-1]})
    assert os.listdir(tmp_path) == []


# ---- sRGB ----

def test_srgb_known_points():
    assert srgb_encode(0.0) == 0.0
    assert srgb_encode(1.0) == pytest.approx(1.0, abs=1e-12)
    assert srgb_encode(0.5) == pytest.approx(1.055 * 0.5 ** (1 / 2.4) - 0.055, abs=1e-12)
    assert srgb_encode(0.5) == pytest.approx(0.735356, abs=1e-6)
    assert srgb_encode(0.001) == pytest.approx(0.01292, abs=1e-12)
    # Both pieces meet at the boundary.
    b = 0.0031308
    below, above = srgb_encode(np.nextafter(b, 0)), srgb_encode(np.nextafter(b, 1))
    assert abs(above - below) < 1e-6 and srgb_encode(b) == pytest.approx(12.92 * b)


@given(st.lists(st.floats(0.0, 1.0), min_size=2, max_size=50))
def test_srgb_monotone_and_in_range(values):
    x = np.sort(np.array(values))
    y = srgb_encode(x)
    assert (np.diff(y) >= 0).all()
    assert (y >= 0).all() and (y <= 1 + 1e-12).all()


# ---- atomic writes ----

def test_failed_aov_write_keeps_existing_files_and_leaves_no_temps(tmp_path, rgba, aovs, monkeypatch):
    out = tmp_path / "keep.png"
    out.write_bytes(b"precious")
    (tmp_path / "keep.depth.exr").write_bytes(b"old depth")
    real = output._write_one

    def failing(final, temp, *args, **kw):
        if final.endswith(".normal.exr"):      # the second AOV, after two temporaries exist
            raise OutputError(final, "simulated failure")
        return real(final, temp, *args, **kw)

    monkeypatch.setattr(output, "_write_one", failing)
    with pytest.raises(OutputError, match="simulated failure"):
        write_image(out, rgba, aovs=aovs)
    assert out.read_bytes() == b"precious"
    assert (tmp_path / "keep.depth.exr").read_bytes() == b"old depth"
    assert sorted(os.listdir(tmp_path)) == ["keep.depth.exr", "keep.png"]


def test_oiio_failure_is_output_error_and_cleans_up(tmp_path, rgba, monkeypatch):
    out = tmp_path / "keep.exr"
    out.write_bytes(b"precious")
    # A temporary in a folder that does not exist makes OpenImageIO's open fail for real.
    monkeypatch.setattr(output, "_temp_name", lambda p: str(tmp_path / "gone" / ".x.tmp-1.exr"))
    with pytest.raises(OutputError) as err:
        write_image(out, rgba)
    assert err.value.path == str(out) and err.value.message
    assert out.read_bytes() == b"precious" and os.listdir(tmp_path) == ["keep.exr"]


def test_temp_name_is_hidden_beside_and_keeps_extension(tmp_path):
    temp = output._temp_name(str(tmp_path / "out.png"))
    assert os.path.dirname(temp) == str(tmp_path)
    assert os.path.basename(temp).startswith(".out.png.tmp-") and temp.endswith(".png")
    assert temp != output._temp_name(str(tmp_path / "out.png"))


def test_success_replaces_and_leaves_no_temps(tmp_path, rgba):
    out = tmp_path / "new.png"
    out.write_bytes(b"old")
    write_image(out, rgba)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert os.listdir(tmp_path) == ["new.png"]


# ---- check_output_path ----

def test_good_paths_pass(tmp_path):
    for name, bits in [("a.png", 8), ("a.png", 16), ("a.tif", 16), ("a.tiff", 16),
                       ("a.exr", 8), ("a.hdr", 8), ("a.jpg", 8), ("A.PNG", 8)]:
        check_output_path(tmp_path / name, bits)
    check_output_path(tmp_path / "a.exr", half=True)


@pytest.mark.parametrize("name, bits, half, words", [
    ("a.exr", 16, False, "--bits 16 is for png and tif (--half"),
    ("a.hdr", 16, False, "--bits 16 is for png and tif"),
    ("a.jpg", 16, False, "--bits 16 is for png and tif"),
    ("a.png", 8, True, "--half is for exr"),
    ("a.tif", 16, True, "--half is for exr"),
    ("a.hdr", 8, True, "--half is for exr"),
])
def test_a_depth_the_format_cannot_take_is_refused_not_ignored(tmp_path, name, bits, half, words):
    # One rule for every pairing: --bits 16 needs png or tif, --half needs exr.
    with pytest.raises(OutputError, match=re.escape(words)):
        check_output_path(tmp_path / name, bits=bits, half=half)
    with pytest.raises(OutputError, match=re.escape(words)):
        write_image(tmp_path / name, np.zeros((2, 2, 4), np.float32), bits=bits, half=half)
    assert list(tmp_path.iterdir()) == []


def test_missing_folder(tmp_path):
    with pytest.raises(OutputError, match="folder does not exist"):
        check_output_path(tmp_path / "nope" / "x.png")


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0,
                    reason="root may write into a 0o500 folder; see the os.access test below")
def test_unwritable_folder_chmod(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="not writable"):
            check_output_path(folder / "x.png")
    finally:
        folder.chmod(0o700)


def test_unwritable_folder_access(tmp_path, monkeypatch):
    # Runs as root too: fake what os.access reports for an unwritable folder.
    monkeypatch.setattr(output.os, "access", lambda p, mode: False)
    with pytest.raises(OutputError, match="not writable"):
        check_output_path(tmp_path / "x.png")


def test_unknown_and_missing_extension(tmp_path):
    with pytest.raises(OutputError, match=r"unknown output format '\.bmpq' \(OpenImageIO writes: exr, png"):
        check_output_path(tmp_path / "x.bmpq")
    with pytest.raises(OutputError, match="extension"):
        check_output_path(tmp_path / "noext")
    with pytest.raises(OutputError, match="unknown output format"):
        check_output_path(tmp_path / "x.null")


def test_directory_path(tmp_path):
    (tmp_path / "d.png").mkdir()
    with pytest.raises(OutputError, match="directory"):
        check_output_path(tmp_path / "d.png")


def test_bits(tmp_path):
    with pytest.raises(OutputError, match="16-bit"):
        check_output_path(tmp_path / "x.jpg", bits=16)
    with pytest.raises(OutputError, match="8 or 16"):
        check_output_path(tmp_path / "x.png", bits=12)


def test_message_names_path_and_folder(tmp_path):
    with pytest.raises(OutputError) as err:
        check_output_path(os.path.join("out_missing", "x.png"))
    assert str(err.value) == f"{os.path.join('out_missing', 'x.png')}: folder does not exist: out_missing"


def test_a_target_that_cannot_be_written_is_named_not_its_temporary(tmp_path, monkeypatch):
    # A name the folder takes but whose hidden temporary is too long for the file system.
    longest = os.pathconf(tmp_path, "PC_NAME_MAX")
    target = tmp_path / ("x" * (longest - 4) + ".png")
    with pytest.raises(OutputError) as info:
        write_image(target, np.zeros((2, 2, 4), np.float32))
    assert info.value.path == str(target) and ".tmp-" not in str(info.value)
    # A writer that fails to open its file: the message is about the target too.
    monkeypatch.setattr(output, "_temp_name",
                        lambda path: os.path.join(tmp_path, "gone", ".out.png.tmp-0.png"))
    with pytest.raises(OutputError) as info:
        write_image(tmp_path / "out.png", np.zeros((2, 2, 4), np.float32))
    assert info.value.path == str(tmp_path / "out.png") and ".tmp-" not in str(info.value)
    assert str(tmp_path / "out.png") in str(info.value)
    assert list(tmp_path.iterdir()) == []


# ---- PNG writer settings (output.WRITE_SETTINGS) ----

def png_rows(path):
    """The filter byte and the bytes of every row of an 8-bit RGBA PNG, from its IDAT chunks."""
    import struct
    import zlib
    data, at, idat, size = open(path, "rb").read(), 8, b"", None
    while at < len(data):
        length, kind = struct.unpack(">I4s", data[at:at + 8])
        body = data[at + 8:at + 8 + length]
        if kind == b"IHDR":
            size = struct.unpack(">II", body[:8])
            assert body[8:10] == bytes([8, 6])           # 8 bits, RGBA
        elif kind == b"IDAT":
            idat += body
        at += 12 + length
    w, h = size
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + 4 * w)
    return raw[:, 0], raw[:, 1:].reshape(h, w, 4)


def test_png_rows_are_unfiltered_and_hold_the_encoded_bytes(tmp_path, rgba):
    from renderer.srgb import quantize
    assert dict(output.WRITE_SETTINGS["png"]) == {"png:filter": 8}
    write_image(tmp_path / "o.png", rgba)
    filters, pixels = png_rows(tmp_path / "o.png")
    assert (filters == 0).all()                            # filter type 0: None, every row
    assert np.array_equal(pixels, quantize(rgba, 8, 4))


@given(st.integers(1, 5), st.integers(1, 5), st.integers(1, 4),
       st.lists(st.tuples(st.integers(0, 10 ** 6), st.sampled_from(
           [np.nan, np.inf, -np.inf, 3.0e38, -3.0e38, 0.0, 1.0])), max_size=3))
def test_an_image_is_refused_exactly_when_it_holds_a_nan_or_an_infinity(h, w, c, put):
    from renderer.output import _check_array
    a = np.random.default_rng(h * 31 + w).random((h, w, c)).astype(np.float32)
    for at, value in put:
        a.reshape(-1)[at % a.size] = value
    if np.isfinite(a).all():
        assert _check_array("rgba", a, (h, w), c) is not None
    else:
        with pytest.raises(ValueError, match="NaN or infinite"):
            _check_array("rgba", a, (h, w), c)
