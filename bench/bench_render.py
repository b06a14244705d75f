"""`make bench`, part 1: every frame and the whole process against Mesa's llvmpipe, in one run.
Prints the tables and writes bench/results.json (--quick: bench/results-quick.json).

Frames. Every row is the seed's shiny sphere (bench/common.py's SCENE: an icosphere, one
point light with attenuation over ambient, one sample per pixel), timed as a user pays for
each further image: `renderer.render(scene)` called again on the same loaded scene in one
process, nothing passed in (the renderer reuses what it keeps between renders itself,
`renderer.pipeline.REUSE` where it has one; it is cleared before each row, so the first
call of a row, the warm-up, builds everything). Rows, each at 1 and at 2 threads:
- triangles: icosphere subdivisions 3..8 (1,280 to 1,310,720 triangles) at 1920x1080;
- resolution: 20,480 triangles from 640x480 (0.3 MP) to 7680x4320 (33 MP);
- shading: flat, Gouraud and Phong, back faces culled or lit two-sided, 81,920 triangles.
A row that repeats another's scene (1920x1080 at subdivisions 5, Phong culled at 6) is
measured once and shown in both sections.

OpenGL twin: where moderngl opens a headless EGL context, one persistent worker process per
thread count (LP_NUM_THREADS = the row's threads) draws each Phong row with the same formula,
matrices, culling and size into a float32 RGBA framebuffer. Its frame is clear, draw,
glFinish and the float32 readback; the mesh is uploaded once per row (VBOs made once, not
timed). The two alternate, shadeline then GL, round after round, so the machine's drift hits
both alike; a round is a burst of BURST frames of each, back to back as an animation renders
them, of which the first is not counted: on this kind of machine (a virtual one, two cores) a
frame that follows 10 ms or more of idling (the other renderer's turn) ran at about one
core's speed, for either renderer, and would measure that wake-up instead of the frame (the
uncounted frames are kept in the JSON: wake_frames, gl_wake_frames). Each figure is the
median of the counted frames with its min-max.
ratio = shadeline frame / GL frame; GL rmse = the two images' RGB difference.

Whole process: `shadeline render SCENE.toml -o out.png -q` against bench/gl_harness.py (a
fresh python process: moderngl, the same icosphere, the same GLSL with the sRGB encoding,
8-bit readback, the PNG written by OpenImageIO with write_image's settings), both as whole
subprocesses, alternated after one warm-up each, at 1920x1080 with 81,920 triangles and
640x480 with 20,480.

Also: the smooth normals of 1.3 million triangles (`renderer.mesh.vertex_normals`), and what
an empty parallel region costs at each thread count and waiting policy.

    python bench/bench_render.py            # the full run (~4 minutes on 2 cores)
    python bench/bench_render.py --quick    # fewer, smaller rows (~1 minute)
    python bench/bench_render.py --no-gl    # without the OpenGL columns
"""
import argparse
import gc
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(1, ROOT)

from common import (ENCODE_LINEAR, VERTEX_SHADER, fragment_shader, gl_available,  # noqa: E402
                    gl_uniforms, icosphere_triangles, json_path, load_average, machine_facts,
                    scene_text, shadeline_command, write_json)

RESOLUTIONS = [(640, 480), (1280, 720), (1920, 1080), (3840, 2160), (7680, 4320)]
#: the whole-process rows: (name, width, height, subdivisions)
PROCESS_CASES = [("1920x1080, 81,920 triangles", 1920, 1080, 6),
                 ("640x480, 20,480 triangles", 640, 480, 5)]
GL_REPLY = "@bench "             # the GL worker's replies on stdout start with this


def cases(quick):
    """(section, case name, scene parameters) of every row."""
    out = []
    size = (960, 540) if quick else (1920, 1080)
    for sub in ((3, 6) if quick else (3, 4, 5, 6, 7, 8)):
        out.append(("triangles", f"subdivisions {sub}",
                    dict(width=size[0], height=size[1], shading="phong", cull="true",
                         subdivisions=sub)))
    for w, h in (RESOLUTIONS[:2] if quick else RESOLUTIONS):
        out.append(("resolution", f"{w}x{h}", dict(width=w, height=h, shading="phong",
                                                   cull="true", subdivisions=5)))
    for shading in ("flat", "gouraud", "phong"):
        for cull in ("true", "false"):
            if quick and shading != "phong" and cull == "false":
                continue
            out.append(("shading", f"{shading}, {'culled' if cull == 'true' else 'two-sided'}",
                        dict(width=size[0], height=size[1], shading=shading, cull=cull,
                             subdivisions=6)))
    return out


