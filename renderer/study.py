"""`shadeline study`: what accuracy costs in time.

A study renders every combination of a few varied scene keys (the dotted paths `--set`
takes), times each render, and measures it against a reference image:

- reference "analytic": `reference.render_analytic`, the exact ray-cast image of a scene of
  spheres and planes (float64, exact normals), which every polygonal render converges to;
- reference "converged": the same scene rendered with the most accurate settings this
  renderer has: Phong shading on every object, perspective-correct interpolation, finer
  tessellation of every primitive (`converged_params`), and supersampling;
- a file: an EXR or PNG the user supplies (PNG decoded from sRGB to linear).

Samples of the reference: when the study varies `render.samples`, the reference takes many
more than the highest varied count (analytic: max(256, 4 x highest), at most 1024;
converged: max(64, highest), capped by memory), so that it stands for the pixel-area
integral; otherwise it takes each render's own samples, so that the error is the shading,
interpolation and tessellation error alone and not aliasing both images share.
`reference_samples` overrides either rule.

The reference is computed once per distinct scene after the keys that only change accuracy
(shading, samples, perspective_correct, tessellation) are normalized, so a study that varies,
say, a material's shininess gets one reference per shininess.

Timing: each combination is rendered once to warm up (compiling or loading kernels from
Numba's cache, filling the icosphere cache), then `repeat` more times; `seconds` is the
median of those warm runs of `pipeline.render` (mesh building included, image writing not);
`frame_seconds` the median of the same runs without the load stage (building and packing the
meshes: what every further image of the scene costs); `warmup_seconds` is what the first
run took beyond the fastest warm run, never below 0 (a first run inside the warm runs'
noise warms up nothing).

A varied key whose values change nothing the render uses (`render.shading` where every
object sets its own, a material no object uses) gets a warning: its rows measure one scene.

Shadow-map settings (`shadow_map_size`, `shadow_filter`, `shadow_bias`) do not matter to the
analytic reference, whose shadows are exact; the converged reference doubles the largest
shadow map the study renders.
"""
from dataclasses import dataclass, field, replace
import csv
import dataclasses
import itertools
import json
import math
import os
import platform
import statistics
import tempfile
import time
from contextlib import contextmanager
from types import MappingProxyType

import numpy as np

from . import metrics
from .errors import OutputError, ShadelineError
from .scene_file import parse_value

REFERENCE_KINDS = ("analytic", "converged")
#: the analytic reference's samples when the study varies render.samples
ANALYTIC_MIN_SAMPLES, ANALYTIC_MAX_SAMPLES = 256, 1024
CONVERGED_MIN_SAMPLES = 64
#: share of the available memory the converged reference's frame buffers may take
CONVERGED_MEMORY_SHARE = 0.5
CSV_TIMING = ("seconds", "seconds_min", "seconds_max", "warmup_seconds", "frame_seconds",
              "load_s", "geometry_s", "raster_s", "shade_s", "triangles", "pixels_shaded")
TIME_COLUMNS = {"total": "seconds", "frame": "frame_seconds"}


class StudyError(ShadelineError):
    """A study that cannot run as asked (a malformed --vary, an unusable reference)."""


# -------------------------------------------------------------------------------------------
# --vary KEY=V1,V2,...

def split_values(text):
    """'1,2,[0,1,0],"a,b"' -> ['1', '2', '[0,1,0]', '"a,b"']: commas inside brackets, braces
    and quotes do not split."""
    parts, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i].strip())
            start = i + 1
    parts.append(text[start:].strip())
    return parts


