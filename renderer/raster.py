"""Scanline rasterization on the exact integer grid; knows nothing of light.

Coordinates are in *samples* (the pixel grid times sqrt(samples) per axis), snapped to 1/256
of a sample in int64. A sample (x, y) has its centre at (x + 0.5, y + 0.5), i.e. at
(256 x + 128, 256 y + 128) on the snapped grid. Coverage is decided per row from the
integers alone: for each edge the first or last covered sample of the row is found by exact
floor division of the edge function, with the top-left rule for centres on an edge. No row
depends on the one before it, so no error accumulates and two triangles sharing an edge cover
each sample on it exactly once.

Along each span the attributes advance incrementally, I' = I + dI per sample (the seed's
Gouraud formulas), from the value at the span's first sample. The three running sums are the
one place the inner loop keeps float64: in float32 they drift by half an ulp a step (3e-7 in
a barycentric after 16 steps, 3e-4 world units across a 1000-unit triangle); in float64 a
16384-sample span stays within 1e-11. What they produce is stored as float32. The attributes
are 1/w (the depth key: larger is nearer, and it is exactly linear in screen space) and the
barycentric coordinates (b1, b2) of the source triangle — divided by w when perspective-correct,
as they are when affine. Every shading attribute (colour, normal, position) is a linear
combination of the corner values with these weights, so interpolating them is interpolating
the attributes.

Threads own horizontal bands of rows; triangles are binned per band in submission order, so
no two threads write the same sample and the image is identical for any thread count.
"""
import numpy as np

from .jit import kernel, parallel_kernel, prange
from .pack import FRAGMENT_BYTES, LAYER_INDEX_BYTES, SAMPLE_BYTES

SUBPIXEL = 256                 # 1/256 of a sample
HALF = 128                     # a sample centre's offset on the snapped grid
BAND_PIXEL_ROWS = 16           # rows of pixels per band (times sqrt(samples) sample rows)
EMPTY = -1                     # sample id where nothing is drawn

# Per-triangle edge record columns.
E_AX, E_AY, E_DX, E_DY, E_TL = 0, 1, 2, 3, 4


@kernel
def _snap(v):
    return np.int64(np.floor(v * SUBPIXEL + 0.5))


