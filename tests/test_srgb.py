"""renderer.srgb against its twin, the numpy encoding output.py used before it: the same
integers for every float32 input.

Both are non-decreasing step functions of the input. So if they agree on either side of every
step of the twin (each float32 where a level is first reached, and the one before it), they
agree on every float32 in [0, 1]; the dense samples check the monotonicity and the clamping
outside [0, 1], the specials NaN, infinities, -0 and denormals.
"""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from renderer import jit, srgb

ONE = 0x3F800000


def twin_srgb_encode(linear):
    """output.srgb_encode as it was: the sRGB transfer function in float64."""
    x = np.asarray(linear, dtype=np.float64)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(np.maximum(x, 0.0031308), 1 / 2.4) - 0.055)


def twin(rgba, bits=8, channels=4):
    """output.write_image's 8/16-bit encoding as it was, in numpy (NaN cast to 0 here)."""
    scale, dtype = (65535, np.uint16) if bits == 16 else (255, np.uint8)
    with np.errstate(invalid="ignore"):      # signalling NaNs, NaN cast to an integer
        clamped = np.clip(rgba, 0.0, 1.0)
        encoded = np.concatenate([twin_srgb_encode(clamped[..., :3]), clamped[..., 3:]], axis=2)
        quantized = np.rint(encoded * scale).astype(dtype)
    return quantized[..., :channels]


def as_image(values):
    """float32 values as an (N/1024, 1024, 4) image, each value in all four channels."""
    v = np.asarray(values, dtype=np.float32).ravel()
    v = np.concatenate([v, np.zeros(-len(v) % 1024, dtype=np.float32)])
    return np.repeat(v[:, None], 4, axis=1).reshape(-1, 1024, 4)


def from_bits(patterns):
    return np.asarray(patterns, dtype=np.int64).astype(np.uint32).view(np.float32)


def assert_same(values, bits):
    image = as_image(values)
    for channels in (3, 4):
        got, expected = srgb.quantize(image, bits, channels), twin(image, bits, channels)
        assert got.dtype == expected.dtype and got.shape == expected.shape
        bad = np.argwhere(got != expected)
        assert len(bad) == 0, f"{len(bad)} differ, first at {image[tuple(bad[0][:2])]}"


SPECIALS = from_bits([
    0x00000000, 0x80000000,                          # +0, -0
    0x00000001, 0x007FFFFF, 0x80000001, 0x807FFFFF,  # denormals, both signs
    0x00800000, 0x80800000,                          # smallest normals
    0x7F800000, 0xFF800000,                          # +inf, -inf
    0x7FC00000, 0xFFC00000, 0x7F800001, 0xFFFFFFFF,  # NaNs: quiet, negative, signalling, all ones
    0x7F7FFFFF, 0xFF7FFFFF,                          # the largest finite, both signs
    ONE - 1, ONE, ONE + 1,                           # 1.0 and its neighbours
])


@pytest.mark.parametrize("bits", [8, 16])
def test_specials(bits):
    assert_same(np.concatenate([SPECIALS, np.float32([0.0031308, 0.04045, 0.5, 2.0, -1.0])]), bits)


@pytest.mark.parametrize("bits", [8, 16])
def test_dense_sample_from_minus_one_to_two(bits):
    # Every 251st float32 in [0, 1], every 4099th in [-1, 0), every 101st in (1, 2], in chunks
    samples = [np.arange(0, ONE + 1, 251), np.arange(0x80000000, 0xBF800001, 4099),
               np.arange(ONE, 0x40000001, 101)]
    for patterns in samples:
        for chunk in np.array_split(patterns, max(1, len(patterns) // 1_000_000)):
            assert_same(from_bits(chunk), bits)


def twin_steps(bits):
    """For each level k >= 1 of the twin's colour output, the bit pattern of the first float32
    in [0, 1] that reaches it (bisection over the bit patterns, every level at once)."""
    top = 2 ** bits - 1
    levels = np.arange(1, top + 1)

    def level(patterns):
        return twin(as_image(from_bits(patterns)), bits, 3)[..., 0].ravel()[:len(patterns)]

    assert level([ONE])[0] == top
    lo, hi = np.zeros(top, dtype=np.int64), np.full(top, ONE, dtype=np.int64)
    while (lo < hi).any():
        mid = (lo + hi) // 2
        reached = level(mid) >= levels
        lo, hi = np.where(reached, lo, mid + 1), np.where(reached, mid, hi)
    return lo


@pytest.mark.parametrize("bits", [8, 16])
def test_every_rounding_boundary(bits):
    steps = twin_steps(bits)
    assert (np.diff(steps) > 0).all()            # no level skipped: each is reached somewhere
    near = (steps[:, None] + np.arange(-2, 2)).ravel()   # two either side of each step
    assert_same(from_bits(near[near >= 0]), bits)


@pytest.mark.parametrize("bits", [8, 16])
def test_every_alpha_rounding_boundary(bits):
    # Alpha is rint(scale a): its steps lie at (k + 1/2) / scale; check the float32 values
    # nearest each one and two neighbours either side
    scale = 2 ** bits - 1
    nearest = ((np.arange(scale) + 0.5) / scale).astype(np.float32).view(np.int32).astype(np.int64)
    image = as_image(from_bits((nearest[:, None] + np.arange(-2, 3)).ravel()))
    assert np.array_equal(srgb.quantize(image, bits)[..., 3], twin(image, bits)[..., 3])


def test_eight_bit_tables_are_the_twins_steps():
    steps, starts = srgb._eight_bit_tables()
    assert np.array_equal(steps[1:256], twin_steps(8)) and steps[0] == 0 and steps[256] > 0x7F800000
    # A run of 2^16 bit patterns holds at most one step (the lookup's docstring says so)
    runs = (steps[1:256] - 1) >> 16
    assert np.bincount(runs).max() == 1
    assert np.array_equal(starts, np.searchsorted(steps[:256], np.arange(len(starts)) << 16, side="right") - 1)


@settings(max_examples=30)
@given(st.integers(1, 40), st.integers(1, 40), st.integers(0, 2 ** 32 - 1),
       st.sampled_from([8, 16]), st.sampled_from([3, 4]))
def test_random_images(h, w, seed, bits, channels):
    rng = np.random.default_rng(seed)
    image = rng.uniform(-0.5, 1.5, (h, w, 4)).astype(np.float32)
    image[rng.random((h, w, 4)) < 0.05] = 0.0
    assert np.array_equal(srgb.quantize(image, bits, channels), twin(image, bits, channels))


def test_a_rendered_size_image_and_any_thread_count():
    rng = np.random.default_rng(11)
    image = rng.uniform(-0.1, 1.1, (270, 480, 4)).astype(np.float32)
    expected = twin(image, 8, 4)
    before = jit.get_threads()
    try:
        for n in (1, 2):
            jit.set_threads(n)
            assert np.array_equal(srgb.quantize(image, 8, 4), expected)
            assert np.array_equal(srgb.quantize(image[::-1], 16, 3), twin(image[::-1], 16, 3))
    finally:
        jit.set_threads(before)


def test_bad_arguments_are_value_errors():
    with pytest.raises(ValueError, match="H, W, 4"):
        srgb.quantize(np.zeros((2, 2, 3), np.float32))
    with pytest.raises(ValueError, match="bits"):
        srgb.quantize(np.zeros((2, 2, 4), np.float32), bits=12)
