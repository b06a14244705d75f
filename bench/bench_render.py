"""`make bench`: the benchmark suite. Prints one table and writes bench/results.json.

Rows (each at 1 and at 2 threads; the image is the same for any thread count):
- triangles: an icosphere of subdivisions 3..8 (1,280 to 1.3 million triangles) at 1920x1080;
- resolution: one icosphere (subdivisions 5, 20,480 triangles) from 640x480 (0.3 MP) to
  7680x4320 (33 MP);
- shading: flat, Gouraud and Phong, back faces culled or lit two-sided, at 1920x1080.
Every row is Phong-lit by one point light over ambient (the seed's shiny sphere) unless it
says otherwise, one sample per pixel.

Columns: per-stage times (load = building the object meshes and packing them; geometry,
raster, shade = the stages of `pipeline.render`; write = the PNG written by
`renderer.write_image`); the frame (`pipeline.render` with the meshes already built: what is
paid again for every image of a scene), the median of warm runs with its min-max spread;
throughput in triangles per second (triangles submitted / frame) and shaded pixels per
second (pixels_shaded / frame).

OpenGL: where moderngl and Mesa's software OpenGL (llvmpipe, through a headless EGL context)
are installed, each row is also drawn by a GLSL program with the same formula (Phong shading
per fragment, a point light with attenuation, ambient, Lambert, (R.V)^n gated by N.L > 0),
the same matrices (renderer.transform), the same culling and the same framebuffer size
(float32 RGBA), read back after glFinish (the Phong rows; flat and Gouraud have no GL twin);
GL ms is its median frame in the same run (in a
subprocess with LP_NUM_THREADS set to the row's thread count), ratio = shadeline / GL, and
GL rmse the difference between the two images. Without them the column says so.

Whole process: `shadeline render scenes/default.toml` cold (empty kernel and mesh caches)
and warm.

    python bench/bench_render.py            # the suite (under ~10 minutes on 2 cores)
    python bench/bench_render.py --quick    # a smaller one (about a minute)
"""
import argparse
import json
import os
import platform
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
attenuation = [1.0, 0.0, 0.01]
[[objects]]
primitive = "icosphere"
subdivisions = {subdivisions}
material = "m"
"""

RESOLUTIONS = [(640, 480), (1280, 720), (1920, 1080), (3840, 2160), (7680, 4320)]


def cases(quick):
    """(section, name, scene parameters) of every row."""
    out = []
    subs = (3, 5, 7) if quick else (3, 4, 5, 6, 7, 8)
    size = (960, 540) if quick else (1920, 1080)
    for sub in subs:
        out.append(("triangles", f"subdiv {sub}", dict(width=size[0], height=size[1],
                                                         shading="phong", cull="true",
                                                         subdivisions=sub)))
    for w, h in (RESOLUTIONS[:3] if quick else RESOLUTIONS):
        out.append(("resolution", f"{w}x{h}", dict(width=w, height=h, shading="phong",
                                                   cull="true", subdivisions=5)))
    for shading in ("flat", "gouraud", "phong"):
        for cull in ("true", "false"):
            if quick and cull == "false":
                continue
            out.append(("shading", f"{shading} {'culled' if cull == 'true' else 'two-sided'}",
                        dict(width=size[0], height=size[1], shading=shading, cull=cull,
                             subdivisions=6)))
    return out


def scene_of(params):
    from renderer.scene_file import parse_scene
    return parse_scene(SCENE.format(**params))


def repeats_for(first_seconds, repeat, budget):
    """As many warm runs as fit in `budget` seconds, at least 3 and at most `repeat`."""
    return max(3, min(repeat, int(budget / max(first_seconds, 1e-3))))


# -------------------------------------------------------------------------------------------
# shadeline

def measure(params, threads, repeat, budget, meshes_cache, write_dir, write_seconds=None):
    from renderer import jit, pipeline
    from renderer.output import write_image
    jit.set_threads(threads)
    scene = scene_of(params)
    key = params["subdivisions"]
    # Load: build the meshes (warm: the icosphere comes from the disk cache) and pack.
    t = time.perf_counter()
    result = pipeline.render(scene)               # warm-up: compile or load the kernels
    first = time.perf_counter() - t
    load = result.stats["seconds"]["load"]
    if key not in meshes_cache:
        meshes_cache.clear()                      # keep one mesh in memory at a time
        meshes_cache[key] = pipeline.load_meshes(scene)
    meshes = meshes_cache[key]
    times, stages = [], []
    for _ in range(repeats_for(first, repeat, budget)):
        t = time.perf_counter()
        result = pipeline.render(scene, meshes=meshes)
        times.append(time.perf_counter() - t)
        stages.append(result.stats["seconds"])
    if write_seconds is None:       # the PNG does not depend on the render's threads
        t = time.perf_counter()
        write_image(os.path.join(write_dir, "frame.png"), result.rgba)
        write_seconds = time.perf_counter() - t
    write = write_seconds
    frame = statistics.median(times)
    tris = int(len(meshes[0][1]))
    row = dict(threads=threads, triangles=tris, drawn=result.stats["triangles"],
               width=params["width"], height=params["height"],
               pixels_shaded=result.stats["pixels_shaded"],
               load_s=load,
               geometry_s=statistics.median(s["geometry"] for s in stages),
               raster_s=statistics.median(s["raster"] for s in stages),
               shade_s=statistics.median(s["shade"] for s in stages),
               write_s=write, frame_s=frame, frame_min_s=min(times), frame_max_s=max(times),
               runs=len(times), first_run_s=first,
               triangles_per_s=tris / frame, pixels_per_s=result.stats["pixels_shaded"] / frame)
    return row, result.rgba


# -------------------------------------------------------------------------------------------
# OpenGL (moderngl on Mesa's llvmpipe), in a worker process

VERTEX_SHADER = """
#version 330
uniform mat4 clip_from_object;
uniform mat4 world_from_object;
uniform mat3 normal_from_object;
in vec3 in_position;
in vec3 in_normal;
out vec3 v_world;
out vec3 v_normal;
void main() {
    v_world = (world_from_object * vec4(in_position, 1.0)).xyz;
    v_normal = normal_from_object * in_normal;
    gl_Position = clip_from_object * vec4(in_position, 1.0);
}
"""

# The contract's formula for one point light: ambient + A Il (k_d c max(N.L, 0)
# + [N.L > 0] k_s s max(R.V, 0)^n), Phong shading (the normal renormalized per fragment).
FRAGMENT_SHADER = """
#version 330
uniform vec3 eye;
uniform vec3 light_position;
uniform vec3 light_radiance;
uniform vec3 attenuation;
uniform vec3 ambient;
uniform vec3 color;
uniform vec3 specular_color;
uniform float ka;
uniform float kd;
uniform float ks;
uniform float shininess;
uniform bool two_sided;
in vec3 v_world;
in vec3 v_normal;
out vec4 frag;
void main() {
    vec3 n = normalize(v_normal);
    if (two_sided && !gl_FrontFacing) n = -n;
    vec3 to_light = light_position - v_world;
    float d = length(to_light);
    vec3 l = to_light / d;
    vec3 v = normalize(eye - v_world);
    float a = 1.0 / max(attenuation.x + attenuation.y * d + attenuation.z * d * d, 1e-30);
    vec3 c = ka * ambient * color;
    float ndl = dot(n, l);
    if (ndl > 0.0) {
        vec3 r = 2.0 * ndl * n - l;
        float spec = ks * pow(max(dot(r, v), 0.0), shininess);
        c += a * light_radiance * (kd * color * ndl + spec * specular_color);
    }
    frag = vec4(c, 1.0);
}
"""


def gl_available():
    """None when moderngl can open a headless EGL context, else the reason it cannot."""
    try:
        import moderngl
    except ImportError:
        return "moderngl is not installed (pip install moderngl)"
    try:
        ctx = moderngl.create_standalone_context(backend="egl")
        info = ctx.info
        ctx.release()
    except Exception as e:      # no libEGL, no Mesa driver, no device
        return f"no headless EGL context ({type(e).__name__}: {e}); on Debian install " \
               "libegl1 libegl-mesa0 libgl1-mesa-dri"
    return None if info else "no GL info"


def gl_worker(job_path):
    """Draw every job's scene with OpenGL; print one JSON object per job on stdout."""
    import moderngl
    import numpy as np
    from renderer import pipeline, transform
    with open(job_path) as f:
        jobs = json.load(f)
    ctx = moderngl.create_standalone_context(backend="egl")
    info = {k: ctx.info.get(k) for k in ("GL_RENDERER", "GL_VERSION")}
    prog = ctx.program(vertex_shader=VERTEX_SHADER, fragment_shader=FRAGMENT_SHADER)
    loaded = {}
    for job in jobs:
        scene = scene_of(job["params"])
        key = job["params"]["subdivisions"]
        if key not in loaded:
            for old in loaded.values():
                for buf in old[:3]:
                    buf.release()
            loaded.clear()
            positions, faces, normals = pipeline.load_meshes(scene)[0]
            vbo = ctx.buffer(np.ascontiguousarray(positions, dtype="f4").tobytes())
            nbo = ctx.buffer(np.ascontiguousarray(normals, dtype="f4").tobytes())
            ibo = ctx.buffer(np.ascontiguousarray(faces, dtype="i4").tobytes())
            vao = ctx.vertex_array(prog, [(vbo, "3f", "in_position"), (nbo, "3f", "in_normal")],
                                   index_buffer=ibo, index_element_size=4)
            loaded[key] = (vbo, nbo, ibo, vao)
        vao = loaded[key][3]
        obj, cam, r = scene.objects[0], scene.camera, scene.render
        world = transform.world_from_object(obj.translate, obj.rotate_degrees, obj.scale)
        clip = (transform.clip_from_camera(cam.fov_y_degrees, r.width / r.height, cam.near,
                                           cam.far)
                @ transform.camera_from_world(cam.position, cam.look_at, cam.up) @ world)
        mat, light = scene.materials[obj.material], scene.lights[0]
        # GLSL matrices are column-major: hand over the transposes' bytes.
        prog["clip_from_object"].write(clip.T.astype("f4").tobytes())
        prog["world_from_object"].write(world.T.astype("f4").tobytes())
        prog["normal_from_object"].write(
            transform.normal_from_object(world).T.astype("f4").tobytes())
        for name, value in (("eye", cam.position), ("light_position", light.position),
                            ("light_radiance", light.radiance),
                            ("attenuation", light.attenuation),
                            ("ambient", [scene.ambient.intensity * c for c in
                                         scene.ambient.color]),
                            ("color", mat.color), ("specular_color", mat.specular_color)):
            prog[name].value = tuple(float(x) for x in value)
        for name, value in (("ka", mat.ambient), ("kd", mat.diffuse), ("ks", mat.specular),
                            ("shininess", mat.shininess)):
            prog[name].value = float(value)
        prog["two_sided"].value = not r.cull_backfaces
        size = (r.width, r.height)
        fbo = ctx.framebuffer(color_attachments=[ctx.renderbuffer(size, 4, dtype="f4")],
                              depth_attachment=ctx.depth_renderbuffer(size))
        ctx.enable(moderngl.DEPTH_TEST)
        if r.cull_backfaces:
            ctx.enable(moderngl.CULL_FACE)
        else:
            ctx.disable(moderngl.CULL_FACE)
        ctx.front_face = "ccw"
        ctx.cull_face = "back"

        def frame():
            fbo.use()
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            vao.render(moderngl.TRIANGLES)
            ctx.finish()
            return np.frombuffer(fbo.read(components=4, dtype="f4"), dtype="f4")

        t = time.perf_counter()
        image = frame()                            # warm-up: llvmpipe compiles the shaders
        first = time.perf_counter() - t
        times = []
        for _ in range(repeats_for(first, job["repeat"], job["budget"])):
            t = time.perf_counter()
            image = frame()
            times.append(time.perf_counter() - t)
        image = image.reshape(r.height, r.width, 4)[::-1]      # GL's row 0 is the bottom
        np.save(job["image"], image)
        for att in fbo.color_attachments:
            att.release()
        fbo.depth_attachment.release()
        fbo.release()
        print(json.dumps(dict(id=job["id"], gl_frame_s=statistics.median(times),
                              gl_min_s=min(times), gl_max_s=max(times), gl_runs=len(times),
                              gl_first_s=first, gl=info)), flush=True)