@kernel
def _ceil_div(a, b):
    """ceil(a / b) for int64, b > 0."""
    return -((-a) // b)


@parallel_kernel
def _setup(corners_clip, corners_bary, source, width_samples, height_samples, cull_backfaces,
           perspective_correct, depth_from_z, reached, valid, tri_id, edges, bounds, ref,
           planes):
    ws = np.float64(width_samples)
    hs = np.float64(height_samples)
    for t in prange(corners_clip.shape[0]):
        reached[t] = False
        valid[t] = False
        # Project and snap each corner; gather its attributes (1/w, b1, b2).
        xs = np.empty(3, dtype=np.int64)
        ys = np.empty(3, dtype=np.int64)
        attr = np.empty((3, 3))
        behind = False
        for k in range(3):
            w = corners_clip[t, k, 3]
            if not w > 0.0:             # clipping leaves w >= near; guard malformed input
                behind = True
                break
            x_ndc = corners_clip[t, k, 0] / w
            y_ndc = corners_clip[t, k, 1] / w
            xs[k] = _snap((x_ndc + 1.0) * 0.5 * ws)
            ys[k] = _snap((1.0 - y_ndc) * 0.5 * hs)
            q = 1.0 / w
            b1 = np.float64(corners_bary[t, k, 0])
            b2 = np.float64(corners_bary[t, k, 1])
            # The depth key, larger = nearer: 1/w, or 1 - z/w for an orthographic projection
            # (w = 1 everywhere), both exactly linear on the screen.
            attr[k, 0] = 1.0 - corners_clip[t, k, 2] * q if depth_from_z else q
            attr[k, 1] = b1 * q if perspective_correct else b1
            attr[k, 2] = b2 * q if perspective_correct else b2
        if behind:
            continue
        # Orientation from the snapped integers: front faces run clockwise on the y-down grid.
        area2 = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (ys[1] - ys[0]) * (xs[2] - xs[0])
        if area2 == 0:
            continue
        back = area2 > 0
        if back and cull_backfaces:
            continue
        if not back:
            # Swap corners 1 and 2 so every triangle is rasterized with area2 > 0.
            xs[1], xs[2] = xs[2], xs[1]
            ys[1], ys[2] = ys[2], ys[1]
            for c in range(3):
                attr[1, c], attr[2, c] = attr[2, c], attr[1, c]
            area2 = -area2
        reached[t] = True           # survived culling: it is rasterized, covered or not
        # Rows and columns of sample centres inside the bounding box, clamped to the image.
        y_first = max(_ceil_div(min(ys[0], ys[1], ys[2]) - HALF, SUBPIXEL), 0)
        y_last = min((max(ys[0], ys[1], ys[2]) - HALF) // SUBPIXEL, height_samples - 1)
        x_first = max(_ceil_div(min(xs[0], xs[1], xs[2]) - HALF, SUBPIXEL), 0)
        x_last = min((max(xs[0], xs[1], xs[2]) - HALF) // SUBPIXEL, width_samples - 1)
        if y_first > y_last or x_first > x_last:
            continue
        # Edges v0->v1, v1->v2, v2->v0 with their top-left flags.
        for e in range(3):
            a = e
            b = (e + 1) % 3
            dx = xs[b] - xs[a]
            dy = ys[b] - ys[a]
            edges[t, e, E_AX] = xs[a]
            edges[t, e, E_AY] = ys[a]
            edges[t, e, E_DX] = dx
            edges[t, e, E_DY] = dy
            edges[t, e, E_TL] = 1 if (dy < 0 or (dy == 0 and dx > 0)) else 0
        bounds[t, 0] = y_first
        bounds[t, 1] = y_last
        bounds[t, 2] = x_first
        bounds[t, 3] = x_last
        # Plane equation of each attribute, in sample units, about corner 0.
        x0 = xs[0] / SUBPIXEL
        y0 = ys[0] / SUBPIXEL
        ex1 = (xs[1] - xs[0]) / SUBPIXEL
        ey1 = (ys[1] - ys[0]) / SUBPIXEL
        ex2 = (xs[2] - xs[0]) / SUBPIXEL
        ey2 = (ys[2] - ys[0]) / SUBPIXEL
        area = area2 / (SUBPIXEL * SUBPIXEL)
        ref[t, 0] = x0
        ref[t, 1] = y0
        for c in range(3):
            d1 = attr[1, c] - attr[0, c]
            d2 = attr[2, c] - attr[0, c]
            planes[t, c, 0] = attr[0, c]
            planes[t, c, 1] = (d1 * ey2 - d2 * ey1) / area
            planes[t, c, 2] = (d2 * ex1 - d1 * ex2) / area
        tri_id[t] = 2 * source[t] + (1 if back else 0)
        valid[t] = True


@kernel
def _bin(valid, bounds, band_rows, n_bands, band_start, band_tris):
    """Triangles per band, in submission order (counting pass, then filling pass)."""
    counts = np.zeros(n_bands + 1, dtype=np.int64)
    for t in range(valid.shape[0]):
        if valid[t]:
            for b in range(bounds[t, 0] // band_rows, bounds[t, 1] // band_rows + 1):
                counts[b + 1] += 1
    for b in range(n_bands):
        counts[b + 1] += counts[b]
    band_start[:] = counts
    fill = counts[:n_bands].copy()
    for t in range(valid.shape[0]):
        if valid[t]:
            for b in range(bounds[t, 0] // band_rows, bounds[t, 1] // band_rows + 1):
                band_tris[fill[b]] = t
                fill[b] += 1


@kernel
def _span(edges, bounds, t, y):
    """The first and last covered sample of row y (first > last when none), exactly."""
    big_y = np.int64(y) * SUBPIXEL + HALF
    x_lo = bounds[t, 2]
    x_hi = bounds[t, 3]
    for e in range(3):
        dy = edges[t, e, E_DY]
        # Inside when -dy X + k > 0, X = 256 x + 128 (top-left edges count their centres).
        k = (edges[t, e, E_DX] * (big_y - edges[t, e, E_AY]) + dy * edges[t, e, E_AX]
             + edges[t, e, E_TL])
        if dy < 0:
            x_min = (-k) // (-dy) + 1
            x_lo = max(x_lo, _ceil_div(x_min - HALF, SUBPIXEL))
        elif dy > 0:
            x_max = _ceil_div(k, dy) - 1
            x_hi = min(x_hi, (x_max - HALF) // SUBPIXEL)
        elif k <= 0:
            return np.int64(1), np.int64(0)
    return x_lo, x_hi


# What the raster pass does with each covered sample.
OPAQUE = 0        # depth test against the sample buffer, keep the nearest
COUNT_LAYERS = 1  # count fragments in front of the opaque surface (transparent triangles)
FILL_LAYERS = 2   # write them into each sample's slice of the fragment lists


@parallel_kernel
def _raster(edges, bounds, ref, planes, tri_id, band_start, band_tris, band_rows,
            width_samples, height_samples, perspective_correct, count_fragments, mode,
            depth_q, sample_id, sample_b1, sample_b2, fragments,
            layer_start, layer_fill, layer_q, layer_id, layer_b1, layer_b2):
    n_bands = band_start.shape[0] - 1
    for band in prange(n_bands):
        band_lo = band * band_rows
        band_hi = min(band_lo + band_rows, height_samples) - 1
        for i in range(band_start[band], band_start[band + 1]):
            t = band_tris[i]
            tid = tri_id[t]
            for y in range(max(bounds[t, 0], band_lo), min(bounds[t, 1], band_hi) + 1):
                x_lo, x_hi = _span(edges, bounds, t, y)
                if x_lo > x_hi:
                    continue
                # Attributes at the span's first sample centre, from the plane equations.
                px = x_lo + 0.5 - ref[t, 0]
                py = y + 0.5 - ref[t, 1]
                base_q = planes[t, 0, 0] + planes[t, 0, 1] * px + planes[t, 0, 2] * py
                base_1 = planes[t, 1, 0] + planes[t, 1, 1] * px + planes[t, 1, 2] * py
                base_2 = planes[t, 2, 0] + planes[t, 2, 1] * px + planes[t, 2, 2] * py
                dq = planes[t, 0, 1]
                d1 = planes[t, 1, 1]
                d2 = planes[t, 2, 1]
                q64 = base_q
                u64 = base_1
                v64 = base_2
                row = np.int64(y) * width_samples
                if count_fragments:
                    for x in range(x_lo, x_hi + 1):
                        fragments[row + x] += 1
                if mode == OPAQUE:
                    for x in range(x_lo, x_hi + 1):
                        s = row + x
                        q = np.float32(q64)
                        # Nearer (larger 1/w) wins; at equal depth the earlier triangle.
                        old = depth_q[s]
                        if q > old or (q == old and tid < sample_id[s]):
                            depth_q[s] = q
                            sample_id[s] = tid
                            if perspective_correct:
                                inv_q = np.float32(1.0) / q
                                sample_b1[s] = np.float32(u64) * inv_q
                                sample_b2[s] = np.float32(v64) * inv_q
                            else:
                                sample_b1[s] = np.float32(u64)
                                sample_b2[s] = np.float32(v64)
                        q64 += dq
                        u64 += d1
                        v64 += d2
                    continue
                # Transparent triangles: the fragments in front of the opaque surface.
                for x in range(x_lo, x_hi + 1):
                    s = row + x
                    q = np.float32(q64)
                    if q > depth_q[s]:
                        if mode == COUNT_LAYERS:
                            layer_start[s + 1] += 1
                        else:
                            k = layer_start[s] + layer_fill[s]
                            layer_fill[s] += 1
                            layer_q[k] = q
                            layer_id[k] = tid
                            if perspective_correct:
                                inv_q = np.float32(1.0) / q
                                layer_b1[k] = np.float32(u64) * inv_q
                                layer_b2[k] = np.float32(v64) * inv_q
                            else:
                                layer_b1[k] = np.float32(u64)
                                layer_b2[k] = np.float32(v64)
                    q64 += dq
                    u64 += d1
                    v64 += d2


class SampleBuffer:
    """What the rasterizer leaves per sample: depth key 1/w, triangle id, barycentrics."""

    BYTES_PER_SAMPLE = SAMPLE_BYTES

    def __init__(self, width_samples, height_samples, count_fragments=False):
        n = width_samples * height_samples
        self.width, self.height = width_samples, height_samples
        self.depth_q = np.zeros(n, dtype=np.float32)
        self.sample_id = np.full(n, EMPTY, dtype=np.int32)
        self.b1 = np.zeros(n, dtype=np.float32)
        self.b2 = np.zeros(n, dtype=np.float32)
        self.fragments = np.zeros(n if count_fragments else 1, dtype=np.int32)


class Layers:
    """Transparent fragments per sample: sample s owns [start[s], start[s + 1]) of the lists,
    in submission order."""

    BYTES_PER_FRAGMENT = FRAGMENT_BYTES
    BYTES_PER_SAMPLE = LAYER_INDEX_BYTES  # its start (int64) and fill count (int32)

    def __init__(self, n_samples):
        self.start = np.zeros(n_samples + 1, dtype=np.int64)
        self.fill = np.zeros(1, dtype=np.int32)
        self.q = np.zeros(1, dtype=np.float32)
        self.id = np.zeros(1, dtype=np.int32)
        self.b1 = np.zeros(1, dtype=np.float32)
        self.b2 = np.zeros(1, dtype=np.float32)

    @classmethod
    def empty(cls):
        """No transparent fragments: a one-element start array (every slice is empty)."""
        return cls(0)

    def allocate(self):
        np.cumsum(self.start, out=self.start)
        n = int(self.start[-1])
        self.fill = np.zeros(len(self.start) - 1, dtype=np.int32)
        self.q = np.zeros(n, dtype=np.float32)
        self.id = np.zeros(n, dtype=np.int32)
        self.b1 = np.zeros(n, dtype=np.float32)
        self.b2 = np.zeros(n, dtype=np.float32)


class Triangles:
    """Triangles set up for rasterization: integer edges, rows, attribute planes, bands."""

    def __init__(self, corners_clip, corners_bary, source, width_samples, height_samples, *,
                 samples_per_axis=1, cull_backfaces=True, perspective_correct=True,
                 depth_from_z=False):
        m = len(corners_clip)
        self.width, self.height = width_samples, height_samples
        self.perspective_correct = perspective_correct
        self.reached = np.zeros(m, dtype=np.bool_)
        self.valid = np.zeros(m, dtype=np.bool_)
        self.tri_id = np.zeros(m, dtype=np.int32)
        self.edges = np.zeros((m, 3, 5), dtype=np.int64)
        self.bounds = np.zeros((m, 4), dtype=np.int64)
        self.ref = np.zeros((m, 2), dtype=np.float64)
        self.planes = np.zeros((m, 3, 3), dtype=np.float64)
        if m:
            _setup(corners_clip, corners_bary, source, width_samples, height_samples,
                   cull_backfaces, perspective_correct, depth_from_z, self.reached, self.valid,
                   self.tri_id,
                   self.edges, self.bounds, self.ref, self.planes)
        # Bin per band of rows, in submission order.
        self.band_rows = BAND_PIXEL_ROWS * samples_per_axis
        n_bands = -(-height_samples // self.band_rows)
        self.band_start = np.zeros(n_bands + 1, dtype=np.int64)
        spans = self.bounds[:, 1] // self.band_rows - self.bounds[:, 0] // self.band_rows + 1
        self.band_tris = np.zeros(int(np.sum(spans[self.valid])), dtype=np.int64)
        _bin(self.valid, self.bounds, self.band_rows, n_bands, self.band_start, self.band_tris)

    @property
    def count(self):
        """Triangles that reached rasterization: not culled, not of zero area once snapped
        (whether or not any sample centre falls inside them)."""
        return int(self.reached.sum())

    def draw(self, buf, mode=OPAQUE, layers=None, count_fragments=False):
        layers = layers or Layers.empty()
        _raster(self.edges, self.bounds, self.ref, self.planes, self.tri_id, self.band_start,
                self.band_tris, self.band_rows, self.width, self.height,
                self.perspective_correct, count_fragments, mode, buf.depth_q, buf.sample_id,
                buf.b1, buf.b2, buf.fragments, layers.start, layers.fill, layers.q, layers.id,
                layers.b1, layers.b2)


def rasterize(corners_clip, corners_bary, source, width_samples, height_samples, *,
              samples_per_axis=1, cull_backfaces=True, perspective_correct=True,
              count_fragments=False, depth_from_z=False):
    """Rasterize clipped triangles into a new SampleBuffer; returns (buffer, triangles drawn).

    `sample_id` holds 2 * source triangle + (1 if seen from the back), or EMPTY.
    """
    tris = Triangles(corners_clip, corners_bary, source, width_samples, height_samples,
                     samples_per_axis=samples_per_axis, cull_backfaces=cull_backfaces,
                     perspective_correct=perspective_correct, depth_from_z=depth_from_z)
    buf = SampleBuffer(width_samples, height_samples, count_fragments)
    tris.draw(buf, count_fragments=count_fragments)
    return buf, tris.count


def rasterize_layers(tris, buf, max_bytes=None):
    """The fragments of `tris` in front of the opaque surfaces in `buf`, as per-sample lists.
    Counted first: MemoryError, before allocating, when the lists would pass `max_bytes`."""
    layers = Layers(tris.width * tris.height)
    tris.draw(buf, COUNT_LAYERS, layers)
    needed = int(layers.start.sum()) * Layers.BYTES_PER_FRAGMENT
    if max_bytes is not None and needed > max_bytes:
        raise MemoryError(f"{needed / 2**30:.1f} GiB of transparent fragments")
    layers.allocate()
    tris.draw(buf, FILL_LAYERS, layers)
    return layers