#: frames of each renderer per round, back to back; the first of each burst is not counted
BURST = 3


def params_key(params):
    return tuple(sorted(params.items()))


def rounds_for(round_seconds, repeat, budget):
    """As many rounds as fit in `budget` seconds, at least 3 and at most `repeat`."""
    return max(3, min(repeat, int(budget / max(round_seconds, 1e-3))))


def spread(times):
    return dict(median_s=statistics.median(times), min_s=min(times), max_s=max(times),
                runs=len(times))


# -------------------------------------------------------------------------------------------
# shadeline, in this process

class Shadeline:
    """Repeated `renderer.render(scene)` on one loaded scene."""

    def __init__(self):
        import renderer
        from renderer import jit, pipeline
        self.renderer, self.jit, self.pipeline = renderer, jit, pipeline
        self.scene = self.result = None

    @property
    def reuse(self):
        return getattr(self.pipeline, "REUSE", None)    # absent before issue 8's reuse

    def builds(self):
        reuse = self.reuse
        return dict(reuse.builds) if reuse is not None and hasattr(reuse, "builds") else None

    def load(self, scene_path, threads):
        """Load the scene and render it once (the warm-up: compiles or loads the kernels,
        builds the meshes); returns that first call's seconds."""
        self.jit.set_threads(threads)
        self.scene = self.result = None
        if self.reuse is not None:
            self.reuse.clear()
        gc.collect()
        self.scene = self.renderer.load_scene(scene_path)
        t = time.perf_counter()
        self.result = self.renderer.render(self.scene)
        return time.perf_counter() - t

    def frame(self):
        self.result = None
        t = time.perf_counter()
        self.result = self.renderer.render(self.scene)
        return time.perf_counter() - t


# -------------------------------------------------------------------------------------------
# OpenGL (moderngl on Mesa's llvmpipe), one persistent worker process per thread count

