"""Regenerate knot.obj, the mesh scene's model: a tube around a (2, 3) torus knot.

    python scenes/meshes/make_knot.py
"""
import os

import numpy as np
import trimesh

SEGMENTS, SIDES, TUBE = 200, 12, 0.28


def knot(t):
    r = 2.0 + np.cos(3 * t)
    return np.stack([r * np.cos(2 * t), r * np.sin(2 * t), -np.sin(3 * t)], axis=-1)


def main():
    t = np.linspace(0, 2 * np.pi, SEGMENTS, endpoint=False)
    centre = knot(t)
    tangent = knot(t + 1e-4) - knot(t - 1e-4)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.cross(tangent, [0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    binormal = np.cross(tangent, normal)
    a = np.linspace(0, 2 * np.pi, SIDES, endpoint=False)
    ring = (np.cos(a)[None, :, None] * normal[:, None] + np.sin(a)[None, :, None] * binormal[:, None])
    vertices = (centre[:, None] + TUBE * ring).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(SEGMENTS), np.arange(SIDES), indexing="ij")
    v00 = i * SIDES + j
    v10 = ((i + 1) % SEGMENTS) * SIDES + j
    v01 = i * SIDES + (j + 1) % SIDES
    v11 = ((i + 1) % SEGMENTS) * SIDES + (j + 1) % SIDES
    faces = np.concatenate([np.stack([v00, v10, v11], -1), np.stack([v00, v11, v01], -1)]).reshape(-1, 3)
    mesh = trimesh.Trimesh(vertices * 0.45, faces, process=False)
    if mesh.volume < 0:
        mesh.invert()
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "knot.obj")
    mesh.export(out, include_normals=False)
    print(out, len(mesh.faces), "triangles")


if __name__ == "__main__":
    main()
