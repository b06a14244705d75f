"""`shadeline study`: what accuracy costs in time.

A study renders every combination of a few varied scene keys (the dotted paths `--set`
takes), times each render, and measures it against a reference image:

- reference "analytic": `reference.render_analytic`, the exact ray-cast image of a scene of
  spheres and planes (float64, exact normals), which every polygonal render converges to;
- reference "converged": the same scene rendered with the most accurate settings this
  renderer has: Phong shading on every object, perspective-correct interpolation, finer
  tessellation of every primitive (`converged_params`), and supersampling;
- reference "spectral": the same scene, everything as rendered but `render.wavelengths` =
  SPECTRAL_REFERENCE_BANDS (256: converged, docs/ACCURACY.md), the reference of a study
  that varies the band count (auto picks it then);
- a file: an EXR or PNG the user supplies (PNG decoded from sRGB to linear).

A study with spectral renders (wavelengths > 3, in a combination or the reference) also
measures CIEDE2000 (metrics.delta_e2000: mean, 95th percentile, largest).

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

This module measures; study_report.py writes what was measured (JSON, CSV, the table, the
plots, the images).
"""
from dataclasses import dataclass, field, replace
import dataclasses
import itertools
import json
import math
import os
import statistics
import time
from types import MappingProxyType

import numpy as np

from . import metrics
from .errors import ShadelineError
from .scene_file import parse_value

REFERENCE_KINDS = ("analytic", "converged", "spectral")
#: the band count of the spectral reference
SPECTRAL_REFERENCE_BANDS = 256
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
        if self.kind == "spectral":
            ref_scene = replace(scene, render=replace(
                scene.render, samples=samples, wavelengths=SPECTRAL_REFERENCE_BANDS))
        else:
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


def choose_reference(spec, scenes, varied_keys=()):
    """The reference kind for `spec` ("auto", "analytic", "converged", "spectral" or a file
    path); auto: spectral for a study of render.wavelengths, else analytic where it can
    draw every scene, else converged."""
    from .reference import analytic_problem
    if spec in (None, "", "auto"):
        if "render.wavelengths" in varied_keys:
            return "spectral"
        return "analytic" if all(analytic_problem(s) is None for s in scenes) else "converged"
    if spec == "spectral":
        return "spectral"
    if spec == "analytic":
        for s in scenes:
            problem = analytic_problem(s)
            if problem is not None:
                raise problem
        return "analytic"
    if spec == "converged":
        return "converged"
    if not os.path.isfile(spec):
        raise StudyError(f"--reference {spec}: expected analytic, converged, spectral or an "
                         "image file (no such file)")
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
    kind = choose_reference(reference, only, [k for k, _ in varies])
    colour_difference = kind == "spectral" or any(s.render.wavelengths > 3 for s in only)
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
        errors = metrics.compare(result.rgba, ref_image, has_alpha, colour_difference)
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


__all__ = ["StudyError", "parse_vary", "parse_varies", "combinations", "run_study",
           "Reference", "normalized_scene", "converged_params"]
