"""`make bench`: per-frame time at 1920x1080 against mesh size, shading, culling and threads,
and the whole-process time of `shadeline render` cold and warm.

A frame is `pipeline.render` with the object meshes already built (packing, transforms,
clipping, rasterization, shading and resolve; not mesh loading or normal averaging, which a
scene pays once). Each figure is the median of --repeat warm runs, with the min-max spread.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

SCENE = """
[render]
width = {width}
height = {height}
shading = "{shading}"
cull_backfaces = {cull}
[camera]
position = [0.0, 0.0, 3.2]
fov = 45.0
[ambient]
intensity = 0.1
[materials.m]
color = [0.9, 0.3, 0.2]
diffuse = 0.7
specular = 0.5
shininess = 40.0
[[lights]]
type = "point"
position = [3.0, 3.0, 4.0]
[[objects]]
primitive = "icosphere"
subdivisions = {subdivisions}
material = "m"
"""


def frame_times(scene, meshes, repeat):
    from renderer import pipeline
    pipeline.render(scene, meshes=meshes)          # warm: compile or load from the cache
    times, stages = [], []
    for _ in range(repeat):
        t = time.perf_counter()
        result = pipeline.render(scene, meshes=meshes)
        times.append(time.perf_counter() - t)
        stages.append(result.stats["seconds"])
    return times, stages, result.stats


def fmt(times):
    med = statistics.median(times)
    return f"{med * 1e3:8.1f} ms  [{min(times) * 1e3:6.1f} – {max(times) * 1e3:6.1f}]"


def process_times(repeat):
    """Whole `shadeline render` of the default scene: cold (empty kernel cache), then warm."""
    exe = [sys.executable, "-m", "cli", "render", os.path.join(ROOT, "scenes", "default.toml"),
           "-q"]
    out = []
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as work:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for i in range(1 + repeat):
            t = time.perf_counter()
            subprocess.run(exe + ["-o", os.path.join(work, "d.png")], check=True, env=env,
                           cwd=ROOT)
            out.append(time.perf_counter() - t)
    return out[0], out[1:]


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--subdivisions", type=int, nargs="*", default=[3, 6, 8])
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--json", help="also write the rows to this file")
    args = ap.parse_args()

    from renderer import jit, pipeline
    from renderer.scene_file import parse_scene

    rows = []
    print(f"per-frame time at {args.width}x{args.height}, median of {args.repeat} "
          "[min – max]")
    print(f"{'triangles':>10} {'shading':>8} {'cull':>5} {'threads':>7}   frame"
          f"{'':>24} raster    shade")
    for sub in args.subdivisions:
        for shading in ("gouraud", "phong"):
            for cull in ("true", "false"):
                scene = parse_scene(SCENE.format(width=args.width, height=args.height,
                                                 shading=shading, cull=cull,
                                                 subdivisions=sub))
                meshes = pipeline.load_meshes(scene)
                for threads in (1, 2):
                    jit.set_threads(threads)
                    times, stages, stats = frame_times(scene, meshes, args.repeat)
                    raster = statistics.median(s["raster"] for s in stages)
                    shade = statistics.median(s["shade"] for s in stages)
                    tris = len(meshes[0][1])
                    print(f"{tris:>10} {shading:>8} {cull:>5} {threads:>7}   {fmt(times)}"
                          f" {raster * 1e3:6.1f} {shade * 1e3:8.1f}", flush=True)
                    rows.append(dict(triangles=tris, shading=shading, cull=cull == "true",
                                     threads=threads, median_s=statistics.median(times),
                                     min_s=min(times), max_s=max(times),
                                     raster_s=raster, shade_s=shade))
    cold, warm = process_times(max(3, args.repeat // 2))
    print(f"\nwhole process, `shadeline render scenes/default.toml`: cold cache {cold:.2f} s, "
          f"warm median {statistics.median(warm):.2f} s [{min(warm):.2f} – {max(warm):.2f}]")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(frames=rows, process=dict(cold_s=cold, warm_s=warm)), f, indent=2)


if __name__ == "__main__":
    main()
