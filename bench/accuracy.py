"""`make accuracy`: every study and measurement behind docs/ACCURACY.md.

Each study is exactly a `shadeline study` command (printed as it starts; run through the
same library function the command calls), written to docs/accuracy/NAME/ (study.csv,
study.json, pareto.png, sheet.png). The analyses that need the images themselves (the
log-log slopes, Gouraud's highlight, the Mach bands, the float32 floor, Phong against
Blinn) are computed here from those same renders and written to
docs/accuracy/NAME/analysis.json and docs/accuracy/summary.json.

    python bench/accuracy.py                  # everything (a few minutes on 2 cores)
    python bench/accuracy.py --only blinn     # one part
    python bench/accuracy.py --only anisotropy profile
"""
import argparse
import json
import math
import os
import shlex
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.insert(1, HERE)
os.chdir(ROOT)

import numpy as np  # noqa: E402

from renderer import metrics  # noqa: E402
from renderer import study as lib  # noqa: E402
from renderer import study_report as report  # noqa: E402

OUT = os.path.join("docs", "accuracy")
SCENES = os.path.join(OUT, "scenes")

ROTATIONS = [f"[0,{a:g},0]" for a in np.arange(0.0, 22.5, 2.5)]
#: the profile study's tables: its beam sampled every 30, 15, ... degrees (both angles)
PROFILE_SPACINGS = (30, 15, 10, 5, 2, 1)

STUDIES = {
    "shading": dict(scene="sphere.toml", vary=[
        "render.shading=flat,gouraud,phong", "objects[0].subdivisions=0,1,2,3,4,5,6,7,8"]),
    "highlight": dict(scene="uv_sphere.toml", vary=[
        "render.shading=flat,gouraud,phong", "objects[0].rotate=" + ",".join(ROTATIONS)]),
    "supersampling": dict(scene="sphere.toml", vary=["render.samples=1,4,16,64"],
                          set=["objects[0].subdivisions=7"], reference_samples=1024,
                          metric="coverage_error", time="frame"),
    "perspective": dict(scene="receding_plane.toml", vary=[
        "render.perspective_correct=true,false", "objects[0].divisions=1,2,4,8,16,32,64"]),
    "shadows": dict(scene="shadow.toml", vary=[
        "lights[0].shadow_map_size=256,512,1024,2048,4096", "lights[0].shadow_filter=0,1,2"]),
    "effects": dict(scene="effects.toml", vary=[
        "materials.metal.fresnel=none,schlick,dielectric,conductor"]),
    "area": dict(scene="effects.toml", vary=["lights[0].samples=1,4,16,64,256"],
                 reference="FILE"),
    "spectral": dict(scene="spectral.toml", vary=["render.wavelengths=3,4,8,16,32,64"],
                     reference="spectral", metric="delta_e2000", time="frame"),
    "anisotropy": dict(scene="aniso_sphere.toml", vary=[
        "materials.brushed.highlight=blinn,anisotropic", "render.shading=gouraud,phong",
        "objects[0].subdivisions=1,2,3,4,5,6,7"]),
    "profile": dict(scene="profile_floor.toml", vary=[
        "lights[0].profile=" + ",".join(f'"profiles/beam_{s:02d}.ies"'
                                        for s in PROFILE_SPACINGS),
        "render.shading=gouraud,phong", "objects[0].divisions=4,16,64"]),
    "reflection": dict(scene="reflection.toml", vary=[
        "materials.mirror.reflection_map_size=16,32,64,128,256,512,1024"], time="frame"),
}


def command_line(name, spec, reference=None):
    args = ["shadeline", "study", os.path.join(SCENES, spec["scene"])]
    for v in spec["vary"]:
        args += ["--vary", v]
    for s in spec.get("set", ()):
        args += ["--set", s]
    if reference or spec.get("reference"):
        args += ["--reference", reference or spec["reference"]]
    if spec.get("reference_samples"):
        args += ["--reference-samples", str(spec["reference_samples"])]
    if spec.get("metric"):
        args += ["--metric", spec["metric"]]
    if spec.get("time"):
        args += ["--time", spec["time"]]
    args += ["--repeat", str(spec.get("repeat", 3)), "-o", os.path.join(OUT, name)]
    return " ".join(shlex.quote(a) for a in args)


def run(name, reference=None):
    """Run study `name` as its `shadeline study` command does; return the Study."""
    spec = STUDIES[name]
    print(f"\n$ {command_line(name, spec, reference)}", flush=True)
    started = time.perf_counter()
    study = lib.run_study(os.path.join(SCENES, spec["scene"]),
                          lib.parse_varies(spec["vary"]),
                          reference=reference or spec.get("reference", "auto"),
                          repeat=spec.get("repeat", 3), overrides=spec.get("set", ()),
                          reference_samples=spec.get("reference_samples"),
                          progress=lambda m: print(f"  {m}", file=sys.stderr, flush=True))
    folder = os.path.join(OUT, name)
    report.write_all(study, folder, metric=spec.get("metric", "rmse"),
                  timing=spec.get("time", "total"))
    with open(os.path.join(folder, "command.txt"), "w") as f:
        f.write(command_line(name, spec, reference) + "\n")
    print(report.format_table(study))
    print(f"  ({time.perf_counter() - started:.0f} s)")
    return study


def save(name, data):
    path = os.path.join(OUT, name, "analysis.json")
    with open(path, "w") as f:
        json.dump(data, f, indent=2, allow_nan=False, default=float)
        f.write("\n")
    return data


def rows_where(study, **settings):
    out = []
    for row, img, ref in zip(study.rows, study.images, study.reference_images):
        if all(row["settings"].get(k) == v for k, v in settings.items()):
            out.append((row, img, ref))
    return out


# -------------------------------------------------------------------------------------------
# Analyses

def analyse_shading(study):
    """Log-log slopes of the error against the triangle count, per shading mode; the float32
    floor; the Mach bands of flat shading."""
    key = "objects[0].subdivisions"
    out = {"fit_range": "subdivisions 2..6", "modes": {}}
    for mode in ("flat", "gouraud", "phong"):
        sel = rows_where(study, **{"render.shading": mode})
        subs = [r["settings"][key] for r, _, _ in sel]
        faces = [20 * 4 ** s for s in subs]
        fit = [(f, r) for f, s, (r, _, _) in zip(faces, subs, sel) if 2 <= s <= 6]
        slope_all, _ = report.fit_loglog([f for f, _ in fit], [r["rmse"] for _, r in fit])
        slope_in, _ = report.fit_loglog([f for f, _ in fit], [r["rmse_interior"] for _, r in fit])
        out["modes"][mode] = {
            "faces": faces,
            "rmse": [r["rmse"] for r, _, _ in sel],
            "rmse_interior": [r["rmse_interior"] for r, _, _ in sel],
            "max_abs": [r["max_abs"] for r, _, _ in sel],
            "seconds": [r["seconds"] for r, _, _ in sel],
            "slope_rmse_per_face": slope_all,
            "slope_rmse_interior_per_face": slope_in,
            # Edge length h ~ faces^(-1/2): the order of convergence in h is -2 x slope.
            "order_in_edge_length_interior": -2 * slope_in,
        }
    for mode in ("flat", "gouraud", "phong"):
        sel = rows_where(study, **{"render.shading": mode})
        core = [core_rmse(img, ref) for _, img, ref in sel]
        m = out["modes"][mode]
        m["rmse_core"] = core
        fit = [(f, c) for f, c, s in zip(m["faces"], core, range(len(core))) if 2 <= s <= 6]
        m["slope_rmse_core_per_face"] = report.fit_loglog(*zip(*fit))[0]
        m["order_in_edge_length_core"] = -2 * m["slope_rmse_core_per_face"]
    # The floor: Phong at the finest tessellations, the float32 formula's own error, and the
    # error the rasterizer's 1/256-sample vertex snap accounts for.
    phong = out["modes"]["phong"]
    scene = os.path.join(SCENES, STUDIES["shading"]["scene"])
    out["floor"] = {
        "subdivisions": [7, 8], "rmse_interior": phong["rmse_interior"][-2:],
        "max_abs": phong["max_abs"][-2:],
        "float32_formula": float32_formula_error(scene),
        "shift_1_512_px_rmse_interior": shifted_reference_error(scene, 1 / 512),
        "shift_rms_snap_px_rmse_interior": shifted_reference_error(
            scene, math.sqrt(2.0 / 12.0) / 256),
    }
    out["mach_bands"] = mach_bands(study)
    out["vertex_normals"] = normal_deviation()
    plot_convergence(out, os.path.join(OUT, "shading", "convergence.png"))
    return save("shading", out)