def gl_measure(jobs, threads):
    """Run the GL worker on `jobs` with llvmpipe limited to `threads` threads."""
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(jobs, f)
        path = f.name
    env = dict(os.environ, LP_NUM_THREADS=str(threads))
    try:
        proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--gl-worker", path],
                              env=env, capture_output=True, text=True, cwd=ROOT)
    finally:
        os.unlink(path)
    out = {}
    for line in proc.stdout.splitlines():
        if line.startswith("{"):
            d = json.loads(line)
            out[d["id"]] = d
    if proc.returncode != 0 and not out:
        raise RuntimeError(proc.stderr.strip().splitlines()[-1] if proc.stderr.strip()
                           else f"GL worker exit {proc.returncode}")
    return out


# -------------------------------------------------------------------------------------------
# What a parallel region costs by itself

OVERHEAD_CODE = r"""
import json, statistics, sys, time
import numba, numpy as np
@numba.njit(parallel=True)
def touch(a):
    for i in numba.prange(a.shape[0]):
        a[i] += 1.0
a = np.zeros(64)
out = {"layer": None}
for threads in json.loads(sys.argv[1]):
    numba.set_num_threads(threads)
    touch(a)
    out["layer"] = numba.threading_layer()
    times = []
    for _ in range(200):
        t = time.perf_counter()
        touch(a)
        times.append(time.perf_counter() - t)
    times.sort()
    out[str(threads)] = {"median_s": statistics.median(times), "p90_s": times[180]}
print(json.dumps(out))
"""

