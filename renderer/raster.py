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

The stages, each a kernel over arrays:
1. `project` — every vertex once: clip space, its outcode (the planes it lies outside of),
   its snapped raster position and depth key. A triangle inside every plane is never copied:
   the later stages read its corners through the face list.
2. `setup` — every face: rejected when all corners are outside one plane, handed to the
   clipper (clip.py) when it crosses one, dropped when it has zero area once snapped, is
   culled, or its box holds no sample centre; otherwise its rows are recorded. The clipper's
   pieces carry their own corners.
3. `bin` — the triangles that reach a band of rows, per band, in a fixed order (chunks of
   the triangle list, independent of the thread count).
4. `raster_band` — one band: every binned triangle's edges and attribute planes from its
   snapped corners, then its spans, into the band's buffers. The image's bands run in
   parallel (shade.py for the image itself, `rasterize` and `render_depth` here), so no two
   threads write the same sample and the image is identical for any thread count; and since
   the depth test breaks ties by triangle id, not by drawing order, the result depends on
   neither the order nor the banding.
"""
from collections import namedtuple

import numpy as np

from . import clip
from .jit import (
    called_kernel, inline_kernel, kernel, linked_inline_kernel, run_workers, share)
from .pack import BAND_PIXEL_ROWS, SAMPLE_BYTES

SUBPIXEL = 256                 # 1/256 of a sample
HALF = 128                     # a sample centre's offset on the snapped grid
EMPTY = -1                     # sample id where nothing is drawn
BIN_CHUNKS = 64                # the triangle list is binned in this many chunks, in order

# Vertex outcodes: a bit per clip plane the vertex lies outside of (clip.plane_distance's
# planes, in its order), and one for a vertex that cannot be projected (w <= 0 or NaN).
OUTSIDE_BEHIND = 64

# What setup decides per triangle.
DROPPED = 0        # outside a plane, culled, or of zero area once snapped
DRAW = 1           # binned: rows [first, last] of sample centres may be covered
CLIP = 2           # crosses a plane: the clipper's pieces replace it
NO_SAMPLES = 3     # reached rasterization (not culled), but its box holds no sample centre

# What the raster pass does with each covered sample.
OPAQUE = 0        # depth test against the sample buffer, keep the nearest (id, b1, b2 too)
COUNT_LAYERS = 1  # count fragments in front of the opaque surface (transparent triangles)
FILL_LAYERS = 2   # write them into each sample's slice of the fragment lists
DEPTH_ONLY = 3    # keep the nearest depth key only (shadow maps)
COUNT_ONLY = 4    # count the fragments at each sample, nothing else (the fragments AOV)

#: per vertex: snapped raster position (int64) and depth key (float64); `code` its outcode
Projected = namedtuple("Projected", "x y q code")
#: the clipper's pieces: snapped corners (P, 3) int64, attributes (P, 3, 3) float64 (depth key,
#: b1 and b2, divided by w when perspective-correct), source face (P,) int32
Pieces = namedtuple("Pieces", "x y attr source")
#: what the raster pass reads: the faces and their projected vertices, the pieces, the bins
Setup = namedtuple("Setup", "faces vertices pieces perspective_correct band_rows band_start "
                            "band_tris width height")
#: what the opaque pass writes per sample; `fragments` a count per sample of the whole image,
#: or a 1-element array when not counted
Samples = namedtuple("Samples", "q id b1 b2 fragments")
#: transparent fragments: sample s owns [start[s], start[s + 1]) of q, id, b1, b2
Layers = namedtuple("Layers", "start fill q id b1 b2")


def no_layers():
    """No transparent fragments: a one-element start array (every slice is empty)."""
    one = np.zeros(1, dtype=np.int64)
    return Layers(one, np.zeros(1, np.int32), np.zeros(1, np.float32),
                  np.zeros(1, np.int32), np.zeros(1, np.float32), np.zeros(1, np.float32))


@inline_kernel
def _snap(v):
    return np.int64(np.floor(v * SUBPIXEL + 0.5))


@inline_kernel
def _ceil_div(a, b):
    """ceil(a / b) for int64, b > 0."""
    return -((-a) // b)


# --------------------------------------------------------------------------------------------
# 1. Vertices

@kernel
def _project(worker, workers, clip_from_world, positions, width_samples, height_samples, gx,
             gy, depth_from_z, out_x, out_y, out_q, out_code):
    ws = np.float64(width_samples)
    hs = np.float64(height_samples)
    m = clip_from_world
    first, last = share(positions.shape[0], worker, workers)
    for v in range(first, last):
        x, y, z, w = clip.to_clip(m, positions[v, 0], positions[v, 1], positions[v, 2])
        # The planes it lies outside of (NaN counts as outside).
        code = 0
        for plane in range(6):
            if not clip.plane_distance(x, y, z, w, plane, gx, gy) >= 0.0:
                code |= 1 << plane
        if not w > 0.0:
            code |= OUTSIDE_BEHIND
            w = 1.0
        out_code[v] = code
        # Snapped raster position and depth key: 1/w, or 1 - z/w for an orthographic
        # projection (w = 1 everywhere); both exactly linear on the screen.
        q = 1.0 / w
        out_x[v] = _snap((x / w + 1.0) * 0.5 * ws) if code == 0 else 0
        out_y[v] = _snap((1.0 - y / w) * 0.5 * hs) if code == 0 else 0
        out_q[v] = 1.0 - z * q if depth_from_z else q


def project(clip_from_world, positions_world, width_samples, height_samples, depth_from_z=False):
    """Every vertex through `clip_from_world` (4x4 float64) to the snapped raster grid."""
    n = len(positions_world)
    out = Projected(np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.float64),
                    np.empty(n, np.uint8))
    if n:
        gx, gy = clip.guard_band(width_samples, height_samples)
        run_workers(_project, np.ascontiguousarray(clip_from_world, dtype=np.float64),
                    positions_world, width_samples, height_samples, gx, gy, depth_from_z, *out,
                    items=n)
    return out


# --------------------------------------------------------------------------------------------
# 2. Triangles

@inline_kernel
def _rows(x0, y0, x1, y1, x2, y2, width_samples, height_samples, cull_backfaces):
    """(status, first row, last row) of a triangle with snapped corners."""
    area2 = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
    if area2 == 0:
        return DROPPED, 0, -1
    # Front faces run clockwise on the y-down grid (area2 < 0).
    if area2 > 0 and cull_backfaces:
        return DROPPED, 0, -1
    # Rows and columns of sample centres inside the bounding box, clamped to the image.
    y_first = max(_ceil_div(min(y0, y1, y2) - HALF, SUBPIXEL), 0)
    y_last = min((max(y0, y1, y2) - HALF) // SUBPIXEL, height_samples - 1)
    x_first = max(_ceil_div(min(x0, x1, x2) - HALF, SUBPIXEL), 0)
    x_last = min((max(x0, x1, x2) - HALF) // SUBPIXEL, width_samples - 1)
    if y_first > y_last or x_first > x_last:
        return NO_SAMPLES, 0, -1
    return DRAW, y_first, y_last


@kernel
def _setup_faces(worker, workers, faces, vx, vy, vcode, select, width_samples, height_samples,
                 cull_backfaces, status, rows):
    everything = select.shape[0] == 0
    first, last = share(faces.shape[0], worker, workers)
    for t in range(first, last):
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        ca, cb, cc = vcode[a], vcode[b], vcode[c]
        if not (everything or select[t]):
            status[t] = DROPPED              # not in this pass (opaque or transparent)
            rows[t, 0], rows[t, 1] = 0, -1
        elif (ca & cb & cc) != 0:
            status[t] = DROPPED              # wholly outside one plane
            rows[t, 0], rows[t, 1] = 0, -1
        elif (ca | cb | cc) != 0:
            status[t] = CLIP
            rows[t, 0], rows[t, 1] = 0, -1
        else:
            s, first, last = _rows(vx[a], vy[a], vx[b], vy[b], vx[c], vy[c], width_samples,
                                   height_samples, cull_backfaces)
            status[t] = s
            rows[t, 0], rows[t, 1] = first, last


@kernel
def _project_pieces(corners_clip, corners_bary, width_samples, height_samples,
                    perspective_correct, depth_from_z, cull_backfaces, out_x, out_y, out_attr,
                    status, rows):
    ws = np.float64(width_samples)
    hs = np.float64(height_samples)
    for t in range(corners_clip.shape[0]):
        behind = False
        for k in range(3):
            w = corners_clip[t, k, 3]
            if not w > 0.0:             # clipping leaves w >= near; guard malformed input
                behind = True
                w = 1.0
            q = 1.0 / w
            out_x[t, k] = _snap((corners_clip[t, k, 0] / w + 1.0) * 0.5 * ws)
            out_y[t, k] = _snap((1.0 - corners_clip[t, k, 1] / w) * 0.5 * hs)
            b1 = np.float64(corners_bary[t, k, 0])
            b2 = np.float64(corners_bary[t, k, 1])
            out_attr[t, k, 0] = 1.0 - corners_clip[t, k, 2] * q if depth_from_z else q
            out_attr[t, k, 1] = b1 * q if perspective_correct else b1
            out_attr[t, k, 2] = b2 * q if perspective_correct else b2
        if behind:
            status[t] = DROPPED
            rows[t, 0], rows[t, 1] = 0, -1
            continue
        s, first, last = _rows(out_x[t, 0], out_y[t, 0], out_x[t, 1], out_y[t, 1], out_x[t, 2],
                               out_y[t, 2], width_samples, height_samples, cull_backfaces)
        status[t] = s
        rows[t, 0], rows[t, 1] = first, last


def _pieces(corners_clip, corners_bary, source, width_samples, height_samples,
            perspective_correct, depth_from_z, cull_backfaces):
    """Explicit triangles (clip-space corners, barycentrics, source faces) as Pieces, with
    their status and rows."""
    n = len(corners_clip)
    pieces = Pieces(np.empty((n, 3), np.int64), np.empty((n, 3), np.int64),
                    np.empty((n, 3, 3), np.float64), np.ascontiguousarray(source, np.int32))
    status = np.zeros(n, np.uint8)
    rows = np.zeros((n, 2), np.int32)
    if n:
        _project_pieces(np.ascontiguousarray(corners_clip, np.float64),
                        np.ascontiguousarray(corners_bary, np.float32), width_samples,
                        height_samples, perspective_correct, depth_from_z, cull_backfaces,
                        pieces.x, pieces.y, pieces.attr, status, rows)
    return pieces, status, rows


# --------------------------------------------------------------------------------------------
# 3. Bins

@kernel
def _bin_count(status, rows, band_rows, counts):
    """counts[chunk, band + 1]: triangles of each chunk of the list that reach each band."""
    n = status.shape[0]
    chunks = counts.shape[0]
    per = (n + chunks - 1) // chunks
    for c in range(chunks):
        for t in range(c * per, min(n, (c + 1) * per)):
            if status[t] == DRAW:
                for b in range(rows[t, 0] // band_rows, rows[t, 1] // band_rows + 1):
                    counts[c, b + 1] += 1


@kernel
def _bin_fill(status, rows, band_rows, first_id, offsets, band_tris):
    """Each chunk writes its triangles (first_id + index) into each band's list, in order."""
    n = status.shape[0]
    chunks = offsets.shape[0]
    per = (n + chunks - 1) // chunks
    for c in range(chunks):
        for t in range(c * per, min(n, (c + 1) * per)):
            if status[t] == DRAW:
                for b in range(rows[t, 0] // band_rows, rows[t, 1] // band_rows + 1):
                    band_tris[offsets[c, b]] = first_id + t
                    offsets[c, b] += 1


def bin_triangles(parts, band_rows, n_bands):
    """Per band, the triangles that reach it: `parts` is a list of (status, rows, first id);
    returns (band_start (n_bands + 1,) int64, band_tris int32), in a fixed order: the parts
    in turn, each in BIN_CHUNKS chunks in order, whatever the number of threads."""
    counts = [np.zeros((BIN_CHUNKS, n_bands + 1), np.int64) for _ in parts]
    for (status, rows, _), count in zip(parts, counts):
        if len(status):
            _bin_count(status, rows, band_rows, count)
    # Offsets: band b's list holds part 0's chunks in order, then part 1's ...
    per_chunk = np.concatenate([c[:, 1:] for c in counts], axis=0)      # (chunks, bands)
    band_start = np.zeros(n_bands + 1, np.int64)
    np.cumsum(per_chunk.sum(axis=0), out=band_start[1:])
    starts = band_start[:-1] + np.cumsum(per_chunk, axis=0) - per_chunk
    band_tris = np.empty(int(band_start[-1]), np.int32)
    for i, (status, rows, first_id) in enumerate(parts):
        if len(status):
            offsets = np.ascontiguousarray(starts[i * BIN_CHUNKS:(i + 1) * BIN_CHUNKS])
            _bin_fill(status, rows, band_rows, first_id, offsets, band_tris)
    return band_start, band_tris


# --------------------------------------------------------------------------------------------
# 4. Bands

@inline_kernel
def _corners(t, faces, vx, vy, vq, perspective_correct, px, py, pattr, psource):
    """Snapped corners, attributes (depth key, b1, b2 as the spans interpolate them) and
    source face of triangle t: a face read through the vertex list, or a piece."""
    n_faces = faces.shape[0]
    if t < n_faces:
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        qa, qb, qc = vq[a], vq[b], vq[c]
        one_b = qb if perspective_correct else 1.0
        one_c = qc if perspective_correct else 1.0
        return (vx[a], vy[a], vx[b], vy[b], vx[c], vy[c],
                qa, 0.0, 0.0, qb, one_b, 0.0, qc, 0.0, one_c, np.int64(t))
    i = t - n_faces
    return (px[i, 0], py[i, 0], px[i, 1], py[i, 1], px[i, 2], py[i, 2],
            pattr[i, 0, 0], pattr[i, 0, 1], pattr[i, 0, 2], pattr[i, 1, 0], pattr[i, 1, 1],
            pattr[i, 1, 2], pattr[i, 2, 0], pattr[i, 2, 1], pattr[i, 2, 2],
            np.int64(psource[i]))


@linked_inline_kernel
def _edge_bound(ax, ay, dx, dy, top_left, big_y, x_lo, x_hi):
    """Narrow [x_lo, x_hi] to the samples of row big_y (snapped) inside one edge; (1, 0)
    when the row lies wholly outside it."""
    # Inside when -dy X + k > 0, X = 256 x + 128 (top-left edges count their centres).
    k = dx * (big_y - ay) + dy * ax + top_left
    if dy < 0:
        x_min = (-k) // (-dy) + 1
        x_lo = max(x_lo, _ceil_div(x_min - HALF, SUBPIXEL))
    elif dy > 0:
        x_max = _ceil_div(k, dy) - 1
        x_hi = min(x_hi, (x_max - HALF) // SUBPIXEL)
    elif k <= 0:
        return np.int64(1), np.int64(0)
    return x_lo, x_hi


@linked_inline_kernel
def _top_left(dx, dy):
    return 1 if (dy < 0 or (dy == 0 and dx > 0)) else 0


@called_kernel
def raster_band(band, row0, setup, mode, samples, layers):
    """Rasterize band `band`'s triangles into buffers whose row 0 is sample row `row0` (0 for
    a whole-image buffer, the band's first row for a band of its own); the layer lists are
    indexed the same way, `samples.fragments` as a whole image (counted when it is one),
    or in COUNT_ONLY mode as the rows from `row0` on. Returns the fragments counted for the
    layers (COUNT_LAYERS), else 0."""
    # Arrays out of their bundles once, not at every sample.
    faces, (vx, vy, vq, _), (piece_x, piece_y, piece_attr, piece_source), \
        perspective_correct, band_rows, band_start, band_tris, ws, hs = setup
    sq, sid, sb1, sb2, sfragments = samples
    lstart, lfill, lq, lid, lb1, lb2 = layers
    band_lo = band * band_rows
    band_hi = min(band_lo + band_rows, hs) - 1
    count_fragments = mode == COUNT_ONLY or sfragments.shape[0] == ws * hs
    fragment_row0 = row0 if mode == COUNT_ONLY else 0
    total = np.int64(0)
    for i in range(band_start[band], band_start[band + 1]):
        t = band_tris[i]
        (x0, y0, x1, y1, x2, y2, a0q, a01, a02, a1q, a11, a12, a2q, a21, a22,
         source) = _corners(t, faces, vx, vy, vq, perspective_correct, piece_x, piece_y,
                            piece_attr, piece_source)
        # Orientation from the snapped integers: front faces run clockwise on the y-down grid.
        area2 = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
        back = area2 > 0
        if not back:
            # Swap corners 1 and 2 so every triangle is rasterized with area2 > 0.
            x1, x2 = x2, x1
            y1, y2 = y2, y1
            a1q, a2q = a2q, a1q
            a11, a21 = a21, a11
            a12, a22 = a22, a12
            area2 = -area2
        tid = np.int32(2 * source + (1 if back else 0))
        y_first = max(_ceil_div(min(y0, y1, y2) - HALF, SUBPIXEL), band_lo)
        y_last = min((max(y0, y1, y2) - HALF) // SUBPIXEL, band_hi)
        x_first = max(_ceil_div(min(x0, x1, x2) - HALF, SUBPIXEL), 0)
        x_last = min((max(x0, x1, x2) - HALF) // SUBPIXEL, ws - 1)
        # Edges v0->v1, v1->v2, v2->v0 with their top-left flags.
        e0dx, e0dy = x1 - x0, y1 - y0
        e1dx, e1dy = x2 - x1, y2 - y1
        e2dx, e2dy = x0 - x2, y0 - y2
        tl0, tl1, tl2 = _top_left(e0dx, e0dy), _top_left(e1dx, e1dy), _top_left(e2dx, e2dy)
        # Plane equation of each attribute, in sample units, about corner 0.
        rx = x0 / SUBPIXEL
        ry = y0 / SUBPIXEL
        ex1 = (x1 - x0) / SUBPIXEL
        ey1 = (y1 - y0) / SUBPIXEL
        ex2 = (x2 - x0) / SUBPIXEL
        ey2 = (y2 - y0) / SUBPIXEL
        area = area2 / (SUBPIXEL * SUBPIXEL)
        dq1, dq2 = a1q - a0q, a2q - a0q
        d11, d12 = a11 - a01, a21 - a01
        d21, d22 = a12 - a02, a22 - a02
        pq_x = (dq1 * ey2 - dq2 * ey1) / area
        pq_y = (dq2 * ex1 - dq1 * ex2) / area
        p1_x = (d11 * ey2 - d12 * ey1) / area
        p1_y = (d12 * ex1 - d11 * ex2) / area
        p2_x = (d21 * ey2 - d22 * ey1) / area
        p2_y = (d22 * ex1 - d21 * ex2) / area
        for y in range(y_first, y_last + 1):
            big_y = np.int64(y) * SUBPIXEL + HALF
            x_lo, x_hi = _edge_bound(x0, y0, e0dx, e0dy, tl0, big_y, x_first, x_last)
            x_lo, x_hi = _edge_bound(x1, y1, e1dx, e1dy, tl1, big_y, x_lo, x_hi)
            x_lo, x_hi = _edge_bound(x2, y2, e2dx, e2dy, tl2, big_y, x_lo, x_hi)
            if x_lo > x_hi:
                continue
            row = (np.int64(y) - row0) * ws
            if count_fragments:
                image_row = (np.int64(y) - fragment_row0) * ws
                for x in range(x_lo, x_hi + 1):
                    sfragments[image_row + x] += 1
            if mode == COUNT_ONLY:
                continue
            # Attributes at the span's first sample centre, from the plane equations.
            px = x_lo + 0.5 - rx
            py = y + 0.5 - ry
            q64 = a0q + pq_x * px + pq_y * py
            u64 = a01 + p1_x * px + p1_y * py
            v64 = a02 + p2_x * px + p2_y * py
            if mode == DEPTH_ONLY:
                for x in range(x_lo, x_hi + 1):
                    q = np.float32(q64)
                    if q > sq[row + x]:
                        sq[row + x] = q
                    q64 += pq_x
                continue
            if mode == OPAQUE:
                for x in range(x_lo, x_hi + 1):
                    s = row + x
                    q = np.float32(q64)
                    # Nearer (larger 1/w) wins; at equal depth the earlier triangle.
                    old = sq[s]
                    if q > old or (q == old and tid < sid[s]):
                        sq[s] = q
                        sid[s] = tid
                        if perspective_correct:
                            inv_q = np.float32(1.0) / q
                            sb1[s] = np.float32(u64) * inv_q
                            sb2[s] = np.float32(v64) * inv_q
                        else:
                            sb1[s] = np.float32(u64)
                            sb2[s] = np.float32(v64)
                    q64 += pq_x
                    u64 += p1_x
                    v64 += p2_x
                continue
            # Transparent triangles: the fragments in front of the opaque surface.
            for x in range(x_lo, x_hi + 1):
                s = row + x
                q = np.float32(q64)
                if q > sq[s]:
                    if mode == COUNT_LAYERS:
                        lstart[s + 1] += 1
                        total += 1
                    else:
                        k = lstart[s] + lfill[s]
                        lfill[s] += 1
                        lq[k] = q
                        lid[k] = tid
                        if perspective_correct:
                            inv_q = np.float32(1.0) / q
                            lb1[k] = np.float32(u64) * inv_q
                            lb2[k] = np.float32(v64) * inv_q
                        else:
                            lb1[k] = np.float32(u64)
                            lb2[k] = np.float32(v64)
                q64 += pq_x
                u64 += p1_x
                v64 += p2_x
    return total


@kernel
def _raster_image(worker, workers, setup, mode, samples, layers, totals):
    """Bands worker, worker + workers, ... of a whole-image buffer."""
    for band in range(worker, setup.band_start.shape[0] - 1, workers):
        totals[band] = raster_band(np.int64(band), np.int64(0), setup, np.int64(mode),
                                   samples, layers)


@kernel
def _count_bands(worker, workers, setup, first_band, last_band, samples, layers):
    """COUNT_ONLY over bands first_band..last_band into `samples.fragments`, whose row 0 is
    the first band's first row."""
    row0 = first_band * setup.band_rows
    for band in range(first_band + worker, last_band + 1, workers):
        raster_band(band, row0, setup, np.int64(COUNT_ONLY), samples, layers)


# --------------------------------------------------------------------------------------------
# The stages together

def prepare(positions_world, faces, clip_from_world, width_samples, height_samples, *,
            samples_per_axis=1, cull_backfaces=True, perspective_correct=True,
            depth_from_z=False, vertices=None, select=None):
    """Project, set up, clip and bin a mesh for the raster pass. Returns (setup, reached):
    `reached` counts the triangles that reached rasterization (not culled, not of zero area
    once snapped, whether or not any sample centre falls inside them). `vertices` may pass
    the vertices already projected (by `project`, the same way); `select` (F,) bool keeps only
    some faces, the others counted nowhere (their ids stay those of the whole list)."""
    if vertices is None:
        vertices = project(clip_from_world, positions_world, width_samples, height_samples,
                           depth_from_z)
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    select = np.zeros(0, np.bool_) if select is None else np.ascontiguousarray(select, np.bool_)
    status = np.empty(len(faces), np.uint8)
    rows = np.empty((len(faces), 2), np.int32)
    if len(faces):
        run_workers(_setup_faces, faces, vertices.x, vertices.y, vertices.code, select,
                    width_samples, height_samples, cull_backfaces, status, rows,
                    items=len(faces))
    to_clip = np.flatnonzero(status == CLIP).astype(np.int32)
    corners, bary, source = clip.clip_faces(positions_world, faces, to_clip, clip_from_world,
                                            width_samples, height_samples)
    pieces, piece_status, piece_rows = _pieces(corners, bary, source, width_samples,
                                               height_samples, perspective_correct,
                                               depth_from_z, cull_backfaces)
    return _finish(faces, vertices, status, rows, pieces, piece_status, piece_rows,
                   width_samples, height_samples, samples_per_axis, perspective_correct)


def _finish(faces, vertices, status, rows, pieces, piece_status, piece_rows, width_samples,
            height_samples, samples_per_axis, perspective_correct):
    band_rows = BAND_PIXEL_ROWS * samples_per_axis
    n_bands = -(-height_samples // band_rows)
    band_start, band_tris = bin_triangles(
        [(status, rows, 0), (piece_status, piece_rows, len(faces))], band_rows, n_bands)
    reached = 0
    for s in (status, piece_status):
        counts = np.bincount(s, minlength=4)
        reached += int(counts[DRAW] + counts[NO_SAMPLES])
    setup = Setup(faces, vertices, pieces, perspective_correct, band_rows, band_start,
                  band_tris, width_samples, height_samples)
    return setup, reached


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

    @property
    def samples(self):
        return Samples(self.depth_q, self.sample_id, self.b1, self.b2, self.fragments)


def draw(setup, mode, samples, layers=None):
    """Run the raster pass over every band of a whole-image buffer; returns the per-band
    totals (COUNT_LAYERS: the fragments counted)."""
    totals = np.zeros(len(setup.band_start) - 1, np.int64)
    if len(setup.band_tris):
        run_workers(_raster_image, setup, mode, samples, layers or no_layers(), totals)
    return totals


def rasterize(corners_clip, corners_bary, source, width_samples, height_samples, *,
              samples_per_axis=1, cull_backfaces=True, perspective_correct=True,
              count_fragments=False, depth_from_z=False):
    """Rasterize explicit clip-space triangles (already clipped: corners (M, 3, 4), their
    barycentrics (M, 3, 2) in the source triangles, source (M,)) into a new SampleBuffer;
    returns (buffer, triangles that reached rasterization).

    `sample_id` holds 2 * source triangle + (1 if seen from the back), or EMPTY.
    """
    pieces, status, rows = _pieces(corners_clip, corners_bary, source, width_samples,
                                   height_samples, perspective_correct, depth_from_z,
                                   cull_backfaces)
    no_faces = np.zeros((0, 3), np.int32)
    no_vertices = Projected(np.zeros(0, np.int64), np.zeros(0, np.int64),
                            np.zeros(0, np.float64), np.zeros(0, np.uint8))
    empty = np.zeros(0, np.uint8)
    setup, reached = _finish(no_faces, no_vertices, empty, np.zeros((0, 2), np.int32), pieces,
                             status, rows, width_samples, height_samples, samples_per_axis,
                             perspective_correct)
    buf = SampleBuffer(width_samples, height_samples, count_fragments)
    draw(setup, OPAQUE, buf.samples)
    return buf, reached


def render_depth(positions_world, faces, clip_from_world, resolution, orthographic):
    """The nearest depth key per texel of a resolution^2 map seen through `clip_from_world`
    (both faces of every triangle; 0 where nothing is): 1/w, or 1 - z/w when orthographic."""
    setup, _ = prepare(positions_world, faces, clip_from_world, resolution, resolution,
                       cull_backfaces=False, perspective_correct=False,
                       depth_from_z=orthographic)
    q = np.zeros(resolution * resolution, np.float32)
    none = np.zeros(1, np.int32)
    unused = np.zeros(1, np.float32)
    draw(setup, DEPTH_ONLY, Samples(q, none, unused, unused, none))
    return q


def count_fragments(positions_world, faces, clip_from_world, width, height, *,
                    cull_backfaces=True, rows=None, vertices=None):
    """How many triangle fragments cover each pixel centre, before any depth test: (height *
    width,) int32, or with `rows=(y0, y1)` only those rows ((y1 - y0) * width,), the same
    counts. `vertices` may pass the vertices already projected at width x height."""
    setup, _ = prepare(positions_world, faces, clip_from_world, width, height,
                       cull_backfaces=cull_backfaces, vertices=vertices)
    if rows is None:
        fragments = np.zeros(width * height, np.int32)
        unused = np.zeros(1, np.float32)
        draw(setup, COUNT_ONLY, Samples(unused, np.zeros(1, np.int32), unused, unused,
                                        fragments))
        return fragments
    # Only the bands that hold the rows, counted into a buffer of those bands' rows.
    y0, y1 = int(rows[0]), int(rows[1])
    first_band, last_band = y0 // setup.band_rows, (y1 - 1) // setup.band_rows
    row0 = first_band * setup.band_rows
    held = min((last_band + 1) * setup.band_rows, height) - row0
    fragments = np.zeros(held * width, np.int32)
    if len(setup.band_tris):
        unused = np.zeros(1, np.float32)
        run_workers(_count_bands, setup, first_band, last_band,
                    Samples(unused, np.zeros(1, np.int32), unused, unused, fragments),
                    no_layers())
    return fragments[(y0 - row0) * width:(y1 - row0) * width]