def _srgb_levels(lum):
    from renderer.output import srgb_encode
    return 255.0 * srgb_encode(np.clip(lum, 0.0, 1.0))


def mach_bands(study):
    """The steps across facet edges: along each row, the jump between neighbouring pixels
    (both fully covered) beyond what the smooth reference does there, |d/dx (I - I_ref)|,
    in 8-bit sRGB levels of luminance; and the kink, |d2/dx2 (I - I_ref)|. Flat shading's
    facets show as steps, Gouraud's and Phong's as kinks at most."""
    key = "objects[0].subdivisions"
    out = {}
    for mode in ("flat", "gouraud", "phong"):
        lines = []
        for row, img, ref in rows_where(study, **{"render.shading": mode}):
            sub = row["settings"][key]
            if not 1 <= sub <= 7:
                continue
            err = _srgb_levels(metrics.luminance(img)) - _srgb_levels(metrics.luminance(ref))
            inside = (img[..., 3] >= 1) & (ref[..., 3] >= 1)
            ok1 = inside[:, 1:] & inside[:, :-1]
            ok2 = inside[:, 2:] & inside[:, 1:-1] & inside[:, :-2]
            step = np.abs(np.diff(err, axis=1))[ok1]
            kink = np.abs(np.diff(err, n=2, axis=1))[ok2]
            lines.append({"subdivisions": sub,
                          "max_step_levels": float(step.max()),
                          "p99_step_levels": float(np.percentile(step, 99)),
                          "share_steps_over_1_level": float(np.mean(step >= 1.0)),
                          "max_kink_levels": float(kink.max()),
                          "p99_kink_levels": float(np.percentile(kink, 99))})
        out[mode] = lines
    return out


def core_rmse(img, ref, share=0.7):
    """RMSE over the sphere's central disc (radius `share` of its on-screen radius), away
    from the grazing limb."""
    h, w = ref.shape[:2]
    radius = math.sqrt(np.count_nonzero(ref[..., 3] > 0.5) / math.pi)
    y, x = np.mgrid[0:h, 0:w]
    mask = np.hypot(x + 0.5 - w / 2, y + 0.5 - h / 2) < share * radius
    d = img[mask, :3] - ref[mask, :3]
    return float(np.sqrt(np.mean(d * d)))


def float32_formula_error(scene_path, overrides=()):
    """The float32 illumination kernel against the float64 formula at the same exact points
    (the analytic sphere's, one per pixel): the arithmetic's own share of the error."""
    from renderer import pipeline, shadows, variants
    from renderer import reference as ref_mod
    from renderer.effects import scene_effects
    from renderer.pack import pack_scene
    from renderer.scene_file import load_scene
    scene = load_scene(scene_path, list(overrides))
    module = variants.load(scene_effects(scene))
    packed = pack_scene(scene, pipeline.load_meshes(scene))
    eye = np.asarray(scene.camera.position, dtype=np.float64)
    d = ref_mod._camera_rays(scene, 1, 0, scene.render.height)
    sphere = ref_mod._Sphere(scene.objects[0])
    t, _ = sphere.roots(eye, d)
    hit = np.isfinite(t)
    p = eye + t[hit, None] * d[hit]
    n = sphere.normal(p)
    v = (eye - p) / np.linalg.norm(eye - p, axis=1, keepdims=True)
    material = scene.materials[scene.objects[0].material]
    ambient = tuple(scene.ambient.intensity * c for c in scene.ambient.color)
    exact = ref_mod.illuminate(n, p, v, material, scene.lights, ambient)
    row = packed.materials[list(packed.material_names).index(material.name)]
    f32 = np.float32

    def call(a, b, c):
        args = [tuple(map(f32, a)), tuple(map(f32, b)), tuple(map(f32, c)), row,
                packed.lights, packed.ambient]
        try:
            return module.illuminate(*args, *shadows.NO_MAPS)
        except TypeError:
            return module.illuminate(*args)
    got = np.array([call(a, b, c) for a, b, c in zip(n, p, v)], dtype=np.float64)
    e = got - exact
    return {"points": int(len(n)), "rmse": float(np.sqrt(np.mean(e * e))),
            "max_abs": float(np.abs(e).max())}


def shifted_reference_error(scene_path, shift_px, overrides=()):
    """How much the analytic image changes when every sample moves by `shift_px` pixels
    along x: the error a positional uncertainty of that size causes (the rasterizer snaps
    vertices to 1/256 of a sample, at most 1/512 of a pixel at one sample)."""
    from renderer import reference as ref_mod
    from renderer.scene_file import load_scene
    scene = load_scene(scene_path, list(overrides))
    base = ref_mod.render_analytic(scene)
    original = ref_mod._camera_rays
    w = scene.render.width
    cam = scene.camera

    def moved(sc, per_axis, y0, y1):
        rays = original(sc, per_axis, y0, y1)
        tan_half = math.tan(math.radians(cam.fov_y_degrees) / 2.0)
        dx = 2.0 * shift_px / w * (w / sc.render.height) * tan_half
        from renderer import transform
        rot = transform.camera_from_world(cam.position, cam.look_at, cam.up)[:3, :3]
        return rays + dx * rot[0]
    ref_mod._camera_rays = moved
    try:
        shifted = ref_mod.render_analytic(scene)
    finally:
        ref_mod._camera_rays = original
    return metrics.rmse_interior(shifted, base)


def normal_deviation():
    """How far the renderer's smooth vertex normals (the normalized mean of the adjacent face
    normals, seed step 1) lie from the icosphere's exact radial normals."""
    from renderer import mesh, primitives
    out = []
    for sub in range(2, 9):
        p, f = primitives.primitive("icosphere", {"subdivisions": sub})
        positions, faces, normals = mesh.vertex_normals(p, f, "smooth", 60.0)
        radial = positions / np.linalg.norm(positions, axis=1, keepdims=True)
        angle = np.degrees(np.arccos(np.clip(np.sum(normals * radial, axis=1), -1, 1)))
        out.append({"subdivisions": sub, "faces": int(len(faces)),
                    "rms_deg": float(np.sqrt(np.mean(angle ** 2))),
                    "max_deg": float(angle.max())})
    return out


def fresnel_check():
    """The float32 Fresnel kernel against the float64 textbook equations (complex arithmetic
    for conductors), over every angle and a grid of indices."""
    from renderer import variants
    from renderer import reference as ref_mod
    module = variants.load(["fresnel", "specular", "diffuse"])
    cos = np.linspace(0.0, 1.0, 201)
    out = {}
    grids = {"schlick": [(n, 0.0) for n in (1.1, 1.5, 2.4)],
             "dielectric": [(n, 0.0) for n in (0.67, 1.1, 1.5, 2.4)],
             "conductor": [(n, k) for n in (0.2, 0.5, 1.5, 3.0) for k in (0.0, 1.0, 3.0, 6.0)]}
    codes = {"schlick": 1, "dielectric": 2, "conductor": 3}
    for model, grid in grids.items():
        worst = 0.0
        for ior, k in grid:
            exact = ref_mod.fresnel(model, cos, ior, k)
            got = np.array([module.fresnel(codes[model], np.float32(c), np.float32(ior),
                                           np.float32(k)) for c in cos], dtype=np.float64)
            worst = max(worst, float(np.abs(got - exact).max()))
        out[model] = {"indices": grid, "max_abs_difference": worst}
    return out


def area_sampling(counts=(1, 4, 16, 64, 256)):
    """The contract's area light (a grid of point samples) against the same light sampled
    32 x 32, both drawn by the analytic reference: the sampling error alone."""
    from renderer.reference import render_analytic
    from renderer.scene_file import load_scene
    path = os.path.join(SCENES, "effects.toml")
    fine = render_analytic(load_scene(path, ["lights[0].samples=1024"]))
    out = []
    for n in counts:
        img = render_analytic(load_scene(path, [f"lights[0].samples={n}"]))
        out.append({"samples": n, "rmse": metrics.rmse(img, fine),
                    "max_abs": metrics.max_abs(img, fine)})
    return out


