"""`make accuracy`: every study and measurement behind docs/ACCURACY.md.

Each study is exactly a `shadeline study` command (printed as it starts; run through the
same library function the command calls), written to docs/accuracy/NAME/ (study.csv,
study.json, pareto.png, sheet.png). The analyses that need the images themselves (the
log-log slopes, Gouraud's highlight, the Mach bands, the float32 floor, Phong against
Blinn) are computed here from those same renders and written to
docs/accuracy/NAME/analysis.json and docs/accuracy/summary.json.

    python bench/accuracy.py                  # everything (a few minutes on 2 cores)
    python bench/accuracy.py --only blinn     # one part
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
         "area", "motion", "spectral", "reflection")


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
    study = run(part)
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