#: the environments the empty-region cost is measured in: as the renderer runs, and with
#: the two settings that change how idle worker threads wait
OVERHEAD_ENVIRONMENTS = {"default": {}, "OMP_WAIT_POLICY=passive": {"OMP_WAIT_POLICY": "passive"},
                         "NUMBA_THREADING_LAYER=workqueue": {"NUMBA_THREADING_LAYER": "workqueue"}}


def parallel_overhead(thread_counts):
    """What an empty `prange` region costs at each thread count (each frame runs 6 or 7
    parallel kernels), in a fresh process per environment: as the renderer runs, with
    OMP_WAIT_POLICY=passive and with Numba's workqueue threading layer."""
    out = {}
    for name, extra in OVERHEAD_ENVIRONMENTS.items():
        env = {k: v for k, v in os.environ.items()
               if k not in ("OMP_WAIT_POLICY", "NUMBA_THREADING_LAYER")}
        env.update(extra)
        proc = subprocess.run([sys.executable, "-c", OVERHEAD_CODE, json.dumps(thread_counts)],
                              env=env, capture_output=True, text=True)
        try:
            out[name] = json.loads(proc.stdout.strip().splitlines()[-1])
        except (IndexError, ValueError):
            out[name] = {"error": proc.stderr.strip()[-200:]}
    return out