def gl_worker():
    """The worker's loop: one JSON command per line on stdin, one JSON reply per line on
    stdout (after GL_REPLY). Commands: load (a scene file: upload its mesh, set the uniforms,
    make the framebuffer, draw once untimed), frame (draw once, timed), save (the last image
    as .npy, top row first), release, quit."""
    import moderngl
    import numpy as np
    import renderer
    from renderer import pipeline

    def reply(**data):
        sys.stdout.write(GL_REPLY + json.dumps(data) + "\n")
        sys.stdout.flush()

    ctx = moderngl.create_standalone_context(backend="egl")
    prog = ctx.program(vertex_shader=VERTEX_SHADER,
                       fragment_shader=fragment_shader(ENCODE_LINEAR))
    held = {}

    def release():
        for name in ("vao", "vbo", "nbo", "ibo", "colour", "depth", "fbo"):
            if name in held:
                held.pop(name).release()
        held.clear()

    def frame():
        fbo = held["fbo"]
        t = time.perf_counter()
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        held["vao"].render(moderngl.TRIANGLES)
        ctx.finish()
        fbo.read_into(held["pixels"], components=4, dtype="f4")
        return time.perf_counter() - t

    reply(gl={k: ctx.info.get(k) for k in ("GL_RENDERER", "GL_VERSION", "GL_VENDOR")},
          threads=os.environ.get("LP_NUM_THREADS"))
    for line in sys.stdin:
        command = json.loads(line)
        op = command["op"]
        try:
            if op == "load":
                release()
                scene = renderer.load_scene(command["scene"])
                positions, faces, normals = pipeline.load_meshes(scene)[0]
                held["vbo"] = ctx.buffer(np.ascontiguousarray(positions, dtype="f4").tobytes())
                held["nbo"] = ctx.buffer(np.ascontiguousarray(normals, dtype="f4").tobytes())
                held["ibo"] = ctx.buffer(np.ascontiguousarray(faces, dtype="i4").tobytes())
                held["vao"] = ctx.vertex_array(prog, [(held["vbo"], "3f", "in_position"),
                                                      (held["nbo"], "3f", "in_normal")],
                                               index_buffer=held["ibo"], index_element_size=4)
                obj, cam, r = scene.objects[0], scene.camera, scene.render
                mat, light = scene.materials[obj.material], scene.lights[0]
                gl_uniforms(prog,
                            camera=dict(position=cam.position, look_at=cam.look_at, up=cam.up,
                                        fov=cam.fov_y_degrees, near=cam.near, far=cam.far),
                            obj=dict(translate=obj.translate, rotate=obj.rotate_degrees,
                                     scale=obj.scale),
                            material=dict(color=mat.color, ambient=mat.ambient,
                                          diffuse=mat.diffuse, specular=mat.specular,
                                          specular_color=mat.specular_color,
                                          shininess=mat.shininess),
                            light=dict(position=light.position, radiance=light.radiance,
                                       attenuation=light.attenuation),
                            ambient=[scene.ambient.intensity * c for c in scene.ambient.color],
                            width=r.width, height=r.height, two_sided=not r.cull_backfaces)
                size = (r.width, r.height)
                held["colour"] = ctx.renderbuffer(size, 4, dtype="f4")
                held["depth"] = ctx.depth_renderbuffer(size)
                held["fbo"] = ctx.framebuffer(color_attachments=[held["colour"]],
                                              depth_attachment=held["depth"])
                held["pixels"] = bytearray(r.width * r.height * 16)
                held["size"] = size
                ctx.enable(moderngl.DEPTH_TEST)
                if r.cull_backfaces:
                    ctx.enable(moderngl.CULL_FACE)
                else:
                    ctx.disable(moderngl.CULL_FACE)
                ctx.front_face, ctx.cull_face = "ccw", "back"
                reply(first_s=frame())          # llvmpipe compiles the shaders here
            elif op == "frame":
                times = [frame() for _ in range(int(command.get("count", 1)))]
                reply(s=times[-1], times=times)
            elif op == "save":
                w, h = held["size"]
                image = np.frombuffer(held["pixels"], dtype="f4").reshape(h, w, 4)[::-1]
                np.save(command["path"], image)
                reply(saved=command["path"])
            elif op == "release":
                release()
                reply(released=True)
            elif op == "quit":
                break
        except Exception as e:          # report it and go on: the bench decides
            reply(error=f"{type(e).__name__}: {e}")
    release()


