"""The OpenGL harness of the whole-process rows: a bench scene to a written PNG through Mesa's
llvmpipe, end to end in a fresh process, as a user with moderngl would write it.

    python bench/gl_harness.py SCENE.toml -o out.png [--attribute png:filter=8 ...] [--stages]

It reads the bench scene (bench/common.py's SCENE: the seed's shiny sphere, one point light)
with tomllib, builds the same icosphere (`renderer.primitives`, from the same disk cache
`shadeline render` reads; the normals of a unit sphere are its positions), opens a headless
EGL context, uploads the mesh, draws it with the Phong GLSL of the per-frame rows (the same
formula, matrices and culling) into an 8-bit RGBA framebuffer with the sRGB encoding done in
the fragment shader (clamped, rounded to the nearest level as GL stores it), reads it back,
and writes it with OpenImageIO (straight alpha, the PNG attributes given: the bench passes
the ones `renderer.write_image` ships, so both sides pay for the same PNG encoder). With
--stages it prints the seconds of each step, from its first line, as JSON on stdout.
"""
import time

STARTED = time.perf_counter()

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
import tomllib  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(1, os.path.dirname(HERE))


def _attribute(text):
    key, _, value = text.partition("=")
    try:
        return key, int(value)
    except ValueError:
        return key, value


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--attribute", action="append", type=_attribute, default=[],
                    help="an OpenImageIO output attribute, KEY=VALUE (repeatable)")
    ap.add_argument("--stages", action="store_true", help="print each step's seconds (JSON)")
    args = ap.parse_args()
    marks = {}

    def mark(name):
        marks[name] = time.perf_counter() - STARTED

    # Import what the harness uses
    import moderngl
    import numpy as np
    import OpenImageIO as oiio
    from common import ENCODE_SRGB, VERTEX_SHADER, fragment_shader, gl_uniforms
    from renderer.primitives import primitive
    mark("import")

    # Read the scene
    with open(args.scene, "rb") as f:
        scene = tomllib.load(f)
    render, cam, amb = scene["render"], scene["camera"], scene["ambient"]
    mat = scene["materials"][scene["objects"][0]["material"]]
    light, obj = scene["lights"][0], scene["objects"][0]
    width, height = render["width"], render["height"]
    cull = render.get("cull_backfaces", True)

    # Build the sphere: unit icosphere, its normals are its positions
    positions, faces = primitive("icosphere", {"subdivisions": obj["subdivisions"]})
    positions = positions.astype("f4")
    normals = positions / np.linalg.norm(positions, axis=1, keepdims=True)
    mark("mesh")

    # Context, program, buffers, framebuffer
    ctx = moderngl.create_standalone_context(backend="egl")
    prog = ctx.program(vertex_shader=VERTEX_SHADER, fragment_shader=fragment_shader(ENCODE_SRGB))
    vbo = ctx.buffer(np.ascontiguousarray(positions).tobytes())
    nbo = ctx.buffer(np.ascontiguousarray(normals, dtype="f4").tobytes())
    ibo = ctx.buffer(np.ascontiguousarray(faces, dtype="i4").tobytes())
    vao = ctx.vertex_array(prog, [(vbo, "3f", "in_position"), (nbo, "3f", "in_normal")],
                           index_buffer=ibo, index_element_size=4)
    fbo = ctx.framebuffer(color_attachments=[ctx.renderbuffer((width, height), 4)],
                          depth_attachment=ctx.depth_renderbuffer((width, height)))
    radiance = [light.get("intensity", 1.0) * c for c in light.get("color", [1.0, 1.0, 1.0])]
    gl_uniforms(prog,
                camera=dict(position=cam["position"], look_at=cam.get("look_at", [0, 0, 0]),
                            up=cam.get("up", [0, 1, 0]), fov=cam.get("fov", 60.0),
                            near=cam.get("near", 0.1), far=cam.get("far", 1000.0)),
                obj=dict(translate=obj.get("translate", [0, 0, 0]),
                         rotate=obj.get("rotate", [0, 0, 0]), scale=obj.get("scale", [1, 1, 1])),
                material=mat | dict(specular_color=mat.get("specular_color", [1, 1, 1]),
                                    ambient=mat.get("ambient", 1.0)),
                light=dict(position=light["position"], radiance=radiance,
                           attenuation=light.get("attenuation", [1, 0, 0])),
                ambient=[amb.get("intensity", 0.0) * c for c in amb.get("color", [1, 1, 1])],
                width=width, height=height, two_sided=not cull)
    mark("setup")

    # Draw and read back
    fbo.use()
    fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
    ctx.enable(moderngl.DEPTH_TEST)
    if cull:
        ctx.enable(moderngl.CULL_FACE)
        ctx.front_face, ctx.cull_face = "ccw", "back"
    vao.render(moderngl.TRIANGLES)
    ctx.finish()
    pixels = np.frombuffer(fbo.read(components=4), dtype=np.uint8).reshape(height, width, 4)
    pixels = np.ascontiguousarray(pixels[::-1])           # GL's row 0 is the bottom
    mark("draw")

    # Write the PNG
    out = oiio.ImageOutput.create(args.output)
    spec = oiio.ImageSpec(width, height, 4, oiio.UINT8)
    spec.attribute("oiio:UnassociatedAlpha", 1)
    for key, value in args.attribute:
        spec.attribute(key, value)
    if not (out and out.open(args.output, spec) and out.write_image(pixels) and out.close()):
        sys.exit(f"error: {args.output}: {oiio.geterror()}")
    mark("write")
    if args.stages:
        print(json.dumps(dict(marks, triangles=int(len(faces)))))


if __name__ == "__main__":
    main()
