"""What the bench scripts share: where their JSON goes, the machine facts every JSON carries,
the bench scene, the OpenGL twin's shaders, and how to run the `shadeline` command.

Nothing here imports numba or the renderer at import time: bench/report.py and the docs test
import this module too.
"""
import json
import os
import platform
import shutil
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

#: the bench scripts and the JSON file each writes (bench/NAME.json, or with --quick
#: bench/NAME-quick.json); bench/report.py reads them in this order
BENCHES = ("results", "compile", "effects", "mesh", "write", "batch", "spectral")


def json_path(name, quick):
    """bench/NAME.json, or bench/NAME-quick.json for a --quick run."""
    return os.path.join(HERE, f"{name}-quick.json" if quick else f"{name}.json")


def write_json(path, data):
    with open(path, "w") as f:
        json.dump(data, f, indent=1)
        f.write("\n")
    print(f"wrote {os.path.relpath(path, ROOT)}", file=sys.stderr)


# -------------------------------------------------------------------------------------------
# The machine

def _cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _cpu_flags(wanted=("avx2", "avx512f", "avx512bw", "avx512vl", "avx512_fp16")):
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    have = set(line.split(":", 1)[1].split())
                    return [w for w in wanted if w in have]
    except OSError:
        pass
    return []


def _memory_gib():
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2 ** 30
    except (ValueError, OSError):
        return None


def _version(module):
    try:
        mod = __import__(module)
    except Exception:          # not installed, or it fails to load: say so, do not stop
        return None
    return getattr(mod, "__version__", None) or getattr(mod, "VERSION", None)


def _git_commit():
    try:
        commit = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=ROOT,
                                capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=ROOT, capture_output=True, text=True,
                               timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return (commit + ("+dirty" if dirty else "")) or None


def machine_facts():
    """CPU model, cores, memory and the versions of everything measured (the caller adds the
    load average before and after its run, and the GL driver where it has one)."""
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    import renderer
    return dict(cpu_model=_cpu_model(), cpus=os.cpu_count(), cpus_usable=usable,
                cpu_flags=_cpu_flags(), memory_gib=_memory_gib(),
                platform=platform.platform(), processor=platform.processor(),
                python=platform.python_version(), numpy=_version("numpy"),
                numba=_version("numba"), llvmlite=_version("llvmlite"),
                openimageio=_version("OpenImageIO"), moderngl=_version("moderngl"),
                shadeline=renderer.__version__, commit=_git_commit())


def load_average():
    return list(os.getloadavg())


# -------------------------------------------------------------------------------------------
# The command a user runs

def shadeline_command():
    """The `shadeline` console script beside this interpreter (what `pip install` made), else
    `python -m cli` (the same entry point)."""
    beside = os.path.join(os.path.dirname(sys.executable), "shadeline")
    if os.access(beside, os.X_OK):
        return [beside]
    found = shutil.which("shadeline")
    return [found] if found else [sys.executable, "-m", "cli"]


def empty_cache_env(folder):
    """The environment of a process on a new machine: every cache shadeline or numba keeps
    lives under `folder` (empty when given empty)."""
    env = dict(os.environ)
    env.update(SHADELINE_CACHE_DIR=os.path.join(folder, "shadeline"),
               NUMBA_CACHE_DIR=os.path.join(folder, "numba"),
               XDG_CACHE_HOME=os.path.join(folder, "xdg"))
    return env


# -------------------------------------------------------------------------------------------
# The bench scene: the seed's shiny sphere. Every key the GL twin and bench/gl_harness.py
# read is written out (at the contract's default where it has one), so both read the same
# values shadeline renders with.

SCENE = """\
[render]
width = {width}
height = {height}
shading = "{shading}"
cull_backfaces = {cull}
samples = 1
[camera]
position = [0.0, 0.0, 3.2]
look_at = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
fov = 45.0
near = 0.1
far = 1000.0
[ambient]
color = [1.0, 1.0, 1.0]
intensity = 0.1
[materials.m]
color = [0.9, 0.3, 0.2]
ambient = 1.0
diffuse = 0.7
specular = 0.5
specular_color = [1.0, 1.0, 1.0]
shininess = 40.0
[[lights]]
type = "point"
position = [3.0, 3.0, 4.0]
color = [1.0, 1.0, 1.0]
intensity = 1.0
attenuation = [1.0, 0.0, 0.01]
[[objects]]
primitive = "icosphere"
subdivisions = {subdivisions}
material = "m"
"""


def scene_text(params):
    """The bench scene's TOML for dict(width, height, shading, cull ("true"/"false"),
    subdivisions)."""
    return SCENE.format(**params)


def icosphere_triangles(subdivisions):
    return 20 * 4 ** subdivisions


# -------------------------------------------------------------------------------------------
# The OpenGL twin: the contract's formula for one point light, Phong shading (the normal
# renormalized per fragment): ambient + A Il (k_d c max(N.L, 0) + [N.L > 0] k_s s
# max(R.V, 0)^n). `gl_harness.py` adds the sRGB encoding at the end (ENCODE_SRGB).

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
vec3 encode(vec3 linear);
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
    frag = vec4(encode(c), 1.0);
}
"""

#: linear float out, for the float32 framebuffer the per-frame rows compare
ENCODE_LINEAR = "vec3 encode(vec3 linear) { return linear; }\n"
#: the sRGB transfer function, clamped to [0, 1], for an 8-bit framebuffer (GL rounds to the
#: nearest level as it stores): what shadeline's 8-bit PNG holds
ENCODE_SRGB = """
vec3 encode(vec3 linear) {
    vec3 x = clamp(linear, 0.0, 1.0);
    return mix(12.92 * x, 1.055 * pow(x, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, x));
}
"""


def fragment_shader(encoding):
    return FRAGMENT_SHADER + encoding


def gl_uniforms(prog, camera, obj, material, light, ambient, width, height, two_sided):
    """Set the twin's uniforms from plain values (the scene's, read by whichever side):
    camera = dict(position, look_at, up, fov, near, far); obj = dict(translate, rotate,
    scale); material = dict(color, ambient, diffuse, specular, specular_color, shininess);
    light = dict(position, radiance, attenuation); ambient = the ambient light's rgb."""
    from renderer import transform
    world = transform.world_from_object(obj["translate"], obj["rotate"], obj["scale"])
    clip = (transform.clip_from_camera(camera["fov"], width / height, camera["near"],
                                       camera["far"])
            @ transform.camera_from_world(camera["position"], camera["look_at"], camera["up"])
            @ world)
    # GLSL matrices are column-major: hand over the transposes' bytes.
    prog["clip_from_object"].write(clip.T.astype("f4").tobytes())
    prog["world_from_object"].write(world.T.astype("f4").tobytes())
    prog["normal_from_object"].write(transform.normal_from_object(world).T.astype("f4").tobytes())
    for name, value in (("eye", camera["position"]), ("light_position", light["position"]),
                        ("light_radiance", light["radiance"]),
                        ("attenuation", light["attenuation"]), ("ambient", ambient),
                        ("color", material["color"]),
                        ("specular_color", material["specular_color"])):
        prog[name].value = tuple(float(x) for x in value)
    for name, key in (("ka", "ambient"), ("kd", "diffuse"), ("ks", "specular"),
                      ("shininess", "shininess")):
        prog[name].value = float(material[key])
    prog["two_sided"].value = bool(two_sided)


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
        return (f"no headless EGL context ({type(e).__name__}: {e}); on Debian install "
                "libegl1 libegl-mesa0 libgl1-mesa-dri")
    return None if info else "no GL info"