class GLWorker:
    """A GL worker process with llvmpipe limited to `threads` threads."""

    def __init__(self, threads):
        env = dict(os.environ, LP_NUM_THREADS=str(threads))
        self.threads = threads
        self.proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--gl-worker"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env,
                                     text=True, bufsize=1, cwd=ROOT)
        self.info = self._read()["gl"]

    def _read(self):
        for line in self.proc.stdout:
            if line.startswith(GL_REPLY):
                data = json.loads(line[len(GL_REPLY):])
                if "error" in data:
                    raise RuntimeError(f"GL worker ({self.threads} threads): {data['error']}")
                return data
        raise RuntimeError(f"the GL worker ({self.threads} threads) ended "
                           f"(exit {self.proc.wait()})")

    def ask(self, **command):
        self.proc.stdin.write(json.dumps(command) + "\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self):
        try:
            self.proc.stdin.write(json.dumps({"op": "quit"}) + "\n")
            self.proc.stdin.close()
            self.proc.wait(timeout=30)
        except (OSError, subprocess.TimeoutExpired, ValueError):
            self.proc.kill()


def rmse(a, b, rows=256):
    """RGB root-mean-square difference of two (H, W, >=3) float images, a band of rows at a
    time (a 33 MP frame in float64 would need 800 MB)."""
    import numpy as np
    total = 0.0
    for y in range(0, a.shape[0], rows):
        d = a[y:y + rows, :, :3].astype(np.float64) - b[y:y + rows, :, :3]
        total += float(np.sum(d * d))
    return (total / (a.shape[0] * a.shape[1] * 3)) ** 0.5


# -------------------------------------------------------------------------------------------
# One row at one thread count

def measure(params, threads, shadeline, gl, repeat, budget, folder, compare):
    """Warm up both, then rounds of one shadeline frame and one GL frame. `gl` is a GLWorker
    or None (no twin for this row); with `compare` the two images are compared."""
    import numpy as np
    scene_path = os.path.join(folder, "scene.toml")
    with open(scene_path, "w") as f:
        f.write(scene_text(params))
    first = shadeline.load(scene_path, threads)
    gl_first = gl.ask(op="load", scene=scene_path)["first_s"] if gl else None
    builds_before = shadeline.builds()
    times, gl_times, stages, wake, gl_wake = [], [], [], [], []
    rounds = done = None
    while rounds is None or done < rounds:
        t = time.perf_counter()
        burst = [shadeline.frame() for _ in range(BURST)]
        stages.append(shadeline.result.stats.get("seconds", {}))
        if gl:
            gl_burst = gl.ask(op="frame", count=BURST)["times"]
            gl_wake.append(gl_burst[0])
            gl_times.extend(gl_burst[1:])
        wake.append(burst[0])
        times.extend(burst[1:])
        done = len(wake)
        if rounds is None:
            rounds = rounds_for(time.perf_counter() - t, repeat, budget)
    builds_after = shadeline.builds()
    stats = shadeline.result.stats
    row = dict(threads=threads, triangles=icosphere_triangles(params["subdivisions"]),
               drawn=stats.get("triangles"), width=params["width"], height=params["height"],
               pixels_shaded=stats.get("pixels_shaded"), first_s=first,
               frame_s=statistics.median(times), frame_min_s=min(times),
               frame_max_s=max(times), frames=times, wake_frames=wake, burst=BURST,
               stages={k: statistics.median(s.get(k, 0.0) for s in stages)
                       for k in stages[-1]},
               variant=stats.get("variant"),
               builds_in_timed_frames=(None if builds_before is None else
                                       {k: builds_after[k] - builds_before.get(k, 0)
                                        for k in builds_after}))
    if gl:
        row.update(gl_first_s=gl_first, gl_frame_s=statistics.median(gl_times),
                   gl_min_s=min(gl_times), gl_max_s=max(gl_times), gl_frames=gl_times,
                   gl_wake_frames=gl_wake,
                   ratio=row["frame_s"] / statistics.median(gl_times))
        if compare:
            path = os.path.join(folder, "gl.npy")
            gl.ask(op="save", path=path)
            row["gl_rmse"] = rmse(shadeline.result.rgba, np.load(path))
            os.unlink(path)
        gl.ask(op="release")
    return row


# -------------------------------------------------------------------------------------------
# The whole process

def whole_process(runs, gl_reason, folder):
    """Each PROCESS_CASES scene: `shadeline render` against bench/gl_harness.py, as whole
    subprocesses, one warm-up each (shadeline with --stats, the harness with --stages: their
    breakdowns), then `runs` rounds of A B."""
    import numpy as np
    import OpenImageIO as oiio
    from renderer.cache import QUICK_START_SWITCH
    from renderer.replay import SWITCH as REPLAY_SWITCH
    from renderer.output import WRITE_SETTINGS
    attributes = [f"--attribute={k}={v}" for k, v in WRITE_SETTINGS.get("png", ())]
    # (Bytecode written as a user's Python writes it: the warm-up run leaves it for the timed ones.)
    env = {k: v for k, v in os.environ.items()
           if k not in ("LP_NUM_THREADS", "PYTHONDONTWRITEBYTECODE")}
    out = []
    # The floor under any Numba program: a Python process that imports numba and does nothing.
    floor_cmd = [sys.executable, "-c", "import numba"]
    subprocess.run(floor_cmd, env=env, cwd=folder, check=True)
    floor_times = []
    for _ in range(runs):
        t = time.perf_counter()
        subprocess.run(floor_cmd, env=env, cwd=folder, check=True)
        floor_times.append(time.perf_counter() - t)
    floor = dict(command="python -c 'import numba'", s=statistics.median(floor_times),
                 min_s=min(floor_times), max_s=max(floor_times), runs=floor_times)
    for name, width, height, sub in PROCESS_CASES:
        scene = os.path.join(folder, f"process-{width}x{height}.toml")
        with open(scene, "w") as f:
            f.write(scene_text(dict(width=width, height=height, shading="phong", cull="true",
                                    subdivisions=sub)))
        sl_png, gl_png = os.path.join(folder, "shadeline.png"), os.path.join(folder, "gl.png")
        sl_cmd = shadeline_command() + ["render", scene, "-o", sl_png, "-q"]
        gl_cmd = [sys.executable, os.path.join(HERE, "gl_harness.py"), scene, "-o", gl_png] \
            + attributes
        print(f"  whole process: {name}", file=sys.stderr, flush=True)

        def run(cmd, env=env):
            t = time.perf_counter()
            proc = subprocess.run(cmd, env=env, cwd=folder, capture_output=True, text=True)
            seconds = time.perf_counter() - t
            if proc.returncode:
                raise RuntimeError(f"{' '.join(cmd[:3])}... exit {proc.returncode}: "
                                   f"{proc.stderr.strip()[-300:]}")
            return seconds, proc.stdout

        _, stats = run(sl_cmd + ["--stats"])
        row = dict(case=name, width=width, height=height, subdivisions=sub,
                   triangles=icosphere_triangles(sub), command=" ".join(sl_cmd[1:]),
                   shadeline_stages=json.loads(stats)["seconds"], threads=os.cpu_count())
        times, gl_times, slow_times, numba_times = [], [], [], []
        if gl_reason is None:
            _, stages = run(gl_cmd + ["--stages"])
            row["gl_stages"] = json.loads(stages)
        # The same command with a warm process's short ways to start turned off (the
        # garbage collector, Numba's loads and lookups, render meshes: renderer.cache.
        # quick_start), alternated with the others: what they gain, in this run.
        # And with replay alone off (renderer/replay.py: the kernels loaded through Numba,
        # every other short way kept).
        slow_env = dict(env, **{QUICK_START_SWITCH: "0"})
        numba_env = dict(env, **{REPLAY_SWITCH: "0"})
        run(sl_cmd, slow_env)
        run(sl_cmd, numba_env)
        for _ in range(runs):
            times.append(run(sl_cmd)[0])
            if gl_reason is None:
                gl_times.append(run(gl_cmd)[0])
            numba_times.append(run(sl_cmd, numba_env)[0])
            slow_times.append(run(sl_cmd, slow_env)[0])
        row.update(shadeline_s=statistics.median(times), shadeline_min_s=min(times),
                   shadeline_max_s=max(times), shadeline_runs=times,
                   png_bytes=os.path.getsize(sl_png),
                   without_quick_start_s=statistics.median(slow_times),
                   without_quick_start_min_s=min(slow_times),
                   without_quick_start_max_s=max(slow_times),
                   without_quick_start_runs=slow_times,
                   without_replay_s=statistics.median(numba_times),
                   without_replay_min_s=min(numba_times),
                   without_replay_max_s=max(numba_times),
                   without_replay_runs=numba_times)
        if gl_times:
            a = oiio.ImageInput.open(sl_png).read_image("uint8").astype(np.int16)
            b = oiio.ImageInput.open(gl_png).read_image("uint8").astype(np.int16)
            diff = np.abs(a - b)
            row.update(gl_s=statistics.median(gl_times), gl_min_s=min(gl_times),
                       gl_max_s=max(gl_times), gl_runs=gl_times,
                       ratio=statistics.median(times) / statistics.median(gl_times),
                       gl_png_bytes=os.path.getsize(gl_png),
                       png_max_diff=int(diff.max()),
                       png_share_differing=float(np.mean(diff.max(axis=2) > 0)))
        out.append(row)
    return dict(cases=out, png_attributes=[list(kv) for kv in WRITE_SETTINGS.get("png", ())],
                gl_harness="bench/gl_harness.py", runs=runs, floor=floor)


# -------------------------------------------------------------------------------------------
# Smooth normals, and the cost of a parallel region

def normals_time(subdivisions, repeat):
    from renderer.mesh import vertex_normals
    from renderer.primitives import primitive
    positions, faces = primitive("icosphere", {"subdivisions": subdivisions})
    vertex_normals(positions, faces, "smooth", 60)          # warm-up: load the kernels
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        vertex_normals(positions, faces, "smooth", 60)
        times.append(time.perf_counter() - t)
    return dict(subdivisions=subdivisions, triangles=int(len(faces)), crease_degrees=60,
                **spread(times))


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
    """What an empty `prange` region costs at each thread count, in a fresh process per
    environment (numba's defaults; OMP_WAIT_POLICY=passive, which renderer/jit.py sets; the
    workqueue threading layer)."""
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
# The tables

def ms(x):
    return "-" if x is None else (f"{x * 1e3:.0f}" if x >= 0.1 else f"{x * 1e3:.1f}")


def print_rows(rows, gl_note):
    stage_names = list(dict.fromkeys(k for r in rows for k in r["stages"]))
    header = (["section", "case", "thr", "triangles", "MP"] + stage_names
              + ["frame ms [min-max]", "GL ms [min-max]", "ratio", "GL rmse"])
    lines = [header]
    for r in rows:
        gl = r.get("gl_frame_s")
        lines.append([r["section"], r["case"], str(r["threads"]), f"{r['triangles']:,}",
                      f"{r['width'] * r['height'] / 1e6:.1f}"]
                     + [ms(r["stages"].get(k)) for k in stage_names]
                     + [f"{ms(r['frame_s'])} [{ms(r['frame_min_s'])}-{ms(r['frame_max_s'])}]",
                        f"{ms(gl)} [{ms(r['gl_min_s'])}-{ms(r['gl_max_s'])}]" if gl else "-",
                        f"{r['ratio']:.2f}" if gl else "-",
                        f"{r['gl_rmse']:.1e}" if r.get("gl_rmse") is not None else "-"])
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    for line in lines:
        print("  ".join(c.ljust(w) if i < 2 else c.rjust(w)
                        for i, (c, w) in enumerate(zip(line, widths))))
    print(f"times in ms; frame = renderer.render(scene) again (median of the rounds), stages as "
          f"its stats report them\n{gl_note}")


def print_process(process):
    print("\nwhole process to a written PNG, seconds, median [min-max] of "
          f"{process['runs']} alternated runs:")
    floor = process.get("floor")
    if floor:
        print(f"  floor, {floor['command']}: {floor['s']:.2f} [{floor['min_s']:.2f}-"
              f"{floor['max_s']:.2f}]")
    for c in process["cases"]:
        gl = (f"GL harness {c['gl_s']:.2f} [{c['gl_min_s']:.2f}-{c['gl_max_s']:.2f}], ratio "
              f"{c['ratio']:.2f}, PNGs differ by at most {c['png_max_diff']} levels"
              if "gl_s" in c else "no GL harness")
        slow = (f"; without replay {c['without_replay_s']:.2f} "
                f"[{c['without_replay_min_s']:.2f}-{c['without_replay_max_s']:.2f}]"
                if "without_replay_s" in c else "")
        slow += (f"; without the quick start {c['without_quick_start_s']:.2f} "
                f"[{c['without_quick_start_min_s']:.2f}-{c['without_quick_start_max_s']:.2f}]"
                if "without_quick_start_s" in c else "")
        print(f"  {c['case']}: shadeline {c['shadeline_s']:.2f} [{c['shadeline_min_s']:.2f}-"
              f"{c['shadeline_max_s']:.2f}]; {gl}{slow}")


# -------------------------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer and smaller rows")
    ap.add_argument("--repeat", type=int, default=None,
                    help="rounds per row, at most (default 7, --quick 4)")
    ap.add_argument("--budget", type=float, default=None,
                    help="seconds of rounds per row (fewer rounds when frames are slow; "
                         "default 3, --quick 1)")
    ap.add_argument("--process-runs", type=int, default=None,
                    help="timed runs of each whole-process command (default 7, --quick 3)")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--json", help="where to write the results (default bench/results.json; "
                                   "with --quick bench/results-quick.json)")
    ap.add_argument("--no-gl", action="store_true", help="skip the OpenGL columns")
    ap.add_argument("--rows", nargs="+", metavar="TEXT",
                    help="only the rows whose 'section: case' contains one of these (for "
                         "development; the whole-process rows are skipped)")
    ap.add_argument("--gl-worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.gl_worker:
        return gl_worker()
    repeat = args.repeat or (4 if args.quick else 7)
    budget = args.budget or (1.0 if args.quick else 3.0)
    process_runs = args.process_runs or (3 if args.quick else 7)
    json_file = args.json or json_path("results", args.quick)

    started, load_before = time.perf_counter(), load_average()
    machine = machine_facts()
    shadeline = Shadeline()
    thread_counts = sorted({min(t, os.cpu_count()) for t in args.threads})
    gl_reason = "skipped (--no-gl)" if args.no_gl else gl_available()
    workers, gl_info = {}, None
    if gl_reason is None:
        try:
            for t in thread_counts:
                workers[t] = GLWorker(t)
            gl_info = workers[thread_counts[-1]].info
        except RuntimeError as e:
            gl_reason = str(e)
    all_cases = cases(args.quick)
    if args.rows:
        all_cases = [c for c in all_cases if any(t in f"{c[0]}: {c[1]}" for t in args.rows)]
    print(f"shadeline benchmark: {len(all_cases)} rows x threads {thread_counts}; up to "
          f"{repeat} rounds ({budget:g} s) per row; GL: {gl_info or gl_reason}",
          file=sys.stderr)
    rows, measured = [], {}
    try:
        with tempfile.TemporaryDirectory() as folder:
            for section, name, params in all_cases:
                key = params_key(params)
                if key in measured:               # the same scene as an earlier row
                    for row in measured[key]:
                        rows.append(dict(row, section=section, case=name,
                                         same_as=f"{row['section']}: {row['case']}"))
                    continue
                measured[key] = []
                for threads in thread_counts:
                    print(f"  {section} {name}, {threads} thread(s)", file=sys.stderr,
                          flush=True)
                    gl = workers.get(threads) if params["shading"] == "phong" else None
                    try:
                        row = measure(params, threads, shadeline, gl, repeat, budget, folder,
                                      compare=threads == thread_counts[-1])
                    except RuntimeError as e:         # the GL worker failed: go on without
                        gl_reason = str(e)
                        for w in workers.values():
                            w.close()
                        workers.clear()
                        row = measure(params, threads, shadeline, None, repeat, budget, folder,
                                      compare=False)
                    row.update(section=section, case=name, params=params)
                    measured[key].append(row)
                    rows.append(row)
            shadeline.scene = shadeline.result = None
            if shadeline.reuse is not None:
                shadeline.reuse.clear()
            for w in workers.values():
                w.close()
            workers.clear()
            process = (dict(cases=[], runs=0, skipped="--rows") if args.rows else
                       whole_process(process_runs, gl_reason, folder))
    finally:
        for w in workers.values():
            w.close()
    print("  smooth normals, parallel regions", file=sys.stderr, flush=True)
    normals = normals_time(8, 1 if args.quick or args.rows else 3)
    overhead = parallel_overhead(thread_counts)
    load_after = load_average()

    gl_note = (f"GL: {gl_info['GL_RENDERER']}, {gl_info['GL_VERSION']} (moderngl, headless EGL)"
               if gl_info and gl_reason is None else f"GL: {gl_reason}")
    print()
    print_rows(rows, gl_note)
    print_process(process)
    print(f"\nsmooth normals of {normals['triangles']:,} triangles: {normals['median_s']:.2f} s "
          f"[{normals['min_s']:.2f}-{normals['max_s']:.2f}]")
    for name, o in overhead.items():
        if "error" in o:
            print(f"an empty parallel region ({name}): failed: {o['error']}")
            continue
        print(f"an empty parallel region ({name}, layer {o['layer']}): " + ", ".join(
            f"{t} thread(s) median {o[str(t)]['median_s'] * 1e6:.0f} us" for t in thread_counts))
    print(f"load average {load_before[0]:.2f} before, {load_after[0]:.2f} after "
          f"({time.perf_counter() - started:.0f} s)")

    from targets import evaluate
    result = dict(bench="render", quick=args.quick, machine=machine,
                  load_average_at_start=load_before, load_average_at_end=load_after,
                  threads=thread_counts, repeat=repeat, budget_s=budget,
                  gl=gl_info if gl_reason is None else None, gl_skipped=gl_reason,
                  rows=rows, process=process, normals=normals,
                  parallel_region_overhead=overhead, seconds=time.perf_counter() - started)
    result["targets"] = evaluate("results", result)
    write_json(json_file, result)


if __name__ == "__main__":
    main()