def plot_convergence(data, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), dpi=110)
    colours = {"flat": "#1f77b4", "gouraud": "#ff7f0e", "phong": "#2ca02c"}
    for ax, metric, title in ((axes[0], "rmse_interior", "RMSE over fully covered pixels"),
                              (axes[1], "rmse", "RMSE over the whole image")):
        for mode, m in data["modes"].items():
            slope = m["slope_rmse_interior_per_face" if metric == "rmse_interior"
                      else "slope_rmse_per_face"]
            ax.loglog(m["faces"], m[metric], "o-", color=colours[mode], ms=4,
                      label=f"{mode} (slope {slope:.2f} in 2..6)")
        ax.set_xlabel("triangles (icosphere subdivisions 0..8)")
        ax.set_ylabel(metric.replace("_", " "))
        ax.set_title(title, fontsize=9)
        ax.grid(True, which="both", alpha=0.25)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def analyse_highlight(study):
    """The highlight's peak (brightest pixel) value and position against the analytic one,
    as the sphere turns by less than one segment."""
    out = {}
    for mode in ("flat", "gouraud", "phong"):
        lines = []
        for row, img, ref in rows_where(study, **{"render.shading": mode}):
            value, (x, y) = metrics.peak(img)
            rvalue, (rx, ry) = metrics.peak(ref)
            lines.append({"rotate_y": row["settings"]["objects[0].rotate"][1],
                          "peak": value, "reference_peak": rvalue,
                          "peak_error": value - rvalue,
                          "relative_peak_error": (value - rvalue) / rvalue,
                          "position": [x, y], "reference_position": [rx, ry],
                          "position_error_px": math.hypot(x - rx, y - ry),
                          "rmse": row["rmse"]})
        errs = [line["relative_peak_error"] for line in lines]
        pos = [line["position_error_px"] for line in lines]
        out[mode] = {"rotations": lines,
                     "relative_peak_error_min": min(errs), "relative_peak_error_max": max(errs),
                     "peak_min": min(line["peak"] for line in lines),
                     "peak_max": max(line["peak"] for line in lines),
                     "position_error_px_min": min(pos), "position_error_px_max": max(pos),
                     "reference_peak": lines[0]["reference_peak"]}
    return save("highlight", out)


BLINN_SCENE = """
[render]
width = {size}
height = {size}
[camera]
position = [0.0, 0.0, 4.0]
fov = 30.0
[materials.m]
color = [0.9, 0.35, 0.2]
ambient = 0.0
diffuse = {diffuse}
specular = 1.0
shininess = {n}
highlight = "{highlight}"
[[lights]]
type = "directional"
direction = [{dx}, {dy}, {dz}]
[[objects]]
primitive = "sphere"
material = "m"
"""


def _highlight_image(highlight, n, angle, size, diffuse=0.0):
    from renderer.reference import render_analytic
    from renderer.scene_file import parse_scene
    a = math.radians(angle)
    # The light arrives from `angle` degrees off the view axis, in the XY plane.
    text = BLINN_SCENE.format(size=size, n=float(n), highlight=highlight, diffuse=diffuse,
                              dx=-math.sin(a) * math.cos(math.radians(30)),
                              dy=-math.sin(a) * math.sin(math.radians(30)), dz=-math.cos(a))
    return render_analytic(parse_scene(text))


def _sizes(img):
    """(equivalent area = sum / peak, half-maximum area), in pixels, of a highlight image."""
    lum = metrics.luminance(img)
    peak = lum.max()
    return float(lum.sum() / peak), int(np.count_nonzero(lum >= 0.5 * peak))


def analyse_blinn(size=384):
    """The Blinn exponent whose highlight is as large as Phong's of exponent n (the same
    equivalent area: integral of the highlight over its peak), found by bisection."""
    started = time.perf_counter()
    lines = []
    for angle in (0.0, 30.0, 60.0):
        for n in (8, 32, 128, 512):
            target, target_half = _sizes(_highlight_image("phong", n, angle, size))
            lo, hi = math.log(n), math.log(16 * n)
            for _ in range(22):
                mid = 0.5 * (lo + hi)
                area, _ = _sizes(_highlight_image("blinn", math.exp(mid), angle, size))
                lo, hi = (mid, hi) if area > target else (lo, mid)
            m = math.exp(0.5 * (lo + hi))
            _, half = _sizes(_highlight_image("blinn", m, angle, size))
            # How alike the two look, on the lit sphere (diffuse 0.7 under the highlight).
            p = _highlight_image("phong", n, angle, size, diffuse=0.7)
            b = _highlight_image("blinn", m, angle, size, diffuse=0.7)
            b4 = _highlight_image("blinn", 4 * n, angle, size, diffuse=0.7)
            lines.append({"light_angle_deg": angle, "phong_n": n, "blinn_m": m,
                          "ratio": m / n, "equivalent_area_px": target,
                          "half_max_area_phong_px": target_half,
                          "half_max_area_blinn_px": half,
                          "rmse_phong_vs_blinn_m": metrics.rmse(p, b),
                          "max_phong_vs_blinn_m": metrics.max_abs(p, b),
                          "rmse_phong_vs_blinn_4n": metrics.rmse(p, b4)})
            print(f"  light {angle:4.0f} deg  Phong n = {n:4d}  ->  Blinn m = {m:8.1f} "
                  f"(m/n = {m / n:.2f}); half-max area {target_half} / {half} px; "
                  f"rmse {lines[-1]['rmse_phong_vs_blinn_m']:.1e} "
                  f"(with m = 4n: {lines[-1]['rmse_phong_vs_blinn_4n']:.1e})", flush=True)
    os.makedirs(os.path.join(OUT, "blinn"), exist_ok=True)
    return save("blinn", {"image": f"{size}x{size} analytic, sphere radius 1 at distance 4, "
                                   "fov 30, directional light", "size_measure":
                          "equivalent area = sum of highlight luminance / its peak (pixels)",
                          "seconds": time.perf_counter() - started, "lines": lines})


def analyse_perspective(study):
    # The exact image's brightest channel: what the affine error is measured against.
    reference_max = float(max(ref[..., :3].max() for ref in study.reference_images))
    out = []
    for d in STUDIES["perspective"]["vary"][1].split("=")[1].split(","):
        d = int(d)
        pc = rows_where(study, **{"render.perspective_correct": True,
                                  "objects[0].divisions": d})[0][0]
        af = rows_where(study, **{"render.perspective_correct": False,
                                  "objects[0].divisions": d})[0][0]
        out.append({"divisions": d, "triangles": pc["triangles"],
                    "rmse_perspective": pc["rmse"], "rmse_affine": af["rmse"],
                    "max_perspective": pc["max_abs"], "max_affine": af["max_abs"],
                    "ms_perspective": pc["seconds"] * 1e3, "ms_affine": af["seconds"] * 1e3})
    return save("perspective", {"lines": out, "reference_max_channel": reference_max})


def below_one(rows, column):
    """The smallest band count from which `column` stays below 1 in every larger row (None
    when the last row is not below 1)."""
    found = None
    for r in reversed(rows):
        if r[column] is None or r[column] >= 1.0:
            break
        found = r["wavelengths"]
    return found


def analyse_spectral(study):
    """ΔE2000 and frame time per band count; where ΔE2000 falls below 1; the upsampling's
    round trip; the convergence plot."""
    from renderer import spectral
    from renderer import study as study_lib
    rows = []
    rgb = rows_where(study, **{"render.wavelengths": 3})[0][0]
    for r in study.rows:
        rows.append({"wavelengths": r["settings"]["render.wavelengths"],
                     **{m: r[m] for m in ("delta_e2000", "delta_e2000_p95", "delta_e2000_max",
                                          "rmse", "max_abs")},
                     "ms": r["seconds"] * 1e3, "frame_ms": r["frame_seconds"] * 1e3,
                     "frame_ratio_to_rgb": r["frame_seconds"] / rgb["frame_seconds"]})
    data = {
        "command": command_line("spectral", STUDIES["spectral"]),
        "scene": os.path.join(SCENES, STUDIES["spectral"]["scene"]),
        "reference_bands": study_lib.SPECTRAL_REFERENCE_BANDS,
        "reference_seconds": study.references[0]["seconds"],
        "rows": rows,
        "below_one": {k: below_one(rows, c) for k, c in (("mean", "delta_e2000"),
                                                         ("p95", "delta_e2000_p95"),
                                                         ("max", "delta_e2000_max"))},
        "upsampling": {
            "method": "Mallett and Yuksel 2019 (spectral primary decomposition, colour-science's "
                      "MSDS_BASIS_FUNCTIONS_sRGB_MALLETT2019), sampled at the band centres and "
                      "corrected by a 3 × 3 matrix so that every colour integrates back to itself",
            "round_trip_error_1nm": spectral.round_trip_error(),
            "correction": {str(r["wavelengths"]): spectral.correction_size(r["wavelengths"])
                           for r in rows if r["wavelengths"] > 3}},
        "dominant_wavelengths_nm": list(spectral.dominant_wavelengths()),
    }
    plot_spectral(rows, os.path.join(OUT, "spectral", "convergence.png"))
    return save("spectral", data)


