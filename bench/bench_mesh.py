"""Building render meshes: where the time of `mesh.object_mesh` goes, step by step.

For icospheres of subdivisions 6, 7 and 8 (81,920 to 1,310,720 triangles), CPU seconds
(time.process_time: this machine is shared, and the kernels are serial) of:
- primitive: `primitives.primitive("icosphere", ...)` from its disk cache;
- the steps of smooth normals (`mesh._smooth`): merge (equal positions merged, corners
  counted per vertex), face normals, clusters (corners joined across smooth edges), vertices
  (the normals summed and normalized, the positions gathered);
- smooth and faceted: `mesh.vertex_normals` whole; object_mesh: the primitive, its smooth
  normals and the float32 cast, as a render builds an object.
Each is the median of --repeat warm runs with its min-max. `--naive` adds the same steps
of tests/reference/naive_normals.py, the vectorized numpy the kernels replaced (bit-identical output),
and `--cold` the one-off costs: compiling the mesh kernels into an empty Numba cache, and
making an icosphere on a cache miss (trimesh imported, the mesh built and written).

    python bench/bench_mesh.py                   # ~10 s
    python bench/bench_mesh.py --naive --cold    # ~1 minute
"""
import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

from renderer import mesh, primitives  # noqa: E402
from renderer.scene import SceneObject  # noqa: E402


def cpu_seconds(step, repeat):
    """(median, min, max) CPU seconds of `step()` over `repeat` runs, and its last result."""
    times = []
    for _ in range(repeat):
        start = time.process_time()
        result = step()
        times.append(time.process_time() - start)
    return (statistics.median(times), min(times), max(times)), result


def smooth_steps(positions, faces):
    """The steps of mesh._smooth, in order: (name, function of the previous results)."""
    positions = np.asarray(positions, dtype=np.float64)
    return [
        ("merge", lambda r: mesh._merged_corners(positions, faces)),
        ("face normals", lambda r: (r["merge"], *mesh._merged_face_normals(r["merge"]))),
        ("clusters", lambda r: (*r["face normals"], *mesh._corner_clusters(*r["face normals"], 60.0))),
        ("vertices", lambda r: mesh._cluster_vertices(*r["clusters"])),
    ]


def naive_steps(positions, faces):
    """The steps of tests/reference/naive_normals.py's _smooth, the numpy the kernels replaced."""
    from tests.reference import naive_normals as naive
    positions = np.asarray(positions, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)

    def merge(r):
        unique, merged = naive.merge_positions(positions)
        return unique, merged[faces]

    def pairs(r):
        unique, merged_faces = r["merge"]
        normals, valid = r["face normals"]
        return naive._smooth_corner_pairs(merged_faces, normals, valid, 60.0)

    def vertices(r):
        unique, merged_faces = r["merge"]
        normals, valid = r["face normals"]
        root_of_corner = r["union-find"]
        is_root = root_of_corner == np.arange(len(root_of_corner))
        corner_index = np.flatnonzero(is_root)
        output_of_corner = (np.cumsum(is_root) - 1)[root_of_corner]
        corner_normals = np.repeat(normals, 3, axis=0)
        sums = np.stack([np.bincount(output_of_corner, corner_normals[:, k], len(corner_index))
                         for k in range(3)], axis=1)
        output_vertex = merged_faces.ravel()[corner_index]
        out_normals = naive._normalized_or_first_face(sums, output_vertex, merged_faces, normals, valid)
        return unique[output_vertex], output_of_corner.reshape(-1, 3).astype(np.int32), out_normals

    return [
        ("merge", merge),
        ("face normals", lambda r: naive.face_normals(r["merge"][0], r["merge"][1])),
        ("pairs", pairs),
        ("union-find", lambda r: naive._connected_components(3 * len(faces), *r["pairs"])),
        ("vertices", vertices),
    ]


def run_steps(steps, repeat):
    """Time each step on its predecessors' results; returns {name: (median, min, max)}."""
    results, times = {}, {}
    for name, step in steps:
        times[name], results[name] = cpu_seconds(lambda: step(results), repeat)
    return times, results[steps[-1][0]]


def row(label, spread):
    median, low, high = spread
    print(f"  {label:<24} {1000 * median:9.1f} ms   [{1000 * low:.1f}-{1000 * high:.1f}]")