# -------------------------------------------------------------------------------------------
# The whole process

def process_times(repeat):
    """`shadeline render scenes/default.toml`: cold (empty kernel, variant and mesh caches),
    then warm."""
    exe = [sys.executable, "-m", "cli", "render", os.path.join(ROOT, "scenes", "default.toml"),
           "-q"]
    out = []
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as work:
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(cache, "numba"),
                   SHADELINE_CACHE_DIR=cache, XDG_CACHE_HOME=cache)
        for i in range(1 + repeat):
            t = time.perf_counter()
            subprocess.run(exe + ["-o", os.path.join(work, "d.png")], check=True, env=env,
                           cwd=ROOT)
            out.append(time.perf_counter() - t)
    return out[0], out[1:]


# -------------------------------------------------------------------------------------------
# The table

def ms(x):
    return "-" if x is None else (f"{x * 1e3:.0f}" if x >= 0.1 else f"{x * 1e3:.1f}")


def rate(x):
    return f"{x / 1e6:.1f}" if x else "-"


HEADER = ("section", "case", "thr", "triangles", "pixels", "load", "geom", "raster", "shade",
          "write", "frame ms [min-max]", "Mtri/s", "Mpx/s", "GL ms", "ratio", "GL rmse")


def table_line(row):
    spread = f"{ms(row['frame_s'])} [{ms(row['frame_min_s'])}-{ms(row['frame_max_s'])}]"
    gl = row.get("gl_frame_s")
    return (row["section"], row["case"], str(row["threads"]), f"{row['triangles']:,}",
            f"{row['width'] * row['height'] / 1e6:.1f}M", ms(row["load_s"]),
            ms(row["geometry_s"]), ms(row["raster_s"]), ms(row["shade_s"]), ms(row["write_s"]),
            spread, rate(row["triangles_per_s"]), rate(row["pixels_per_s"]),
            ms(gl) if gl else "-", f"{row['frame_s'] / gl:.2f}" if gl else "-",
            f"{row['gl_rmse']:.1e}" if row.get("gl_rmse") is not None else "-")