def plot_spectral(rows, path):
    """ΔE2000 (mean, 95th percentile, largest) and frame time against the band count."""
    from renderer.study_report import _pyplot
    plt = _pyplot()
    n = [r["wavelengths"] for r in rows]
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    for column, label in (("delta_e2000", "mean"), ("delta_e2000_p95", "95th percentile"),
                          ("delta_e2000_max", "largest")):
        ax.plot(n, [r[column] for r in rows], "o-", label=f"ΔE00 {label}")
    ax.axhline(1.0, color="grey", lw=0.8, ls="--")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xticks(n, [str(x) for x in n])
    ax.set_xlabel("render.wavelengths (3 = RGB)")
    ax.set_ylabel("CIEDE2000 against 256 bands")
    time_axis = ax.twinx()
    time_axis.plot(n, [r["frame_ms"] for r in rows], "s:", color="black", label="frame ms")
    time_axis.set_ylabel("frame ms")
    time_axis.set_ylim(0, None)
    lines = ax.get_legend_handles_labels()
    more = time_axis.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=8, loc="upper right")
    ax.set_title("spectral.toml: colour error and time against the band count", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def area_reference(folder):
    """The effects scene with its area light sampled 32 x 32: the file reference of 'area'."""
    from renderer.output import write_image
    from renderer.reference import render_analytic
    from renderer.scene_file import load_scene
    scene = load_scene(os.path.join(SCENES, "effects.toml"), ["lights[0].samples=1024"])
    path = os.path.join(folder, "effects-area1024.exr")
    write_image(path, render_analytic(scene).astype(np.float32))
    print(f"\n$ python -c 'render_analytic(effects.toml with lights[0].samples=1024)' -> {path}")
    return path


# -------------------------------------------------------------------------------------------
# Anisotropic highlights: their error and cost against Blinn's

ANISO_KEY = "materials.brushed.highlight"
ANISO_MODES = ("gouraud", "phong")


def interleaved(scenes, repeat=7):
    """Each scene (name -> Scene) rendered once untimed (compiling or loading its variant),
    then `repeat` rounds A B C ... so the machine's drift hits all alike: name -> dict(ms,
    min_ms, max_ms, variant, effects), and name -> the last RenderResult."""
    from renderer import pipeline
    results = {name: pipeline.render(scene) for name, scene in scenes.items()}
    times = {name: [] for name in scenes}
    stages = {name: [] for name in scenes}
    for _ in range(repeat):
        for name, scene in scenes.items():
            t = time.perf_counter()
            results[name] = pipeline.render(scene)
            times[name].append(time.perf_counter() - t)
            stages[name].append(results[name].stats["seconds"])
    return ({name: {"ms": 1e3 * float(np.median(ts)), "min_ms": 1e3 * min(ts),
                    "max_ms": 1e3 * max(ts), "variant": results[name].stats["variant"],
                    "effects": results[name].stats["effects"],
                    "stage_ms": {k: 1e3 * float(np.median([st.get(k, 0.0) for st in stages[name]]))
                                 for k in ("load", "geometry", "raster", "shade")}}
             for name, ts in times.items()}, results)


def anisotropy_cost(subdivisions=(3, 6), size=512, repeat=11):
    """At two tessellations and `size` x `size` pixels, per shading mode, interleaved:
    Blinn's highlight of the mean exponent, the anisotropic one with both exponents that
    mean (no effect: the same variant and, the contract says, the same image) and the
    anisotropic one of the study."""
    from renderer.scene_file import load_scene
    path = os.path.join(SCENES, STUDIES["anisotropy"]["scene"])
    out = {"size": size, "repeat": repeat, "cases": []}
    for mode, sub in ((m, s) for s in subdivisions for m in ANISO_MODES):
        common = [f"objects[0].subdivisions={sub}", f'render.shading="{mode}"',
                  f"render.width={size}", f"render.height={size}"]
        scenes = {"blinn": load_scene(path, common + [f'{ANISO_KEY}="blinn"']),
                  "equal": load_scene(path, common + ["materials.brushed.shininess_u=210.0",
                                                      "materials.brushed.shininess_v=210.0"]),
                  "anisotropic": load_scene(path, common)}
        timing, results = interleaved(scenes, repeat)
        same = results["equal"].rgba.tobytes() == results["blinn"].rgba.tobytes()
        case = {"shading": mode, "subdivisions": sub,
                "triangles": results["blinn"].stats["triangles"], **timing,
                "equal_is_blinn_bytes": same,
                "equal_same_variant": timing["equal"]["variant"] == timing["blinn"]["variant"],
                "ratio_anisotropic": timing["anisotropic"]["ms"] / timing["blinn"]["ms"],
                "ratio_equal": timing["equal"]["ms"] / timing["blinn"]["ms"]}
        out["cases"].append(case)
        print(f"  {mode:8s} sub {sub}: blinn {timing['blinn']['ms']:.1f} ms, "
              f"equal {timing['equal']['ms']:.1f} ms ({'same bytes' if same else 'DIFFERENT'}, "
              f"{timing['equal']['variant']}), anisotropic {timing['anisotropic']['ms']:.1f} ms "
              f"({case['ratio_anisotropic']:.2f}x, {timing['anisotropic']['variant']}); stages "
              + ", ".join(f"{k} {timing['blinn']['stage_ms'][k]:.1f} -> "
                          f"{timing['anisotropic']['stage_ms'][k]:.1f}"
                          for k in ("geometry", "raster", "shade")), flush=True)
    return out


STRETCH_SCENE = """
[render]
width = {width}
height = {width}
[camera]
position = [0.0, {h}, 0.0]
look_at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
fov = {fov}
[materials.m]
color = [0.0, 0.0, 0.0]
diffuse = 0.0
specular = 1.0
highlight = "anisotropic"
shininess_u = {n_u}
shininess_v = {n_v}
[[lights]]
type = "directional"
direction = [0.0, -1.0, 0.0]
[[objects]]
primitive = "plane"
size = 20.0
material = "m"
tangent = [1.0, 0.0, 0.0]
"""


def _half_point(profile, pixel):
    """From the centre pixel outwards, where `profile` crosses 1/2 of the peak, linearly
    between pixels, in world units."""
    k = int(np.flatnonzero(profile < 0.5)[0])
    return (k - 1 + (profile[k - 1] - 0.5) / (profile[k - 1] - profile[k])) * pixel


def highlight_stretch(h=4.0, width=241, fov=60.0, n_u=60.0, n_v=600.0):
    """A plane seen from straight above, lit from straight above (tests/test_anisotropy.py's
    closed form): the highlight's half-maximum distance along T and along B, rendered
    (Phong), exact (the analytic reference) and by the closed form cos^n(theta_H) = 1/2."""
    from renderer import pipeline
    from renderer.reference import render_analytic
    from renderer.scene_file import parse_scene
    scene = parse_scene(STRETCH_SCENE.format(width=width, h=h, fov=fov, n_u=n_u, n_v=n_v))
    image = pipeline.render(scene).rgba[..., 0].astype(np.float64)
    exact = render_analytic(scene)[..., 0]
    centre = width // 2
    pixel = 2 * h * math.tan(math.radians(fov / 2)) / width

    def closed_form(n):
        lo, hi = 0.0, 2 * h
        for _ in range(80):
            x = (lo + hi) / 2
            v = np.array([-x, h, 0.0]) / math.hypot(x, h)
            hv = np.array([0.0, 1.0, 0.0]) + v
            hv /= np.linalg.norm(hv)
            lo, hi = (x, hi) if hv[1] ** n > 0.5 else (lo, x)
        return lo
    out = {"scene": f"plane seen from {h:g} above, {width} x {width}, fov {fov:g}, light and "
                    "eye straight above, tangent +X", "n_u": n_u, "n_v": n_v,
           "world_units_per_pixel": pixel}
    for axis, n, row in (("T", n_u, image[centre, centre:]), ("B", n_v, image[centre:, centre])):
        ref = exact[centre, centre:] if axis == "T" else exact[centre:, centre]
        out[axis] = {"closed_form": closed_form(n), "rendered": _half_point(row, pixel),
                     "exact": _half_point(ref, pixel)}
        out[axis]["rendered_error_px"] = (out[axis]["rendered"] - out[axis]["closed_form"]) / pixel
    out["stretch_closed_form"] = out["T"]["closed_form"] / out["B"]["closed_form"]
    out["stretch_rendered"] = out["T"]["rendered"] / out["B"]["rendered"]
    out["profile_T"] = image[centre, centre:].tolist()
    out["profile_B"] = image[centre:, centre].tolist()
    out["image"] = image
    return out


def analyse_anisotropy(study):
    """Per shading mode and tessellation: the anisotropic highlight's error against its exact
    image beside Blinn's (of the mean exponent) against its own, and their times; the
    interleaved cost at one tessellation (with the equal-exponent no-op); the highlight's
    stretch against the closed form; the plots."""
    started = time.perf_counter()
    key = "objects[0].subdivisions"
    out = {"scene": os.path.join(SCENES, STUDIES["anisotropy"]["scene"]),
           "exponents": {"shininess_u": 20.0, "shininess_v": 400.0, "blinn_shininess": 210.0},
           "modes": {}}
    for mode in ANISO_MODES:
        blinn = rows_where(study, **{ANISO_KEY: "blinn", "render.shading": mode})
        aniso = rows_where(study, **{ANISO_KEY: "anisotropic", "render.shading": mode})
        lines = []
        for (b, _, _), (a, _, _) in zip(blinn, aniso):
            assert b["settings"][key] == a["settings"][key]
            lines.append({"subdivisions": a["settings"][key], "triangles": a["triangles"],
                          **{f"{name}_{m}": r[m] for name, r in (("blinn", b), ("anisotropic", a))
                             for m in ("rmse_interior", "max_abs")},
                          **{f"{name}_{m}_ms": 1e3 * r[f"{m}_s" if m != "total" else "seconds"]
                             for name, r in (("blinn", b), ("anisotropic", a))
                             for m in ("total", "load", "shade")},
                          "blinn_frame_ms": 1e3 * b["frame_seconds"],
                          "anisotropic_frame_ms": 1e3 * a["frame_seconds"],
                          "time_ratio": a["seconds"] / b["seconds"],
                          "frame_ratio": a["frame_seconds"] / b["frame_seconds"]})
        out["modes"][mode] = lines
    out["cost"] = anisotropy_cost()
    stretch = highlight_stretch()
    image = stretch.pop("image")
    out["stretch"] = stretch
    out["seconds"] = time.perf_counter() - started
    plot_anisotropy(out, os.path.join(OUT, "anisotropy", "convergence.png"))
    sphere = {name: rows_where(study, **{ANISO_KEY: name, "render.shading": "phong",
                                         key: 6})[0] for name in ("blinn", "anisotropic")}
    plot_stretch(stretch, image, sphere, os.path.join(OUT, "anisotropy", "stretch.png"))
    return save("anisotropy", out)


def plot_anisotropy(data, path):
    """RMSE inside against triangles, and the time ratio anisotropic / Blinn."""
    from renderer.study_report import _pyplot
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), dpi=110)
    colours = {"gouraud": "#ff7f0e", "phong": "#2ca02c"}
    for mode, lines in data["modes"].items():
        tri = [ln["triangles"] for ln in lines]
        axes[0].loglog(tri, [ln["anisotropic_rmse_interior"] for ln in lines], "o-", ms=4,
                       color=colours[mode], label=f"{mode}, anisotropic (20, 400)")
        axes[0].loglog(tri, [ln["blinn_rmse_interior"] for ln in lines], "s--", ms=4,
                       color=colours[mode], alpha=0.6, label=f"{mode}, Blinn (210)")
        axes[1].semilogx(tri, [ln["time_ratio"] for ln in lines], "o-", ms=4,
                         color=colours[mode], label=f"{mode}: whole render")
        axes[1].semilogx(tri, [ln["frame_ratio"] for ln in lines], "s:", ms=4,
                         color=colours[mode], alpha=0.6, label=f"{mode}: frame")
    axes[0].set_xlabel("triangles drawn (icosphere subdivisions 1..7)")
    axes[0].set_ylabel("RMSE inside, against each one's exact image")
    axes[1].axhline(1.0, color="k", lw=0.8, ls="--")
    axes[1].set_xlabel("triangles drawn")
    axes[1].set_ylabel("time, anisotropic / Blinn")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.25)
        ax.legend(fontsize=7)
    fig.suptitle("aniso_sphere.toml: the anisotropic highlight against Blinn's of the mean "
                 "exponent", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_stretch(stretch, plane, sphere, path):
    """The plane's anisotropic highlight; the sphere's (Phong, subdivision 6), Blinn's of the
    mean exponent and the exact anisotropic one; the plane's highlight along T and B with the
    closed form's half-maximum points."""
    from renderer.output import srgb_encode
    from renderer.study_report import _pyplot
    plt = _pyplot()
    fig, axes = plt.subplots(1, 5, figsize=(14, 3.2), dpi=100,
                             gridspec_kw={"width_ratios": [1, 1, 1, 1, 1.6]})
    axes[0].imshow(srgb_encode(np.clip(plane, 0, 1)), cmap="gray", vmin=0, vmax=1,
                   interpolation="nearest")
    axes[0].set_title(f"plane: n_u {stretch['n_u']:g} (x), n_v {stretch['n_v']:g}", fontsize=8)
    (_, aniso, exact), (_, blinn, _) = sphere["anisotropic"], sphere["blinn"]
    for ax, img, title in ((axes[1], aniso, "sphere, anisotropic (Phong)"),
                           (axes[2], exact, "sphere, exact anisotropic"),
                           (axes[3], blinn, "sphere, Blinn of the mean")):
        ax.imshow(srgb_encode(np.clip(img[..., :3], 0, 1)), interpolation="nearest")
        ax.set_title(title, fontsize=8)
    for ax in axes[:4]:
        ax.set_xticks([])
        ax.set_yticks([])
    pixel = stretch["world_units_per_pixel"]
    for axis, colour in (("T", "#1f77b4"), ("B", "#d62728")):
        values = stretch[f"profile_{axis}"]
        x = np.arange(len(values)) * pixel
        axes[4].plot(x, values, color=colour, label=f"along {axis} (rendered)")
        axes[4].axvline(stretch[axis]["closed_form"], color=colour, ls="--", lw=0.8,
                        label=f"closed form's half maximum along {axis}")
    axes[4].axhline(0.5, color="grey", lw=0.6)
    axes[4].set_xlim(0, 2.2 * stretch["T"]["closed_form"])
    axes[4].set_xlabel("distance from the highlight's centre (world units)")
    axes[4].set_ylabel("highlight")
    axes[4].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# -------------------------------------------------------------------------------------------
# Light profiles: what a profile costs, and the table lookup against the exact one

PROFILE_FOLDER = os.path.join(SCENES, "profiles")


def beam(gamma, phi):
    """The study's luminaire, relative candela: a soft-edged beam, its edge (half its peak
    above the 5 % floor) at 25 degrees from the nadir along horizontal angle 0 and 40 across
    (horizontal angle 90), over vertical angles 0-90."""
    edge = 25.0 + 15.0 * np.sin(np.radians(phi)) ** 2
    return 0.05 + 0.95 / (1.0 + np.exp((np.asarray(gamma, dtype=np.float64) - edge) / 3.0))


class ExactBeam:
    """`beam` normalized to its peak (as a file's table is), in profile.Profile's place: the
    analytic reference evaluates it at the exact angles instead of a table."""
    constant = False

    def __init__(self):
        self.peak = float(beam(0.0, 90.0))

    def factor(self, gamma, phi):
        gamma = np.asarray(gamma, dtype=np.float64)
        return np.where((gamma >= 0.0) & (gamma <= 90.0), beam(gamma, phi) / self.peak, 0.0)


def profile_path(spacing):
    return os.path.join(PROFILE_FOLDER, f"beam_{spacing:02d}.ies")


def _ies(vertical, horizontal, candela, title):
    def wrapped(values):
        values = [f"{v:.4f}" if not float(v).is_integer() else f"{v:g}" for v in values]
        return [" ".join(values[i:i + 10]) for i in range(0, len(values), 10)]
    lines = ["IESNA:LM-63-2002", f"[TEST] {title}", "[MANUFAC] shadeline bench/accuracy.py",
             "TILT=NONE", f"1 -1 1 {len(vertical)} {len(horizontal)} 1 2 0 0 0", "1.0 1.0 0"]
    lines += wrapped(vertical) + wrapped(horizontal)
    for row in candela:
        lines += wrapped(row)
    return "\n".join(lines) + "\n"


def write_profiles():
    """The beam's tables (docs/accuracy/scenes/profiles/beam_NN.ies: vertical 0-90 and
    horizontal 0-90, quadrant-symmetric, every NN degrees; candela 1000 at the peak) and a
    constant one (constant.ies: 1000 cd everywhere, 0-180 by 0)."""
    os.makedirs(PROFILE_FOLDER, exist_ok=True)
    peak = float(beam(0.0, 90.0))
    for spacing in PROFILE_SPACINGS:
        angles = np.arange(0.0, 90.0 + spacing / 2, spacing)
        candela = [1000.0 * beam(angles, h) / peak for h in angles]
        text = _ies(angles, angles, candela, f"a soft-edged beam sampled every {spacing} "
                                              "degrees")
        with open(profile_path(spacing), "w") as f:
            f.write(text)
    with open(os.path.join(PROFILE_FOLDER, "constant.ies"), "w") as f:
        f.write(_ies([0.0, 90.0, 180.0], [0.0], [[1000.0] * 3], "a constant candela"))


def profile_lookup_error(path, count=3000, seed=13):
    """The kernel's table lookup (float32 angles, bilinear) against profile.Profile.factor
    (float64, the reference's) and the table against the beam it samples, at `count`
    directions from the light (vertical angles 0-89, any horizontal angle)."""
    from renderer.pack import pack_lights, pack_materials, pack_profiles, with_profiles
    from renderer.profile import load
    from renderer.scene import Light, Material
    from renderer.shade import illuminate
    from renderer.shadows import NO_MAPS
    light = Light(type="point", key_path="lights[0]", position=(0.0, 0.0, 0.0),
                  profile=os.path.abspath(path))
    table = pack_lights([light])
    maps, info = with_profiles(pack_profiles([light], table), *NO_MAPS)
    material = pack_materials({"m": Material(color=(1.0, 1.0, 1.0), diffuse=1.0,
                                             ambient=0.0)})[0][0]
    profile, exact = load(path), ExactBeam()
    rng = np.random.default_rng(seed)
    gamma = np.degrees(np.arccos(rng.uniform(math.cos(math.radians(89.0)), 1.0, count)))
    phi = rng.uniform(0.0, 360.0, count)
    up, front = np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    side = np.cross(front, up)
    g, p = np.radians(gamma), np.radians(phi)
    d = (np.cos(g)[:, None] * up + np.sin(g)[:, None] * (np.cos(p)[:, None] * front
                                                          + np.sin(p)[:, None] * side))
    d32 = d.astype(np.float32)
    zero = np.zeros(3, np.float32)
    got = np.array([illuminate(tuple(-x), tuple(x), tuple(-x), material, table, zero, maps,
                               info)[0] for x in d32], dtype=np.float64)
    # The float64 angles of the float32 directions, as the reference computes them.
    d64 = d32.astype(np.float64)
    d64 /= np.linalg.norm(d64, axis=1, keepdims=True)
    g64 = np.degrees(np.arctan2(np.linalg.norm(np.cross(d64, up), axis=1), d64 @ up))
    p64 = np.degrees(np.arctan2(d64 @ side, d64 @ front)) % 360.0
    want = profile.factor(g64, p64)
    return {"directions": count,
            "kernel_vs_table_max": float(np.abs(got - want).max()),
            "kernel_vs_table_rms": float(np.sqrt(np.mean((got - want) ** 2))),
            "table_vs_beam_max": float(np.abs(want - exact.factor(g64, p64)).max()),
            "table_vs_beam_rms": float(np.sqrt(np.mean((want - exact.factor(g64, p64)) ** 2)))}


def profile_cost(divisions=(16, 64), size=512, repeat=11):
    """Interleaved, per shading mode and divisions at `size` x `size` pixels: no profile,
    the constant one (no effect: the same variant, the same image) and the beam every 5
    degrees."""
    from dataclasses import replace
    from renderer.scene_file import load_scene
    path = os.path.join(SCENES, STUDIES["profile"]["scene"])
    out = {"repeat": repeat, "size": size, "cases": []}
    for mode, div in ((m, n) for n in divisions for m in ANISO_MODES):
        scene = load_scene(path, [f'render.shading="{mode}"', f"objects[0].divisions={div}",
                                  f"render.width={size}", f"render.height={size}"])
        light = scene.lights[0]
        constant = os.path.abspath(os.path.join(PROFILE_FOLDER, "constant.ies"))
        scenes = {"none": replace(scene, lights=(replace(light, profile=None),)),
                  "constant": replace(scene, lights=(replace(light, profile=constant),)),
                  "profile": scene}
        timing, results = interleaved(scenes, repeat)
        same = results["constant"].rgba.tobytes() == results["none"].rgba.tobytes()
        case = {"shading": mode, "divisions": div,
                "triangles": results["none"].stats["triangles"], **timing,
                "constant_is_none_bytes": same,
                "constant_same_variant":
                    timing["constant"]["variant"] == timing["none"]["variant"],
                "ratio_profile": timing["profile"]["ms"] / timing["none"]["ms"],
                "ratio_constant": timing["constant"]["ms"] / timing["none"]["ms"]}
        out["cases"].append(case)
        print(f"  {mode:8s} {div} div.: none {timing['none']['ms']:.1f} ms, constant "
              f"{timing['constant']['ms']:.1f} ms ({'same bytes' if same else 'DIFFERENT'}, "
              f"{timing['constant']['variant']}), profile {timing['profile']['ms']:.1f} ms "
              f"({case['ratio_profile']:.2f}x, {timing['profile']['variant']})", flush=True)
    return out


def _without_profile_errors():
    """The same floor without a profile, per shading mode and divisions, against its exact
    image: the interpolation error the profile's comes on top of."""
    from dataclasses import replace
    from renderer import pipeline
    from renderer.reference import render_analytic
    from renderer.scene_file import load_scene
    path = os.path.join(SCENES, STUDIES["profile"]["scene"])
    base = load_scene(path)
    exact = render_analytic(replace(base, lights=(replace(base.lights[0], profile=None),)))
    out = {}
    for mode in ANISO_MODES:
        for divisions in (4, 16, 64):
            scene = load_scene(path, [f'render.shading="{mode}"',
                                      f"objects[0].divisions={divisions}"])
            scene = replace(scene, lights=(replace(scene.lights[0], profile=None),))
            img = pipeline.render(scene).rgba
            out.setdefault(mode, {})[str(divisions)] = {
                "rmse_interior": metrics.rmse_interior(img, exact),
                "max_abs": metrics.max_abs(img, exact)}
    return out


def _table_against_beam():
    """The analytic image with each table against the analytic image with the exact beam:
    what sampling the beam every N degrees loses, before any rendering."""
    from renderer import profile as profile_module
    from renderer.reference import render_analytic
    from renderer.scene_file import load_scene
    path = os.path.join(SCENES, STUDIES["profile"]["scene"])
    scene = load_scene(path)
    original = profile_module.load
    profile_module.load = lambda _path: ExactBeam()
    try:
        exact = render_analytic(scene)
    finally:
        profile_module.load = original
    out = {}
    for spacing in PROFILE_SPACINGS:
        rel = os.path.relpath(profile_path(spacing), SCENES)
        img = render_analytic(load_scene(path, [f'lights[0].profile="{rel}"']))
        out[str(spacing)] = {"rmse_interior": metrics.rmse_interior(img, exact),
                             "max_abs": metrics.max_abs(img, exact)}
    return out


def analyse_profile(study):
    """Per table, shading mode and divisions: the error against the exact image of the same
    table and the time; the floor without a profile; the kernel's lookup against the
    table's exact bilinear value and the table against the beam; the interleaved cost
    (with the constant no-op); the plot."""
    started = time.perf_counter()
    key_profile, key_div = "lights[0].profile", "objects[0].divisions"
    rows = []
    for r in study.rows:
        spacing = int(os.path.basename(r["settings"][key_profile])[5:7])
        rows.append({"spacing_deg": spacing, "angles": 90 // spacing + 1,
                     "shading": r["settings"]["render.shading"],
                     "divisions": r["settings"][key_div], "triangles": r["triangles"],
                     "rmse_interior": r["rmse_interior"], "max_abs": r["max_abs"],
                     "ms": 1e3 * r["seconds"], "frame_ms": 1e3 * r["frame_seconds"],
                     "shade_ms": 1e3 * r["shade_s"]})
    out = {"scene": os.path.join(SCENES, STUDIES["profile"]["scene"]),
           "beam": "0.05 + 0.95 / (1 + exp((gamma - edge) / 3)), edge = 25 + 15 sin^2(phi) "
                   "degrees, normalized to its peak; tables every "
                   + ", ".join(str(s) for s in PROFILE_SPACINGS) + " degrees",
           "rows": rows,
           "without_profile": _without_profile_errors(),
           "table_vs_beam_image": _table_against_beam(),
           "lookup": {str(s): profile_lookup_error(profile_path(s)) for s in PROFILE_SPACINGS},
           "cost": profile_cost(),
           # at the study's own size and divisions, for the plot's no-profile lines
           "cost_at_study_size": {c["shading"]: c for c in profile_cost(
               divisions=(16,), size=256, repeat=7)["cases"]}}
    for s, lk in out["lookup"].items():
        print(f"  every {s:>2} degrees: kernel vs table max {lk['kernel_vs_table_max']:.1e}, "
              f"table vs beam max {lk['table_vs_beam_max']:.1e}", flush=True)
    out["seconds"] = time.perf_counter() - started
    plot_profile(out, os.path.join(OUT, "profile", "convergence.png"))
    return save("profile", out)


def plot_profile(data, path):
    """RMSE inside against the table's spacing (per shading mode at 64 divisions, the table
    against the exact beam, the floor without a profile), and the frame time."""
    from renderer.study_report import _pyplot
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), dpi=110)
    colours = {"gouraud": "#ff7f0e", "phong": "#2ca02c"}
    spacings = list(PROFILE_SPACINGS)
    for mode in ANISO_MODES:
        for divisions, style in ((4, ":"), (64, "-")):
            sel = sorted((r for r in data["rows"] if r["shading"] == mode
                          and r["divisions"] == divisions), key=lambda r: -r["spacing_deg"])
            axes[0].loglog([r["spacing_deg"] for r in sel], [r["rmse_interior"] for r in sel],
                           "o" + style, ms=4, color=colours[mode],
                           label=f"{mode}, {divisions} divisions, against its table's exact")
        sel = sorted((r for r in data["rows"] if r["shading"] == mode and r["divisions"] == 16),
                     key=lambda r: -r["spacing_deg"])
        axes[1].semilogx([r["angles"] ** 2 for r in sel], [r["frame_ms"] for r in sel], "o-",
                         ms=4, color=colours[mode], label=f"{mode}, 16 divisions")
        axes[1].axhline(data["cost_at_study_size"][mode]["none"]["ms"], color=colours[mode],
                        ls="--", lw=0.8, label=f"{mode}, no profile (interleaved)")
    t = data["table_vs_beam_image"]
    axes[0].loglog(spacings, [t[str(s)]["rmse_interior"] for s in spacings], "k^-", ms=4,
                   label="the table against the beam (exact images)")
    axes[0].invert_xaxis()
    axes[0].set_xlabel("table spacing (degrees, vertical and horizontal)")
    axes[0].set_ylabel("RMSE inside")
    axes[1].set_xlabel("candela values in the table")
    axes[1].set_ylabel("frame ms")
    axes[1].set_ylim(0, None)
    axes[0].legend(fontsize=7, loc="lower left", bbox_to_anchor=(0.0, 0.12))
    axes[1].legend(fontsize=7)
    for ax in axes:
        ax.grid(True, which="both", alpha=0.25)
    fig.suptitle("profile_floor.toml: a profiled point light over a floor", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# -------------------------------------------------------------------------------------------
# Motion: the highlight of a turning low-polygon sphere, frame by frame

MOTION_SCENE = os.path.join(SCENES, "turning_sphere.toml")
#: segments of the UV sphere (rings: half as many); frames 1..13 turn it by one segment
MOTION_SEGMENTS = (8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256, 384, 512)
MOTION_STRIP_SEGMENTS = 16
MOTION_MODES = ("flat", "gouraud", "phong")
FLICKER_LIMIT = 1.0 / 255.0


def motion_overrides(segments):
    """The turning sphere with `segments` segments, its track turning it by one of them."""
    return [f"objects[0].segments={segments}", f"objects[0].rings={segments // 2}",
            f"animation.tracks[0].values=[[0.0, 0.0, 0.0], [0.0, {360.0 / segments!r}, 0.0]]"]


def motion_frames(segments, mode):
    """Every frame of the turning sphere (scene of each frame from its [animation], rendered
    in one process as `shadeline render` renders a sequence): linear RGBA images."""
    from renderer import render_file
    from renderer.scene_file import read_scene
    source = read_scene(MOTION_SCENE, motion_overrides(segments))
    images = []
    for frame in source.frames:
        scene = render_file.with_shading(source.scene(frame), mode)
        images.append(render_file.render_image(scene, render_file.ImageOptions()).rgba.copy())
    return images


def _display_levels(linear):
    """Linear intensity in 8-bit sRGB levels (0..255)."""
    return _srgb_levels(np.asarray(linear, dtype=np.float64))


def flicker_of(images, exact_peak):
    """The highlight's peak (brightest pixel's luminance) and its position per frame, their
    frame-to-frame changes, and the image's own change between frames."""
    peaks = [metrics.peak(img) for img in images]
    values = [v for v, _ in peaks]
    steps = [abs(b - a) for a, b in zip(values, values[1:])]
    jumps = [math.hypot(pb[0] - pa[0], pb[1] - pa[1])
             for (_, pa), (_, pb) in zip(peaks, peaks[1:])]
    levels = _display_levels(values)
    changes = [float(np.sqrt(np.mean((b[..., :3] - a[..., :3]) ** 2)))
               for a, b in zip(images, images[1:])]
    return {"peak": values, "position": [list(p) for _, p in peaks],
            "peak_min": min(values), "peak_max": max(values),
            "peak_error_min": min(values) - exact_peak, "peak_error_max": max(values) - exact_peak,
            "flicker": max(steps), "flicker_mean": float(np.mean(steps)),
            "flicker_levels": float(max(abs(b - a) for a, b in zip(levels, levels[1:]))),
            "position_jump_max_px": max(jumps), "image_change_rmse_max": max(changes)}


def analyse_motion():
    """Flat, Gouraud and Phong on the turning sphere: per frame the peak highlight and its
    position against the exact sphere's (which the turn does not change), the flicker (the
    largest change of the peak from one frame to the next) against the facet count, the
    facet count where Gouraud's flicker falls below 1/255, and a strip of frames."""
    from renderer import primitives
    from renderer.reference import render_analytic
    from renderer.scene_file import load_scene
    started = time.perf_counter()
    folder = os.path.join(OUT, "motion")
    os.makedirs(folder, exist_ok=True)
    exact = [render_analytic(load_scene(MOTION_SCENE, motion_overrides(16), frame=f))
             for f in (1, 7)]
    exact_peak, exact_position = metrics.peak(exact[0])
    out = {"scene": MOTION_SCENE, "frames": "1-13 (one segment of turn)",
           "exact": {"peak": exact_peak, "position": list(exact_position),
                     "frames_1_and_7_differ_by": metrics.max_abs(exact[0], exact[1])},
           "flicker_limit": FLICKER_LIMIT, "sweep": {m: [] for m in MOTION_MODES}}
    strip = {}
    for segments in MOTION_SEGMENTS:
        faces = len(primitives.primitive("sphere", {"radius": 1.0, "segments": segments,
                                                     "rings": segments // 2})[1])
        for mode in MOTION_MODES:
            images = motion_frames(segments, mode)
            line = {"segments": segments, "rings": segments // 2, "triangles": faces,
                    **flicker_of(images, exact_peak)}
            out["sweep"][mode].append(line)
            if segments == MOTION_STRIP_SEGMENTS:
                strip[mode] = images
            print(f"  {mode:8s} {segments:4d} segments ({faces:6d} triangles): flicker "
                  f"{line['flicker']:.4f} ({line['flicker_levels']:.1f} levels), peak "
                  f"{line['peak_min']:.3f}-{line['peak_max']:.3f}", flush=True)
    out["below_limit"] = {m: facets_below(out["sweep"][m], FLICKER_LIMIT) for m in MOTION_MODES}
    out["seconds"] = time.perf_counter() - started
    plot_motion_strip(strip, exact[0], exact_position,
                      os.path.join(OUT, "motion", "strip.png"))
    plot_flicker(out, os.path.join(OUT, "motion", "flicker.png"))
    return save("motion", out)


def facets_below(lines, limit):
    """The first sweep point whose flicker is below `limit` (and every finer one too), and
    the triangle count where the log-log line between it and the point before crosses it."""
    for i, line in enumerate(lines):
        if all(later["flicker"] < limit for later in lines[i:]):
            if i == 0:
                return {"segments": line["segments"], "triangles": line["triangles"],
                        "crossing_triangles": None}
            a, b = lines[i - 1], line
            t = (math.log(limit) - math.log(a["flicker"])) / (
                math.log(b["flicker"]) - math.log(a["flicker"]))
            crossing = math.exp(math.log(a["triangles"]) + t * (math.log(b["triangles"])
                                                               - math.log(a["triangles"])))
            return {"segments": b["segments"], "triangles": b["triangles"],
                    "previous_segments": a["segments"], "previous_triangles": a["triangles"],
                    "crossing_triangles": crossing}
    return None


def plot_motion_strip(strip, exact, position, path, columns=(0, 2, 4, 6, 8, 10, 12), half=40):
    """Rows flat, Gouraud, Phong and the exact sphere; columns every other frame; each a
    crop around the exact highlight."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from renderer.output import srgb_encode
    x, y = int(position[0]), int(position[1])
    rows = [(m.capitalize() if m != "gouraud" else "Gouraud", strip[m]) for m in MOTION_MODES]
    rows.append(("exact", [exact] * 13))
    fig, axes = plt.subplots(len(rows), len(columns), figsize=(1.2 * len(columns) + 0.6, 5.2),
                             dpi=100)
    for r, (name, images) in enumerate(rows):
        for c, frame in enumerate(columns):
            ax = axes[r][c]
            crop = images[frame][max(y - half, 0):y + half, max(x - half, 0):x + half, :3]
            ax.imshow(srgb_encode(np.clip(crop, 0.0, 1.0)), interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f"frame {frame + 1}", fontsize=8)
            if c == 0:
                ax.set_ylabel(name, fontsize=9)
    fig.suptitle(f"{MOTION_STRIP_SEGMENTS} segments turning by one segment (1.875° a frame): "
                 "the highlight", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_flicker(data, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    colours = {"flat": "#1f77b4", "gouraud": "#ff7f0e", "phong": "#2ca02c"}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), dpi=110)
    for mode in MOTION_MODES:
        line = next(x for x in data["sweep"][mode] if x["segments"] == MOTION_STRIP_SEGMENTS)
        axes[0].plot(range(1, 14), line["peak"], "o-", ms=3, color=colours[mode], label=mode)
        sweep = data["sweep"][mode]
        axes[1].loglog([x["triangles"] for x in sweep], [x["flicker"] for x in sweep], "o-",
                       ms=4, color=colours[mode], label=mode)
    axes[0].axhline(data["exact"]["peak"], color="k", lw=1, ls="--", label="exact sphere")
    axes[0].set_xlabel(f"frame ({MOTION_STRIP_SEGMENTS} segments, 1.875° a frame)")
    axes[0].set_ylabel("peak highlight (brightest pixel's luminance)")
    axes[0].legend(fontsize=8)
    axes[1].axhline(data["flicker_limit"], color="k", lw=1, ls="--", label="1/255")
    axes[1].set_xlabel("triangles (UV sphere, 8 to 512 segments)")
    axes[1].set_ylabel("flicker: largest frame-to-frame change of the peak")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(True, which="both", alpha=0.25)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def analyse_reflection(study):
    """The reflection study's rows, and the error over the mirror sphere alone (the pixels
    its image covers fully, a pixel in from its silhouette, against the analytic reference
    whose reflected rays are traced): mean, 95th percentile and largest, per map size."""
    import dataclasses
    from renderer import pipeline
    from renderer.reference import render_analytic
    from renderer.scene_file import load_scene
    path = os.path.join(SCENES, STUDIES["reflection"]["scene"])
    key = "materials.mirror.reflection_map_size"
    out = []
    mirror = None
    for r in sorted(study.rows, key=lambda r: r["settings"][key]):
        size = r["settings"][key]
        scene = load_scene(path, overrides=[f"{key}={size}"])
        image, want = pipeline.render(scene).rgba, render_analytic(scene)
        if mirror is None:
            alone = pipeline.render(dataclasses.replace(scene, objects=scene.objects[:1])).rgba
            full = (alone[..., 3] == 1) & (want[..., 3] == 1)
            mirror = full.copy()
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    mirror &= np.roll(np.roll(full, dy, 0), dx, 1)
        error = np.abs(image[..., :3] - want[..., :3]).max(axis=2)[mirror]
        out.append({"size": size, "ms": r["frame_seconds"] * 1e3, "rmse": r["rmse"],
                    "mirror_mean": float(error.mean()),
                    "mirror_p95": float(np.percentile(error, 95)),
                    "mirror_max": float(error.max()), "mirror_pixels": int(mirror.sum())})
    return save("reflection", {"rows": out})


PARTS = ("shading", "highlight", "supersampling", "perspective", "blinn", "shadows", "effects",
         "area", "motion", "spectral", "anisotropy", "profile", "reflection")


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", choices=PARTS, help="run only these parts")
    args = ap.parse_args()
    parts = args.only or PARTS
    summary_path = os.path.join(OUT, "summary.json")
    summary = {}
    if os.path.exists(summary_path):
        with open(summary_path) as f:
            summary = json.load(f)
    started = time.perf_counter()
    # What docs/ACCURACY.md says about the run: the machine, and per part its seconds and
    # the load average around it (the timings of a loaded machine are labelled as such).
    sys.path.insert(0, HERE)
    from common import load_average, machine_facts
    runs = summary.setdefault("runs", {})
    for kept in runs.values():          # parts measured before the commit was kept per part
        kept.setdefault("commit", summary.get("machine", {}).get("commit"))
    summary["machine"] = machine_facts()
    for part in parts:
        # The commit per part too: `--only` reruns some parts and keeps the others' figures.
        runs[part] = {"load_average_at_start": load_average(),
                      "started": time.strftime("%Y-%m-%d %H:%M:%S"),
                      "commit": summary["machine"].get("commit")}
        part_started = time.perf_counter()
        run_part(part, summary)
        runs[part].update(seconds=time.perf_counter() - part_started,
                          load_average_at_end=load_average())
    with open(summary_path, "w") as f:
        json.dump(summary, f, indent=1, allow_nan=False, default=float)
        f.write("\n")
    print(f"\nwrote {summary_path} ({time.perf_counter() - started:.0f} s)")


def run_part(part, summary):
    """Run one part of make accuracy; its figures go into `summary` under its name."""
    if part == "blinn":
        print("\n$ python bench/accuracy.py --only blinn")
        summary["blinn"] = analyse_blinn()
        return
    if part == "motion":
        print("\n$ python bench/accuracy.py --only motion")
        motion = analyse_motion()
        summary["motion"] = {   # the headline; motion/analysis.json has every frame
            "exact": motion["exact"], "below_limit": motion["below_limit"],
            "flicker": {m: {str(x["triangles"]): x["flicker"] for x in motion["sweep"][m]}
                        for m in MOTION_MODES}}
        return
    if part == "area":
        with tempfile.TemporaryDirectory() as tmp:
            study = run("area", reference=area_reference(tmp))
        summary["area"] = save("area", {
            "rows": [{"samples": r["settings"]["lights[0].samples"],
                      "ms": r["seconds"] * 1e3, "rmse": r["rmse"],
                      "max_abs": r["max_abs"]} for r in study.rows],
            "analytic_sampling_error": area_sampling()})
        return
    if part == "profile":
        write_profiles()            # the tables the study's scene and --vary name
    study = run(part)
    if part == "anisotropy":
        a = analyse_anisotropy(study)
        summary["anisotropy"] = {   # the headline; anisotropy/analysis.json has every row
            "cost": a["cost"], "stretch": {k: v for k, v in a["stretch"].items()
                                           if not k.startswith("profile_")}}
        return
    if part == "profile":
        a = analyse_profile(study)
        summary["profile"] = {"cost": a["cost"], "lookup": a["lookup"]}
        return
    if part == "shading":
        summary["shading"] = analyse_shading(study)
    elif part == "highlight":
        summary["highlight"] = analyse_highlight(study)
    elif part == "perspective":
        summary["perspective"] = analyse_perspective(study)
    elif part == "spectral":
        summary["spectral"] = analyse_spectral(study)
    elif part == "reflection":
        summary["reflection"] = analyse_reflection(study)
    elif part == "effects":
        summary["effects"] = save("effects", {
            "rows": [{**r["settings"], "ms": r["seconds"] * 1e3,
                      **{m: r[m] for m in metrics.METRICS}} for r in study.rows],
            "fresnel_formula": fresnel_check()})
    else:
        summary[part] = {"rows": [{**r["settings"], "ms": r["seconds"] * 1e3,
                                   **{m: r[m] for m in metrics.METRICS}}
                                  for r in study.rows]}


if __name__ == "__main__":
    main()
