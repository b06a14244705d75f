"""Regenerate disc.obj, the brushed-metal disc's model: a flat disc in XZ facing +Y whose
texture coordinates are polar (u the angle around the centre, v the radius), so that
`tangent = "uv"` runs around the centre, along circular brushing grooves.

    python scenes/meshes/make_disc.py
"""
import os

import numpy as np

SEGMENTS, RINGS, RADIUS, HOLE = 128, 4, 1.0, 0.06


def main():
    # Vertices ring by ring from the inner edge out; each ring repeats its first vertex at
    # u = 1, so that u grows around the disc without wrapping inside a face.
    angles = np.linspace(0.0, 2.0 * np.pi, SEGMENTS + 1)
    radii = np.linspace(HOLE, RADIUS, RINGS + 1)
    a, r = np.meshgrid(angles, radii, indexing="ij")
    # Counter-clockwise seen from +Y: x = r cos a, z = -r sin a.
    positions = np.stack([r * np.cos(a), np.zeros_like(r), -r * np.sin(a)], -1).reshape(-1, 3)
    uv = np.stack([a / (2.0 * np.pi), (r - HOLE) / (RADIUS - HOLE)], -1).reshape(-1, 2)
    i, j = np.meshgrid(np.arange(SEGMENTS), np.arange(RINGS), indexing="ij")
    v00 = i * (RINGS + 1) + j
    v10, v01, v11 = v00 + RINGS + 1, v00 + 1, v00 + RINGS + 2
    faces = np.concatenate([np.stack([v00, v11, v10], -1), np.stack([v00, v01, v11], -1)])
    lines = ["# a flat disc with polar texture coordinates (make_disc.py)"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in positions]
    lines += [f"vt {u:.6f} {v:.6f}" for u, v in uv]
    lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}"
              for a, b, c in faces.reshape(-1, 3)]
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "disc.obj")
    with open(out, "w") as f:
        f.write("\n".join(lines) + "\n")
    print(out, len(faces.reshape(-1, 3)), "triangles")


if __name__ == "__main__":
    main()
