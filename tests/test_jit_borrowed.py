"""renderer.jit.borrowed: an array's view that counts no references in a kernel (the band
kernel's bundles)."""
import re

import numba
import numpy as np

from renderer import jit, resolve


def _refcount_calls(dispatcher):
    """The NRT_incref and NRT_decref calls left in the optimized module of a compiled kernel
    (its own function and everything it links or inlined)."""
    text = str(dispatcher.overloads[dispatcher.signatures[0]].library
               ._get_module_for_linking())
    return len(re.findall(r"call void @NRT_(?:incref|decref)", text))


@numba.njit
def _tally(a, i):
    # Not inlined: each call hands `a` on, as the band kernel hands its bundles to its callees.
    return a[i % a.shape[0]]


@numba.njit(inline="always")
def _as_is(value):
    return value


def _summing(take):
    """A kernel summing through _tally what take(its array) gives: jit.borrowed, or the
    control _as_is."""
    @numba.njit
    def total(a, n):
        b = take(a)
        s = 0.0
        for i in range(n):
            s += _tally(b[1:], i)
        return s
    return total


_sum_counted, _sum_borrowed = _summing(_as_is), _summing(jit.borrowed)


def test_a_borrowed_array_is_the_array_in_python():
    a = np.arange(3.0)
    assert jit.borrowed(a) is a


def test_a_borrowed_view_reads_and_writes_the_array_and_counts_no_references():
    a = np.arange(1.0, 9.0)
    assert _sum_borrowed(a, 100) == _sum_counted(a, 100)

    @numba.njit
    def write(a):
        b = jit.borrowed(a)
        b[2] = -1.0
        return b.shape[0], b.strides[0]

    assert write(a) == (8, 8) and a[2] == -1.0
    # The control counts references (the view a[1:] made and handed on every time); the
    # borrowed view leaves no count to take.
    assert _refcount_calls(_sum_counted) > 0
    assert _refcount_calls(_sum_borrowed) < _refcount_calls(_sum_counted)


def test_the_band_kernel_takes_its_bundles_borrowed():
    # Its own code (the bands, rows and pixels loops, the bundles' views) counts few
    # references once the bundles it reads are borrowed (the image, which it writes, is not:
    # 29 increments left); 210 before.
    import renderer
    from renderer.scene_file import parse_scene
    renderer.render(parse_scene(
        "[render]\nwidth = 24\nheight = 16\n[camera]\nposition = [0, 0, 3]\n"
        "[[lights]]\ntype = \"point\"\nposition = [2, 2, 2]\n"
        "[[objects]]\nprimitive = \"sphere\"\n"))
    library = next(iter(resolve.render_bands.overloads.values())).library
    text = str(library._get_module_for_linking())
    own = [f for f in re.split(r"\n(?=define )", text)
           if re.match(r'define [^@]*@"?_ZN8renderer7resolve12render_bands', f)]
    assert len(own) == 1
    increments = own[0].count("call void @NRT_incref")
    assert increments <= 40, increments


def test_writes_through_a_bundle_of_borrowed_arrays_reach_the_callers_arrays():
    # Numba's dead-code pass dropped this loop's writes when `borrowed` was inlined at
    # Numba's level (it took the bundle's arrays for the kernel's own). render_bands still
    # writes only through the bundles it was handed (its image), never a rebuilt one.
    from renderer.pack import Image

    @numba.njit
    def count(image, status):
        im = Image(jit.borrowed(image.rgba), jit.borrowed(image.depth),
                   jit.borrowed(image.normal), jit.borrowed(image.fragments),
                   jit.borrowed(image.covered), image.first_row, image.first_column)
        st = jit.borrowed(status)
        for b in range(im.covered.shape[0]):
            im.covered[b] = 5 + b
            st[b] = 7

    image = Image(np.zeros((2, 2, 4), np.float32), np.zeros((1, 1), np.float32),
                  np.zeros((1, 1, 3), np.float32), np.zeros(1, np.int32),
                  np.zeros(4, np.int64), 0, 0)
    status = np.zeros(4, np.int64)
    count(image, status)
    assert image.covered.tolist() == [5, 6, 7, 8] and status.tolist() == [7, 7, 7, 7]


def test_a_borrowed_bundle_is_every_array_of_it_borrowed_at_any_depth():
    from collections import namedtuple
    Inner = namedtuple("Inner", "a n")
    Outer = namedtuple("Outer", "inner b scale")

    def using(take):
        @numba.njit
        def use(bundle, n):
            mine = take(bundle)
            a, count = mine.inner
            b = mine.b
            s = 0.0
            for i in range(n):
                s += _tally(a[1:], i) * mine.scale
                b[i % b.shape[0]] += 1
            return s, count
        return use

    use, use_counted = using(jit.borrowed), using(_as_is)

    a = np.arange(1.0, 9.0)
    b, b2 = np.zeros(3, np.int64), np.zeros(3, np.int64)
    assert use(Outer(Inner(a, 7), b, 2.0), 30) == use_counted(Outer(Inner(a, 7), b2, 2.0), 30)
    assert b.tolist() == b2.tolist() == [10, 10, 10]
    assert _refcount_calls(use) < _refcount_calls(use_counted)