def print_table(rows, note):
    lines = [HEADER] + [table_line(r) for r in rows]
    widths = [max(len(line[i]) for line in lines) for i in range(len(HEADER))]
    left = (0, 1)
    for line in lines:
        print("  ".join(c.ljust(w) if i in left else c.rjust(w)
                        for i, (c, w) in enumerate(zip(line, widths))))
    print(note)


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer and smaller cases")
    ap.add_argument("--repeat", type=int, default=7, help="warm runs per row, at most")
    ap.add_argument("--budget", type=float, default=None,
                    help="seconds of warm runs per row (fewer runs when a frame is slow)")
    ap.add_argument("--json", help="where to write the results (default bench/results.json; "
                                   "with --quick bench/results-quick.json)")
    ap.add_argument("--no-gl", action="store_true", help="skip the OpenGL column")
    ap.add_argument("--gl-worker", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.gl_worker:
        return gl_worker(args.gl_worker)
    budget = args.budget or (1.0 if args.quick else 4.0)
    if args.json is None:
        args.json = os.path.join(HERE, "results-quick.json" if args.quick else "results.json")
    repeat = min(args.repeat, 5) if args.quick else args.repeat

    from renderer import jit
    import numpy as np
    started = time.perf_counter()
    load_before = list(os.getloadavg())
    all_cases = cases(args.quick)
    thread_counts = sorted({1, jit.get_threads()})
    gl_reason = "skipped (--no-gl)" if args.no_gl else gl_available()
    rows, meshes, images, writes = [], {}, {}, {}
    print(f"shadeline benchmark: {len(all_cases)} cases x threads {thread_counts}; frame = "
          f"median of up to {repeat} warm runs ({budget:g} s budget per row)", file=sys.stderr)
    with tempfile.TemporaryDirectory() as tmp:
        for threads in thread_counts:
            for i, (section, name, params) in enumerate(all_cases):
                print(f"  {threads} thread(s): {section} {name}", file=sys.stderr, flush=True)
                row, rgba = measure(params, threads, repeat, budget, meshes, tmp,
                                    writes.get(i))
                writes[i] = row["write_s"]
                row.update(section=section, case=name, params=params, index=i)
                rows.append(row)
                if threads == thread_counts[-1]:
                    images[i] = rgba
        meshes.clear()
        gl_info = None
        if gl_reason is None:
            by_threads = {}
            for threads in thread_counts:
                # The GLSL program is Phong shading: the Phong rows have a GL twin.
                jobs = [dict(id=i, params=p, repeat=repeat, budget=budget,
                             image=os.path.join(tmp, f"gl{i}.npy"))
                        for i, (_, _, p) in enumerate(all_cases) if p["shading"] == "phong"]
                print(f"  OpenGL, LP_NUM_THREADS={threads}", file=sys.stderr, flush=True)
                try:
                    by_threads[threads] = gl_measure(jobs, threads)
                except RuntimeError as e:
                    gl_reason = f"the GL worker failed: {e}"
                    break
                if threads == thread_counts[-1]:
                    for i in images:
                        path = os.path.join(tmp, f"gl{i}.npy")
                        if os.path.exists(path):
                            gl = np.load(path)
                            d = gl[..., :3].astype(np.float64) - images[i][..., :3]
                            by_threads[threads][i]["gl_rmse"] = float(np.sqrt(np.mean(d * d)))
            if gl_reason is None:
                for row in rows:
                    got = by_threads.get(row["threads"], {}).get(row["index"])
                    if got:
                        gl_info = got["gl"]
                        row.update({k: v for k, v in got.items() if k not in ("id", "gl")})
    print("  whole process, cold and warm", file=sys.stderr, flush=True)
    cold, warm = process_times(2 if args.quick else 4)
    overhead = parallel_overhead(thread_counts)

    rows.sort(key=lambda r: (r["index"], r["threads"]))
    gl_note = (f"GL: {gl_info['GL_RENDERER']}, {gl_info['GL_VERSION']} (moderngl, headless EGL); "
               "ratio = shadeline frame / GL frame" if gl_info else f"GL: {gl_reason}")
    print()
    print_table(rows, "times in ms; frame = pipeline.render with the meshes built (median of "
                      "warm runs), load = mesh building + packing, write = PNG\n" + gl_note)
    print(f"whole process, `shadeline render scenes/default.toml` (640x480, 4 samples, "
          f"2 objects): cold caches {cold:.2f} s, warm median {statistics.median(warm):.2f} s "
          f"[{min(warm):.2f}-{max(warm):.2f}]")
    for name, o in overhead.items():
        if "error" in o:
            print(f"an empty parallel region ({name}): failed: {o['error']}")
            continue
        print(f"an empty parallel region ({name}, layer {o['layer']}): " + ", ".join(
            f"{t} thread(s) median {o[str(t)]['median_s'] * 1e6:.0f} us, 90th percentile "
            f"{o[str(t)]['p90_s'] * 1e6:.0f} us" for t in thread_counts))
    print(f"load average at the end: {os.getloadavg()[0]:.2f} (other processes share the "
          "cores: the 1-minute load of this machine before the run was "
          f"{load_before[0]:.2f})")
    print(f"({time.perf_counter() - started:.0f} s)")
    import numba
    result = dict(
        machine=dict(python=platform.python_version(), numpy=np.__version__,
                     numba=numba.__version__, platform=platform.platform(),
                     cpus=os.cpu_count(), processor=platform.processor(),
                     load_average_at_end=list(os.getloadavg())),
        load_average_at_start=load_before,
        quick=args.quick, repeat=repeat, budget_s=budget,
        gl=gl_info, gl_skipped=gl_reason,
        rows=[{k: v for k, v in r.items() if k not in ("params", "index")}
              | {"params": r["params"]} for r in rows],
        process=dict(scene="scenes/default.toml", cold_s=cold, warm_s=warm),
        parallel_region_overhead=overhead,
        seconds=time.perf_counter() - started)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)
            f.write("\n")
        print(f"wrote {args.json}", file=sys.stderr)


if __name__ == "__main__":
    main()