def parse_vary(text):
    """'KEY=V1,V2,...' -> (KEY, [V1, V2, ...]) (the values as text, as `--set` takes them)."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise StudyError(f"--vary {text}: expected KEY=V1,V2,... (e.g. render.samples=1,4,16)")
    parts = split_values(values)
    if any(p == "" for p in parts):
        raise StudyError(f"--vary {text}: an empty value (expected KEY=V1,V2,...)")
    return key, parts


def parse_varies(texts):
    varies = [parse_vary(t) for t in texts]
    keys = [k for k, _ in varies]
    for k in keys:
        if keys.count(k) > 1:
            raise StudyError(f"--vary {k}: the key is varied twice")
    if not varies:
        raise StudyError("at least one --vary KEY=V1,V2,... is needed")
    return varies


def combinations(varies):
    """Every combination, the first key varying slowest: a list of [(key, value), ...]."""
    keys = [k for k, _ in varies]
    return [list(zip(keys, values)) for values in itertools.product(*(v for _, v in varies))]


def label(settings):
    """'render.shading=flat objects[0].subdivisions=2' -> 'flat, subdivisions=2' (short)."""
    out = []
    for key, value in settings:
        name = key.rsplit(".", 1)[-1]
        out.append(value if name in ("shading", "highlight", "fresnel") else f"{name}={value}")
    return ", ".join(out)


# -------------------------------------------------------------------------------------------
# References

def converged_params(obj, largest):
    """The primitive parameters of the converged reference: several times finer than the
    finest the study renders (`largest`: param -> largest value in any combination)."""
    params = dict(obj.params)
    p = obj.primitive
    if p == "sphere":
        params["segments"] = max(4 * largest.get("segments", 0), 256)
        params["rings"] = max(4 * largest.get("rings", 0), 128)
    elif p == "icosphere":
        params["subdivisions"] = min(8, max(largest.get("subdivisions", 0) + 2, 7))
    elif p == "plane":
        params["divisions"] = max(4 * largest.get("divisions", 0), 64)
    elif p == "cylinder":
        params["segments"] = max(4 * largest.get("segments", 0), 512)
    elif p == "torus":
        params["segments"] = max(4 * largest.get("segments", 0), 384)
        params["rings"] = max(4 * largest.get("rings", 0), 192)
    return params


TESSELLATION_PARAMS = ("segments", "rings", "subdivisions", "divisions")


def largest_params(scenes):
    """Per object index, the largest value of each tessellation parameter over `scenes`;
    per ("light", index), the largest shadow map size."""
    out = {}
    for scene in scenes:
        for obj in scene.objects:
            mine = out.setdefault(obj.index, {})
            for k in TESSELLATION_PARAMS:
                if k in obj.params:
                    mine[k] = max(mine.get(k, 0), int(obj.params[k]))
        for i, light in enumerate(scene.lights):
            mine = out.setdefault(("light", i), {})
            size = getattr(light, "shadow_map_size", 0) or (256 if light.type == "area"
                                                             else 1024)
            mine["shadow_map_size"] = max(mine.get("shadow_map_size", 0), size)
    return out


#: shadow-map settings: irrelevant to the analytic reference (its shadows are exact)
SHADOW_MAP_KEYS = ("shadow_map_size", "shadow_filter", "shadow_bias")


def _reference_lights(scene, kind, largest):
    """The lights of the reference: the analytic one ignores shadow-map settings (so they
    are normalized away); the converged one doubles the largest map the study uses."""
    from .scene import Light
    defaults = {f.name: f.default for f in dataclasses.fields(Light)
                if f.name in SHADOW_MAP_KEYS}
    lights = []
    for i, light in enumerate(scene.lights):
        if not hasattr(light, "shadow_map_size"):
            lights.append(light)
        elif kind == "analytic":
            lights.append(replace(light, **defaults))
        elif light.shadows and light.type != "area":
            size = 2 * largest.get(("light", i), {}).get("shadow_map_size", 1024)
            lights.append(replace(light, shadow_map_size=min(size, 8192)))
        else:
            lights.append(light)
    return tuple(lights)


def normalized_scene(scene, kind, samples, largest):
    """`scene` with the keys that only change accuracy set for the reference of `kind`."""
    render = replace(scene.render, shading="phong", samples=samples, perspective_correct=True)
    objects = []
    for obj in scene.objects:
        params = obj.params
        if obj.primitive is not None:
            if kind == "converged":
                params = converged_params(obj, largest.get(obj.index, {}))
            else:                         # analytic: tessellation does not matter
                params = {k: v for k, v in obj.params.items() if k not in TESSELLATION_PARAMS}
        objects.append(replace(obj, shading=None, params=MappingProxyType(dict(params))))
    return replace(scene, render=render, objects=tuple(objects),
                   lights=_reference_lights(scene, kind, largest))


def _scene_key(scene):
    from .scene import effective_settings
    return json.dumps(effective_settings(scene), sort_keys=True, default=str)


def _largest_square_at_most(n):
    return max(1, math.isqrt(int(n))) ** 2


def reference_samples_rule(kind, scenes, varied_keys, requested=None):
    """Samples of the reference for a study (None: each render's own samples)."""
    if requested is not None:
        return _largest_square_at_most(requested)
    if "render.samples" not in varied_keys:
        return None
    highest = max(s.render.samples for s in scenes)
    if kind == "analytic":
        return _largest_square_at_most(min(ANALYTIC_MAX_SAMPLES,
                                           max(ANALYTIC_MIN_SAMPLES, 4 * highest)))
    if kind == "converged":
        return _largest_square_at_most(max(CONVERGED_MIN_SAMPLES, highest))
    return None


def _fit_memory(scene):
    """The converged scene with its samples lowered until its frame buffers fit."""
    from . import pipeline
    per_axis = pipeline.samples_per_axis(scene)
    limit = CONVERGED_MEMORY_SHARE * pipeline.available_bytes()
    while per_axis > 1:
        if (pipeline.estimate_bytes(scene) <= limit
                and max(scene.render.width, scene.render.height) * per_axis
                <= pipeline.MAX_SAMPLE_EXTENT):
            break
        per_axis -= 1
        scene = replace(scene, render=replace(scene.render, samples=per_axis * per_axis))
    return scene


@dataclass
class Reference:
    """How the references of a study are made, and the images made so far."""
    kind: str                       # "analytic", "converged" or "file"
    samples: object = None          # int, or None: each render's own samples
    path: str = None                # for "file"
    largest: dict = field(default_factory=dict)
    cache: dict = field(default_factory=dict)       # scene key -> (image, has_alpha, info)

    def describe(self):
        if self.kind == "file":
            return f"file {self.path}"
        samples = "each render's own" if self.samples is None else str(self.samples)
        return f"{self.kind} (samples: {samples})"

    def image_for(self, scene, progress=None):
        """(reference image (H, W, 4) float64, has_alpha, info dict) for one combination."""
        if self.kind == "file":
            if "file" not in self.cache:
                from .reference import read_reference_image
                t = time.perf_counter()
                image, has_alpha = read_reference_image(self.path, scene.render.width,
                                                        scene.render.height)
                self.cache["file"] = (image, has_alpha, {
                    "kind": "file", "path": self.path, "seconds": time.perf_counter() - t})
            image, has_alpha, info = self.cache["file"]
            if image.shape[:2] != (scene.render.height, scene.render.width):
                raise StudyError(f"{self.path}: the reference image is {image.shape[1]}x"
                                 f"{image.shape[0]}, a render {scene.render.width}x"
                                 f"{scene.render.height}")
            return image, has_alpha, info
        samples = self.samples if self.samples is not None else scene.render.samples
        ref_scene = normalized_scene(scene, self.kind, samples, self.largest)
        if self.kind == "converged":
            ref_scene = _fit_memory(ref_scene)
        key = _scene_key(ref_scene)
        if key not in self.cache:
            if progress:
                progress(f"reference: {self.kind}, {ref_scene.render.width}x"
                         f"{ref_scene.render.height}, {ref_scene.render.samples} samples")
            t = time.perf_counter()
            if self.kind == "analytic":
                from .reference import render_analytic
                image = render_analytic(ref_scene)
            else:
                from . import pipeline
                image = pipeline.render(ref_scene).rgba.astype(np.float64)
            info = {"kind": self.kind, "samples": ref_scene.render.samples,
                    "seconds": time.perf_counter() - t,
                    "index": len(self.cache)}
            if self.kind == "converged":
                info["params"] = {o.key_path: dict(o.params) for o in ref_scene.objects
                                  if o.primitive is not None}
            self.cache[key] = (image, True, info)
        return self.cache[key]


def choose_reference(spec, scenes):
    """The reference kind for `spec` ("auto", "analytic", "converged" or a file path)."""
    from .reference import analytic_problem
    if spec in (None, "", "auto"):
        return "analytic" if all(analytic_problem(s) is None for s in scenes) else "converged"
    if spec == "analytic":
        for s in scenes:
            problem = analytic_problem(s)
            if problem is not None:
                raise problem
        return "analytic"
    if spec == "converged":
        return "converged"
    if not os.path.isfile(spec):
        raise StudyError(f"--reference {spec}: expected analytic, converged or an image file "
                         "(no such file)")
    return "file"


# -------------------------------------------------------------------------------------------
# Running a study

def warmup_seconds(first, warm):
    """What the first run took beyond the fastest of the `warm` runs, at least 0."""
    return max(0.0, first - min(warm))


def time_render(scene, repeat, render=None, clock=time.perf_counter):
    """Render once to warm up, then `repeat` times: (timing dict, last RenderResult).
    `render` (default `pipeline.render`) and `clock` are parameters for the tests."""
    if render is None:
        from .pipeline import render
    t = clock()
    result = render(scene)
    first = clock() - t
    times, stages = [], []
    for _ in range(repeat):
        t = clock()
        result = render(scene)
        times.append(clock() - t)
        stages.append(result.stats["seconds"])
    median = statistics.median(times)
    timing = {
        "seconds": median,
        "seconds_min": min(times),
        "seconds_max": max(times),
        "warmup_seconds": warmup_seconds(first, times),
        "first_seconds": first,
        # The frame: the render without building the meshes (what every further image of
        # the same scene costs).
        "frame_seconds": statistics.median(t - s.get("load", 0.0)
                                           for t, s in zip(times, stages)),
    }
    for name in ("load", "geometry", "raster", "shade"):
        timing[f"{name}_s"] = statistics.median(s.get(name, 0.0) for s in stages)
    timing["triangles"] = result.stats["triangles"]
    timing["pixels_shaded"] = result.stats["pixels_shaded"]
    return timing, result


@dataclass
class Study:
    scene_path: str
    varies: list                    # [(key, [values])]
    reference: Reference
    repeat: int
    rows: list = field(default_factory=list)
    images: list = field(default_factory=list)          # (H, W, 4) float32 per row
    reference_images: list = field(default_factory=list)  # (H, W, 4) float64 per row
    references: list = field(default_factory=list)      # info dict per distinct reference
    warnings: list = field(default_factory=list)        # one line each, without "warning: "
    started: float = 0.0
    seconds: float = 0.0


def load_combinations(scene_path, varies, overrides=()):
    """The validated scene of every combination (all checked before anything renders)."""
    from . import pipeline
    from .scene_file import load_scene
    scenes = []
    for combo in combinations(varies):
        assignments = list(overrides) + [f"{k}={v}" for k, v in combo]
        scene = load_scene(scene_path, assignments)
        pipeline.check_resources(scene)
        scenes.append((combo, scene))
    return scenes


def rendered_settings(scene):
    """What the render of `scene` depends on, as comparable text: its effective settings
    with each object's shading resolved (so [render].shading drops out where every object
    sets its own) and only the materials some object uses."""
    from .scene import effective_settings
    settings = effective_settings(scene)
    used = {obj.material for obj in scene.objects}
    settings["materials"] = {k: v for k, v in settings["materials"].items() if k in used}
    del settings["render"]["shading"]
    for obj, entry in zip(scene.objects, settings["objects"]):
        entry["shading"] = scene.shading_of(obj)
    return json.dumps(settings, sort_keys=True, default=str)


def unchanged_key_warnings(varies, scenes):
    """A warning for each varied key (of two values or more) whose values, whatever the
    other keys are set to, all give the same rendered settings."""
    settings = [rendered_settings(scene) for _, scene in scenes]
    warnings = []
    for i, (key, values) in enumerate(varies):
        if len(set(values)) < 2:
            continue
        groups = {}
        for (combo, _), text in zip(scenes, settings):
            others = tuple(v for j, (_, v) in enumerate(combo) if j != i)
            groups.setdefault(others, set()).add(text)
        if all(len(texts) == 1 for texts in groups.values()):
            warnings.append(f"--vary {key}: no value changes what is rendered"
                            f"{_why_unchanged(key, scenes[0][1])}; its rows measure the same "
                            "scene")
    return warnings


def _why_unchanged(key, scene):
    """The likely reason a varied key changes nothing, as ' (...)', or ''."""
    if key == "render.shading" and scene.objects and all(o.shading for o in scene.objects):
        return " (every object sets its own shading)"
    if key.startswith("materials."):
        name = key.split(".")[1]
        if name not in {obj.material for obj in scene.objects}:
            return f" (no object uses materials.{name})"
    return ""


def run_study(scene_path, varies, reference="auto", repeat=3, overrides=(),
              reference_samples=None, progress=None, warn=None):
    """Render, time and measure every combination. `varies` is [(key, [value texts])];
    `progress(message)` is told what happens, `warn(message)` each warning (before anything
    renders; they are kept in Study.warnings too). Returns a Study."""
    say = progress or (lambda message: None)
    started = time.perf_counter()
    scenes = load_combinations(scene_path, varies, overrides)
    only = [s for _, s in scenes]
    kind = choose_reference(reference, only)
    ref = Reference(kind=kind, path=reference if kind == "file" else None,
                    samples=reference_samples_rule(kind, only, [k for k, _ in varies],
                                                   reference_samples),
                    largest=largest_params(only))
    study = Study(scene_path=str(scene_path), varies=varies, reference=ref, repeat=repeat,
                  started=time.time(), warnings=unchanged_key_warnings(varies, scenes))
    for warning in study.warnings:
        (warn or say)(warning)
    seen = set()
    for i, (combo, scene) in enumerate(scenes):
        ref_image, has_alpha, info = ref.image_for(scene, say)
        if id(info) not in seen:
            seen.add(id(info))
            study.references.append(info)
        say(f"[{i + 1}/{len(scenes)}] {' '.join(f'{k}={v}' for k, v in combo)}")
        timing, result = time_render(scene, repeat)
        errors = metrics.compare(result.rgba, ref_image, has_alpha)
        row = {"settings": {k: parse_value(v) for k, v in combo},
               "settings_text": {k: v for k, v in combo},
               "label": label(combo),
               "reference": info.get("index", 0),
               **timing, **errors}
        study.rows.append(row)
        study.images.append(result.rgba)
        study.reference_images.append(ref_image)
    study.seconds = time.perf_counter() - started
    return study


# -------------------------------------------------------------------------------------------
# Tables

def _machine():
    from . import jit
    import numba
    return {"python": platform.python_version(), "numpy": np.__version__,
            "numba": numba.__version__, "platform": platform.platform(),
            "cpus": os.cpu_count(), "threads": jit.get_threads(),
            "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}


def _finite_or_none(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def to_json(study):
    keys = [k for k, _ in study.varies]
    rows = []
    for row in study.rows:
        out = {"settings": row["settings"], "label": row["label"]}
        for name in CSV_TIMING + ("first_seconds",) + metrics.METRICS:
            out[name] = _finite_or_none(row[name])
        out["reference"] = row["reference"]
        rows.append(out)
    return {
        "scene": study.scene_path,
        "varied": {k: [parse_value(v) for v in values] for k, values in study.varies},
        "keys": keys,
        "repeat": study.repeat,
        "reference": {"kind": study.reference.kind, "describe": study.reference.describe(),
                      "images": study.references},
        "metrics": {"psnr": "dB, peak 1.0; null when the images are identical",
                    "rmse": "linear RGB", "max_abs": "linear RGB",
                    "rmse_interior": "linear RGB over pixels both images cover fully",
                    "silhouette_pixels": "pixels with alpha > 0 in exactly one image",
                    "coverage_error": "sum of |alpha - alpha_ref| (pixels)"},
        "seconds": "median of repeat warm runs of pipeline.render; warmup_seconds = first "
                   "run - fastest warm run, at least 0; frame_seconds = the median without "
                   "building the meshes",
        "warnings": study.warnings,
        "machine": _machine(),
        "study_seconds": study.seconds,
        "rows": rows,
    }


@contextmanager
def _atomic(path):
    """Yield a temporary name beside `path` (same extension) and rename it to `path` once
    the block is done; on any failure, or Ctrl-C, remove it and leave `path` as it was. An
    OSError is an OutputError naming `path`."""
    from .output import _temp_name
    temp = _temp_name(path)
    try:
        yield temp
        os.replace(temp, path)
    except BaseException as e:
        if os.path.exists(temp):
            os.remove(temp)
        if isinstance(e, OSError):
            raise OutputError(path, e.strerror or str(e)) from e
        raise


def check_output_folder(folder):
    """Raise OutputError unless `folder` is a folder files can be written in, or one that can
    be created. Run before the study renders. The check makes (and removes) a temporary
    folder in the nearest existing one, so it refuses wherever writing would, permission
    bits or not (root in /proc, a read-only mount)."""
    parent = os.path.abspath(folder)
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise OutputError(folder, f"{parent} is a file, not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(dir=parent, prefix=".shadeline-check-"))
    except OSError as e:
        raise OutputError(folder, f"cannot write in {parent}: {e.strerror or e}") from e


def write_json(study, path):
    with _atomic(path) as temp, open(temp, "w") as f:
        json.dump(to_json(study), f, indent=2, allow_nan=False, default=str)
        f.write("\n")


def write_csv(study, path):
    keys = [k for k, _ in study.varies]
    with _atomic(path) as temp, open(temp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(keys + list(CSV_TIMING) + list(metrics.METRICS))
        for row in study.rows:
            w.writerow([row["settings_text"][k] for k in keys]
                       + [_csv_number(row[n]) for n in CSV_TIMING + metrics.METRICS])


def _csv_number(x):
    if x is None:
        return ""
    if isinstance(x, float):
        return repr(x) if math.isfinite(x) else ("inf" if x > 0 else "-inf")
    return str(x)


def _fmt(x, kind):
    if x is None:
        return "-"
    if kind == "s":
        return f"{x * 1e3:.1f}"
    if kind == "e":
        return f"{x:.3e}"
    if kind == "db":
        return "inf" if not math.isfinite(x) else f"{x:.2f}"
    if kind == "f":
        return f"{x:.1f}"
    return str(x)


def format_table(study):
    """The study as a plain-text table, one line per combination."""
    keys = [k for k, _ in study.varies]
    columns = ([(k, None) for k in keys]
               + [("ms", "s"), ("frame ms", "s"), ("warm-up ms", "s"), ("triangles", "i"),
                  ("rmse", "e"),
                  ("rmse inside", "e"), ("max", "e"), ("psnr dB", "db"), ("silh. px", "i"),
                  ("coverage px", "f")])
    names = {"ms": "seconds", "frame ms": "frame_seconds", "warm-up ms": "warmup_seconds",
             "triangles": "triangles",
             "rmse": "rmse", "rmse inside": "rmse_interior", "max": "max_abs",
             "psnr dB": "psnr", "silh. px": "silhouette_pixels", "coverage px": "coverage_error"}
    cells = []
    for row in study.rows:
        line = [row["settings_text"][k] for k in keys]
        line += [_fmt(row[names[c]], kind) for c, kind in columns[len(keys):]]
        cells.append(line)
    header = [c for c, _ in columns]
    widths = [max(len(str(x)) for x in [h] + [line[i] for line in cells])
              for i, h in enumerate(header)]
    out = ["  ".join(h.rjust(w) for h, w in zip(header, widths))]
    out += ["  ".join(str(x).rjust(w) for x, w in zip(line, widths)) for line in cells]
    out.append(f"reference: {study.reference.describe()}; seconds: median of {study.repeat} "
               f"warm runs")
    return "\n".join(out)


# -------------------------------------------------------------------------------------------
# Plots (matplotlib is imported only here, with the Agg backend)

def pareto_front(points):
    """Indices of the points (time, error) no other point beats in both (ties kept once),
    sorted by time."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


#: where a point's label may go, in points from the point, tried in order: beside it, then
#: further off with a leader line
LABEL_OFFSETS = ([(4, 3), (4, -3), (-4, 3), (-4, -3)]
                 + [(dx, dy) for r in (11, 20, 30, 42) for dx, dy in
                    ((6, r), (6, -r), (-6, r), (-6, -r))])
LABEL_FONT_SIZE = 6.5
MARKER_HALF_POINTS = 4.0        # half the side of the box a marker keeps clear of labels


def _overlap_area(a, b):
    """The area two display boxes share (0 when they only touch)."""
    return (max(0.0, min(a.x1, b.x1) - max(a.x0, b.x0))
            * max(0.0, min(a.y1, b.y1) - max(a.y0, b.y0)))


def _place_labels(fig, ax, points, labels):
    """Label each point (data coordinates) where the label overlaps no other label, marker
    or the legend and stays inside the axes: the first free place of LABEL_OFFSETS, else the
    one that overlaps least. Run once the layout is final."""
    from matplotlib.transforms import Bbox
    renderer = fig.canvas.get_renderer()
    area = ax.get_window_extent(renderer)
    half = MARKER_HALF_POINTS * fig.dpi / 72.0
    taken = [Bbox.from_extents(x - half, y - half, x + half, y + half)
             for x, y in ax.transData.transform(points)]
    if ax.get_legend() is not None:
        taken.append(ax.get_legend().get_window_extent(renderer))
    for point, text in zip(points, labels):
        best = None
        for dx, dy in LABEL_OFFSETS:
            far = abs(dy) > 3
            label = ax.annotate(
                text, point, xytext=(dx, dy), textcoords="offset points",
                ha="left" if dx > 0 else "right", va="bottom" if dy > 0 else "top",
                fontsize=LABEL_FONT_SIZE, color="#333333",
                arrowprops=dict(arrowstyle="-", lw=0.5, color="#999999", shrinkA=0,
                                shrinkB=3) if far else None)
            box = label.get_window_extent(renderer)
            inside = _overlap_area(box, area)
            clash = (sum(_overlap_area(box, t) for t in taken)
                     + (box.width * box.height - inside))
            if best is None or clash < best[0]:
                if best is not None:
                    best[1].remove()
                best = (clash, label, box)
            else:
                label.remove()
            if clash == 0:
                break
        taken.append(best[2])


def plot_pareto(study, path, metric="rmse", timing="total"):
    """Time against error, log-log, every combination labelled (no label over another),
    the Pareto front marked. `timing` "total" plots the whole render, "frame" the render
    without mesh building."""
    plt = _pyplot()
    column = TIME_COLUMNS[timing]
    pts = [(r[column], r[metric]) for r in study.rows]
    ok = [i for i, (t, e) in enumerate(pts) if e is not None and math.isfinite(e) and e > 0
          and t > 0]
    fig, ax = plt.subplots(figsize=(7.5, 5.2), dpi=110)
    front = [ok[j] for j in pareto_front([pts[i] for i in ok])]
    ax.scatter([pts[i][0] * 1e3 for i in ok], [pts[i][1] for i in ok], s=22, color="#777777",
               label="combination", zorder=2)
    if front:
        ax.step([pts[i][0] * 1e3 for i in front], [pts[i][1] for i in front], where="post",
                color="#d62728", lw=1.2, zorder=1)
        ax.scatter([pts[i][0] * 1e3 for i in front], [pts[i][1] for i in front], s=46,
                   facecolors="none", edgecolors="#d62728", lw=1.5, zorder=3,
                   label="Pareto front")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.margins(0.12)                       # room for the labels of the outermost points
    ax.set_xlabel("render time, ms (median of warm runs)" if timing == "total" else
                  "frame time, ms (median of warm runs, mesh building excluded)")
    ax.set_ylabel(metric.replace("_", " "))
    ax.set_title(f"{os.path.basename(study.scene_path)}: {metric} against time "
                 f"(reference: {study.reference.kind})", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    # Fix the layout, then the legend where it hides fewest points, then the labels.
    fig.tight_layout()
    legend = ax.legend(fontsize=8, loc="best")
    fig.canvas.draw()
    corner = ax.transAxes.inverted().transform(legend.get_window_extent().p0)
    legend.remove()
    ax.legend(fontsize=8, loc=tuple(corner))
    _place_labels(fig, ax, [(pts[i][0] * 1e3, pts[i][1]) for i in ok],
                  [study.rows[i]["label"] for i in ok])
    with _atomic(path) as temp:
        fig.savefig(temp)
    plt.close(fig)


def _display(rgba):
    from .output import srgb_encode
    return np.clip(srgb_encode(np.clip(np.asarray(rgba, dtype=np.float64)[..., :3], 0, 1)), 0, 1)


def plot_sheet(study, path, pairs_per_row=3):
    """Each image beside its error heat map (max-channel |error|, one shared scale), the
    reference first."""
    plt = _pyplot()
    n = len(study.rows)
    maps = [metrics.error_map(img, ref) for img, ref in zip(study.images,
                                                              study.reference_images)]
    # One colour scale for every map, clipped at the 99th percentile of the largest, so
    # that a few silhouette pixels do not hide the shading error.
    vmax = max([float(np.percentile(m, 99.0)) for m in maps] + [1e-6])
    cells = n + 1
    cols = min(pairs_per_row, cells)
    rows = math.ceil(cells / cols)
    h, w = study.images[0].shape[:2]
    panel = 2.2
    # The colour bar goes under the panels, across them, so that its label always fits.
    fig, axes = plt.subplots(rows, 2 * cols, figsize=(2 * cols * panel + 0.4,
                                                      rows * (panel * h / w + 0.3) + 0.8),
                             dpi=100, squeeze=False, layout="constrained")
    for ax in axes.ravel():
        ax.axis("off")
    axes[0, 0].imshow(_display(study.reference_images[0]), interpolation="nearest")
    axes[0, 0].set_title(f"reference ({study.reference.kind})", fontsize=7)
    image = None
    for i in range(n):
        cell = i + 1
        r, c = divmod(cell, cols)
        axes[r, 2 * c].imshow(_display(study.images[i]), interpolation="nearest")
        axes[r, 2 * c].set_title(study.rows[i]["label"], fontsize=7)
        image = axes[r, 2 * c + 1].imshow(maps[i], cmap="inferno", vmin=0, vmax=vmax,
                                          interpolation="nearest")
        axes[r, 2 * c + 1].set_title(f"rmse {study.rows[i]['rmse']:.2e}", fontsize=7)
    if image is not None:
        bar = fig.colorbar(image, ax=axes.ravel().tolist(), location="bottom", shrink=0.5,
                           aspect=40, pad=0.02, extend="max")
        bar.set_label("|error| (linear, max channel; clipped at the 99th percentile)",
                      fontsize=8)
        bar.ax.tick_params(labelsize=7)
    with _atomic(path) as temp:
        fig.savefig(temp)
    plt.close(fig)


def write_images(study, folder):
    """Each image and each distinct reference as an EXR under `folder`."""
    from .output import write_image
    os.makedirs(folder, exist_ok=True)
    written = set()
    for i, (row, img, ref) in enumerate(zip(study.rows, study.images, study.reference_images)):
        write_image(os.path.join(folder, f"{i:03d}.exr"), img)
        if row["reference"] not in written:
            written.add(row["reference"])
            write_image(os.path.join(folder, f"reference-{row['reference']}.exr"),
                        ref.astype(np.float32))


def write_all(study, folder, metric="rmse", plots=True, images=False, timing="total"):
    """study.csv, study.json, pareto.png and sheet.png (and images/ when asked) in `folder`,
    each written whole or not at all; returns the paths written. A folder or file that
    cannot be written is an OutputError naming it."""
    try:
        os.makedirs(folder, exist_ok=True)
        paths = [os.path.join(folder, "study.csv"), os.path.join(folder, "study.json")]
        write_csv(study, paths[0])
        write_json(study, paths[1])
        if plots:
            paths.append(os.path.join(folder, "pareto.png"))
            plot_pareto(study, paths[-1], metric, timing)
            paths.append(os.path.join(folder, "sheet.png"))
            plot_sheet(study, paths[-1])
        if images:
            write_images(study, os.path.join(folder, "images"))
            paths.append(os.path.join(folder, "images"))
    except OSError as e:
        raise OutputError(e.filename or folder, e.strerror or str(e)) from e
    return paths


def fit_loglog(x, y):
    """Least-squares slope and intercept of log10(y) against log10(x) (positive values)."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    keep = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    if keep.sum() < 2:
        return math.nan, math.nan
    slope, intercept = np.polyfit(np.log10(x[keep]), np.log10(y[keep]), 1)
    return float(slope), float(intercept)


__all__ = ["StudyError", "parse_vary", "parse_varies", "combinations", "run_study",
           "write_all", "format_table", "plot_pareto", "plot_sheet", "fit_loglog",
           "pareto_front", "Reference", "normalized_scene", "converged_params"]