COLD = """
import sys, time
sys.path.insert(0, {root!r})
import numpy as np
import numba
start = time.process_time()
numba.njit(lambda a: a[0] + 1)(np.zeros(1))  # numba's own start, which every kernel shares
warm_up = time.process_time() - start
from renderer import mesh, primitives
positions, faces = primitives.primitive("cube")
start = time.process_time()
mesh.vertex_normals(positions, faces, "smooth", 60.0)
smooth = time.process_time() - start
start = time.process_time()
mesh.vertex_normals(positions, faces, "faceted", 60.0)
faceted = time.process_time() - start
start = time.process_time()
primitives.primitive("icosphere", {{"subdivisions": {subdivisions}}})
miss = time.process_time() - start
print(warm_up, smooth, faceted, miss)
"""


def cold_costs(subdivisions, repeat):
    """CPU seconds, median of `repeat` fresh processes with empty Numba and mesh caches."""
    runs = []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as folder:
            env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(folder, "numba"),
                       SHADELINE_CACHE_DIR=os.path.join(folder, "cache"))
            out = subprocess.run([sys.executable, "-c", COLD.format(root=ROOT, subdivisions=subdivisions)],
                                 env=env, capture_output=True, text=True, check=True).stdout
            runs.append([float(x) for x in out.split()])
    columns = list(zip(*runs))
    return [(statistics.median(c), min(c), max(c)) for c in columns]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--subdivisions", type=int, nargs="+", default=[6, 7, 8])
    ap.add_argument("--repeat", type=int, default=7, help="warm runs per step")
    ap.add_argument("--naive", action="store_true", help="also time tests/reference/naive_normals.py (slow)")
    ap.add_argument("--cold", action="store_true", help="also time compiling and an icosphere cache miss")
    args = ap.parse_args()

    # Compile (or load) the kernels and fill the icosphere cache before timing anything
    mesh.vertex_normals(*primitives.primitive("cube"), "smooth", 60.0)
    mesh.vertex_normals(*primitives.primitive("cube"), "faceted", 60.0)
    print(f"CPU time (process_time), median of {args.repeat} [min-max]; load average "
          f"{os.getloadavg()[0]:.2f}")
    for subdivisions in args.subdivisions:
        params = {"subdivisions": subdivisions, "radius": 1.0}
        primitives.primitive("icosphere", params)
        spread, (positions, faces) = cpu_seconds(lambda: primitives.primitive("icosphere", params), args.repeat)
        print(f"\nicosphere, subdivisions {subdivisions}: {len(faces):,} triangles, {len(positions):,} vertices")
        row("primitive (disk cache)", spread)
        times, steps_result = run_steps(smooth_steps(positions, faces), args.repeat)
        for name, spread in times.items():
            row(f"smooth: {name}", spread)
        spread, result = cpu_seconds(lambda: mesh.vertex_normals(positions, faces, "smooth", 60.0), args.repeat)
        assert all(np.array_equal(a, b) for a, b in zip(result, steps_result))
        row("smooth, whole", spread)
        faceted = cpu_seconds(lambda: mesh.vertex_normals(positions, faces, "faceted", 60.0), args.repeat)[0]
        row("faceted, whole", faceted)
        obj = SceneObject(index=0, name="ball", key_path="objects[0]", primitive="icosphere", params=params)
        # (Made every time: the disk cache of render meshes off, as on a mesh's first render)
        cache_bytes, mesh.MESH_CACHE_BYTES = mesh.MESH_CACHE_BYTES, 0
        row("object_mesh (smooth)", cpu_seconds(lambda: mesh.object_mesh(obj), args.repeat)[0])
        mesh.MESH_CACHE_BYTES = cache_bytes
        if args.naive:
            repeat = max(1, args.repeat // 2) if subdivisions >= 8 else args.repeat
            times, naive_result = run_steps(naive_steps(positions, faces), repeat)
            for name, spread in times.items():
                row(f"naive: {name}", spread)
            assert all(a.tobytes() == b.tobytes() for a, b in zip(result, naive_result))
            row("naive smooth, whole", sum_spreads(times.values()))
    if args.cold:
        warm_up, smooth, faceted, miss = cold_costs(args.subdivisions[-1], 3)
        print("\ncold, median of 3 fresh processes [min-max]")
        row("numba's own start", warm_up)
        row("compile: smooth kernels", smooth)
        row("compile: faceted (more)", faceted)
        row(f"icosphere {args.subdivisions[-1]} cache miss", miss)


def sum_spreads(spreads):
    """The sum of the steps' medians, mins and maxes."""
    return tuple(sum(column) for column in zip(*spreads))


if __name__ == "__main__":
    main()
