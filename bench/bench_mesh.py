"""Mesh bench (part of `make bench`): how long smooth vertex normals take on large meshes.

`renderer.mesh.vertex_normals(..., "smooth", 60)` on icospheres of 20,480 to 1,310,720
triangles: the median of --repeat runs each, and the output vertex count (smooth normals of
a sphere merge nothing away and split nothing: as many vertices out as in). This was a
timed unit test (`seconds < 20`: a per-vertex Python loop takes minutes); time is measured
here, never in the test suite.
"""
import argparse
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--subdivisions", type=int, nargs="+", default=[5, 6, 7, 8])
    args = ap.parse_args()

    from renderer.mesh import vertex_normals
    from renderer.primitives import primitive

    print("smooth vertex normals (crease 60°), median of", args.repeat)
    print(f"{'triangles':>10} {'vertices':>9} {'out':>9} {'seconds':>8}")
    for subdivisions in args.subdivisions:
        positions, faces = primitive("icosphere", {"subdivisions": subdivisions})
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            out_positions, _, _ = vertex_normals(positions, faces, "smooth", 60)
            times.append(time.perf_counter() - start)
        if len(out_positions) != len(positions):
            sys.exit(f"error: {len(out_positions)} vertices out of {len(positions)} for a sphere")
        print(f"{len(faces):>10,} {len(positions):>9,} {len(out_positions):>9,} "
              f"{statistics.median(times):>8.2f}")


if __name__ == "__main__":
    main()
