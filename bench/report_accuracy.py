"""docs/ACCURACY.md's commands, tables and figures, rendered from docs/accuracy/.

    python bench/report_accuracy.py           # rewrite docs/ACCURACY.md's sections
    python bench/report_accuracy.py --check   # exit 1 where the page is not what the JSON gives

`make accuracy` (bench/accuracy.py) runs the studies and writes, per study NAME,
docs/accuracy/NAME/study.json (every row: settings, times, errors), command.txt and
analysis.json, and docs/accuracy/summary.json (the machine, each part's seconds and load
average); this renders them. A sentence that compares figures (which mode wins, by how
much) is computed here from the same rows, so it stays true when the figures change. The
section markers are `<!-- accuracy:KEY -->` (bench/sections.py: the mechanism and how to add
a section; a new study adds its part to bench/accuracy.py, a section function here and its
markers in docs/ACCURACY.md). Standard library only: the docs test imports this module.
"""
import json
import math
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

import sections as generated  # noqa: E402
from sections import count, sci, sig, spread, table  # noqa: E402

FOLDER = os.path.join(ROOT, "docs", "accuracy")
PREFIX = "accuracy"
#: the studies bench/accuracy.py runs through `shadeline study` (folders with a study.json)
STUDIES = ("shading", "highlight", "supersampling", "perspective", "shadows", "effects", "area",
           "spectral", "anisotropy", "profile", "reflection")


def _read(path):
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return f.read() if path.endswith(".txt") else json.load(f)


def load(folder=FOLDER):
    """{"summary": summary.json, NAME: {"study", "analysis", "command"}} (None where a file
    is missing)."""
    data = {"summary": _read(os.path.join(folder, "summary.json")) or {}}
    for name in (*STUDIES, "blinn", "motion"):
        data[name] = {key: _read(os.path.join(folder, name, file)) for key, file in
                      (("study", "study.json"), ("analysis", "analysis.json"),
                       ("command", "command.txt"))}
    return data


def _missing(what):
    return f"*{what}: not measured yet (no file in `docs/accuracy/`): run `make accuracy`.*"


def rows(d, name, **settings):
    """The rows of study `name` whose settings match."""
    study = d[name]["study"] or {"rows": []}
    return [r for r in study["rows"]
            if all(r["settings"].get(k) == v for k, v in settings.items())]


def ms(seconds):
    x = seconds * 1e3
    return f"{x:.0f}" if x >= 10 else f"{x:.1f}"


def minus(text):
    """A typographic minus sign."""
    return text.replace("-", "−")


def step_of(values):
    """`4× ` when every value is 4 times the one before, else ``."""
    ratios = {b / a for a, b in zip(values, values[1:]) if a}
    return f"{ratios.pop():g}× " if len(ratios) == 1 else ""


def times(a, b):
    """How many times a is b: `3.7`."""
    return sig(a / b, 2) if b else "–"


def fit_slope(xs, ys):
    """The least-squares slope of log y against log x."""
    lx, ly = [math.log(x) for x in xs], [math.log(y) for y in ys]
    mx, my = statistics.fmean(lx), statistics.fmean(ly)
    return (sum((a - mx) * (b - my) for a, b in zip(lx, ly))
            / sum((a - mx) ** 2 for a in lx))


def _load(d, part):
    run = d["summary"].get("runs", {}).get(part, {})
    return run.get("load_average_at_start"), run.get("load_average_at_end")


def timing_note(d, part, what="ms"):
    """Where the times come from and how loaded the machine was."""
    start, end = _load(d, part)
    cpus = d["summary"].get("machine", {}).get("cpus") or 1
    study = (d.get(part) or {}).get("study") or {}
    repeat = study.get("repeat", 3)
    note = (f"{what}: the median of {repeat} warm runs on the machine of the table above, "
            f"{generated.load_note(start, end)}")
    loads = [x[0] for x in (start, end) if x]
    if loads and max(loads) > cpus:
        note += (f": more runnable work than its {cpus} cores, so these times are only "
                 "indicative")
    return f"*{note}.*"


def command(d, name):
    """The study's `shadeline study` command, as bench/accuracy.py ran it."""
    text = d[name]["command"]
    if text is None:
        return _missing(f"the {name} study")
    # The area study's file reference lives in a temporary folder: show its name only.
    words = text.split()
    if "--reference" in words:
        i = words.index("--reference") + 1
        words[i] = os.path.basename(words[i])
    lines, line = [], words[0]
    for w in words[1:]:
        if w.startswith("--") and len(line) > 60:
            lines.append(line + " \\")
            line = "    " + w
        else:
            line += " " + w
    lines.append(line)
    return "```sh\n" + "\n".join(lines) + "\n```"


# -------------------------------------------------------------------------------------------
# The run

def section_run(d):
    s = d["summary"]
    runs = s.get("runs")
    if not runs:
        return _missing("The run")
    m = s.get("machine", {})
    # A part rerun alone (`--only`) records its own commit; the others keep the first run's.
    commits = [r.get("commit") or m.get("commit", "–") for r in runs.values()]
    header = ["part", "seconds", "load average (1 min), before → after", "started"]
    if len(set(commits)) > 1:
        header.append("commit")
    body = table(header,
                 [[p, f"{r['seconds']:.0f}", generated.load_note(
                     r.get("load_average_at_start"), r.get("load_average_at_end"))
                   .replace("load average ", ""), r.get("started", "–"), c][:len(header)]
                  for (p, r), c in zip(runs.items(), commits)], right_from=1, left=(2, 3, 4))
    at = (f"at commit {commits[0]}" if len(set(commits)) == 1 else
          "at the commits below")
    return (f"*Measured by `make accuracy` on {m.get('cpu_model', '–')} ({m.get('cpus', '–')} "
            f"cores; Python {m.get('python', '–')}, NumPy {m.get('numpy', '–')}, Numba "
            f"{m.get('numba', '–')}), shadeline {m.get('shadeline', '–')} {at}: "
            f"{sum(r['seconds'] for r in runs.values()) / 60:.0f} minutes in all.*\n\n" + body)


# -------------------------------------------------------------------------------------------
# Shading against tessellation

MODES = ("flat", "gouraud", "phong")
NAMES = {"flat": "flat", "gouraud": "Gouraud", "phong": "Phong"}
SUB = "objects[0].subdivisions"


def _by_sub(d, mode):
    return {r["settings"][SUB]: r for r in rows(d, "shading", **{"render.shading": mode})}


def section_shading(d):
    if d["shading"]["study"] is None:
        return _missing("the shading study")
    by = {m: _by_sub(d, m) for m in MODES}
    subs = sorted(by["phong"])
    body = table(["subdivisions", "triangles", "flat", "Gouraud", "Phong",
                  "Phong ms (frame ms)"],
                 [[s, count(20 * 4 ** s), *[sci(by[m][s]["rmse_interior"]) for m in MODES],
                   f"{ms(by['phong'][s]['seconds'])} ({ms(by['phong'][s]['frame_seconds'])})"]
                  for s in subs])
    silhouette = [by["phong"][s]["silhouette_pixels"] for s in subs]
    gone = next((s for i, s in enumerate(subs) if not any(silhouette[i:])), None)
    edge = (f"Silhouette pixels (covered in one image only): "
            f"{', '.join(count(x) for x in silhouette)} from subdivision {subs[0]} on"
            + (f", none from subdivision {gone} on." if gone is not None else "."))
    return (command(d, "shading") + "\n\n" + body + "\n\n" + edge + "\n\n"
            + timing_note(d, "shading"))


def section_slopes(d):
    a = d["shading"]["analysis"]
    if a is None:
        return _missing("the shading analysis")
    meaning = {"flat": "first order: each facet is off by its tilt, ∝ h",
               "gouraud": "second order once the facets are smaller than the highlight",
               "phong": "limited by the vertex normals, see below"}
    body = table(["mode", "slope per triangle", "order in h", "what it means"],
                 [[NAMES[m], minus(f"{a['modes'][m]['slope_rmse_interior_per_face']:.2f}"),
                   f"{a['modes'][m]['order_in_edge_length_interior']:.2f}", meaning[m]]
                  for m in MODES], right_from=1, left=(3,))
    g = a["modes"]["gouraud"]["rmse_interior"]
    # Gouraud's fall per level from subdivision 4 on
    per_level = [g[s - 1] / g[s] for s in range(5, len(g))]
    return (f"Fitted over {a['fit_range']} (`shading/analysis.json`):\n\n" + body
            + f"\n\nGouraud's error falls ÷{spread(per_level)} per level from subdivision 4 on.")


def section_phong(d):
    a = d["shading"]["analysis"]
    if a is None or d["shading"]["study"] is None:
        return _missing("the shading analysis")
    by = {m: _by_sub(d, m) for m in MODES}
    err = {m: {s: r["rmse_interior"] for s, r in by[m].items()} for m in MODES}
    subs = sorted(err["phong"])
    best = [s for s in subs if err["phong"][s] <= min(err["flat"][s], err["gouraud"][s])]
    lead = ("Phong shading is the most accurate at every tessellation"
            if len(best) == len(subs) else
            f"Phong shading is the most accurate at {len(best)} of {len(subs)} tessellations")
    ratio = [err["gouraud"][s] / err["phong"][s] for s in subs if 1 <= s <= 7]
    p3, g4 = err["phong"][3], err["gouraud"][4]
    flat_as_good = next((s for s in subs if err["flat"][s] <= p3), None)
    flat = (f"flat shading needs {count(20 * 4 ** flat_as_good)} triangles "
            f"({sci(err['flat'][flat_as_good])}) to do as well" if flat_as_good is not None
            else f"flat shading does not do as well at any tessellation studied "
                 f"({sci(err['flat'][subs[-1]])} at {count(20 * 4 ** subs[-1])})")
    normals = a["vertex_normals"]
    faces = [n["faces"] for n in normals]
    rms_order = -2 * fit_slope(faces, [n["rms_deg"] for n in normals])
    max_order = -2 * fit_slope(faces, [n["max_deg"] for n in normals])
    rms = ", ".join(f"{sig(n['rms_deg'])}° at subdivision {n['subdivisions']}"
                    for n in normals if n["subdivisions"] % 2 == 0)
    order = a["modes"]["phong"]["order_in_edge_length_interior"]
    return (f"{lead} — {spread(ratio)} times less error than Gouraud from subdivision 1 to 7 "
            f"— and at 1,280 triangles ({sci(p3)}) it "
            + ("beats" if p3 < g4 else "does not beat")
            + f" Gouraud at 5,120 ({sci(g4)}); {flat}. Its order, though, is {order:.2f}, not "
              f"2. The smooth vertex normals miss the exact radial normal by an RMS angle of "
              f"{rms}: as h^{rms_order:.1f} (the largest as h^{max_order:.1f}, "
              f"{sig(normals[0]['max_deg'])}° … {sig(normals[-1]['max_deg'])}°; "
              f"`analysis.json` \"vertex_normals\").")


def pareto_front(points):
    """Indices of the (time, error) points no other beats in both, by time (as
    renderer.study.pareto_front)."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def section_pareto(d):
    study = d["shading"]["study"]
    if study is None:
        return _missing("the shading study")
    ok = [r for r in study["rows"] if r["rmse"] and r["seconds"] > 0]
    front = [ok[i] for i in pareto_front([(r["seconds"], r["rmse"]) for r in ok])]
    # Consecutive points of one mode are one stretch of the front.
    stretches = []
    for r in front:
        mode, faces = r["settings"]["render.shading"], count(20 * 4 ** r["settings"][SUB])
        if stretches and stretches[-1][0] == mode:
            stretches[-1][1].append(faces)
        else:
            stretches.append((mode, [faces]))
    text = "; ".join(f"{NAMES[m]} at {', '.join(f)} triangles" for m, f in stretches)
    return (f"The Pareto front of `shading/pareto.png` (whole-image RMSE against the whole "
            f"render's time, on the machine above): {text}.")


# -------------------------------------------------------------------------------------------
# Gouraud's highlight

def section_highlight(d):
    a = d["highlight"]["analysis"]
    if a is None:
        return _missing("the highlight study")
    ref = a["phong"]["rotations"][0]
    x, y = ref["reference_position"]

    def pct(v):
        return f"{100 * v:+.2g} %".replace("+-", "−").replace("-", "−")
    body = table(["shading", "peak value over the turns", "peak error", "peak position error"],
                 [[NAMES[m], f"{sig(a[m]['peak_min'], 3)} – {sig(a[m]['peak_max'], 3)}",
                   f"{pct(a[m]['relative_peak_error_min'])} to "
                   f"{pct(a[m]['relative_peak_error_max'])}",
                   f"{sig(a[m]['position_error_px_min'])} – "
                   f"{sig(a[m]['position_error_px_max'])} px"] for m in MODES],
                 right_from=99)
    g = a["gouraud"]["rotations"]
    xs = [r["position"][0] for r in g]
    jumps = [(abs(xs[i + 1] - xs[i]), i) for i in range(len(xs) - 1)]
    jump, i = max(jumps)
    rise = g[i + 1]["peak"] / g[i]["peak"] - 1
    step = g[1]["rotate_y"] - g[0]["rotate_y"]
    p = a["phong"]
    return (command(d, "highlight") + "\n\n"
            f"Against the analytic peak {sig(a['phong']['reference_peak'], 4)} at pixel "
            f"({x:g}, {y:g}) (`highlight/analysis.json`), over {len(g)} turns of {step:g}°:\n\n"
            + body + "\n\n"
            f"Gouraud's brightest pixel, turn by turn: x = {', '.join(f'{v:g}' for v in xs)}; "
            f"the largest jump between two turns is {jump:g} px (from {xs[i]:g} to "
            f"{xs[i + 1]:g}), where the peak changes by {pct(rise)}. Phong's stays within "
            f"{sig(p['position_error_px_max'])} px of the analytic peak and within "
            f"{sig(100 * max(abs(p['relative_peak_error_min']), abs(p['relative_peak_error_max'])))}"
            f" % of its value, on {rows(d, 'highlight')[0]['triangles']} triangles drawn.")


def section_mach_bands(d):
    a = d["shading"]["analysis"]
    if a is None:
        return _missing("the shading analysis")
    mb = {m: {line["subdivisions"]: line for line in a["mach_bands"][m]} for m in MODES}
    subs = sorted(mb["flat"])
    body = table(["subdivisions", "flat: 99th pct. step", "flat: pairs ≥ 1 level",
                  "Gouraud: 99th pct. step", "Gouraud: 99th pct. kink", "Phong: 99th pct. kink"],
                 [[s, sig(mb["flat"][s]["p99_step_levels"], 2),
                   f"{sig(100 * mb['flat'][s]['share_steps_over_1_level'], 2)} %",
                   sig(mb["gouraud"][s]["p99_step_levels"], 2),
                   sig(mb["gouraud"][s]["p99_kink_levels"], 2),
                   sig(mb["phong"][s]["p99_kink_levels"], 2)] for s in subs])
    up_to = [s for s in subs if s <= 5]
    shares = [100 * mb["flat"][s]["share_steps_over_1_level"] for s in up_to]
    last = subs[-1]
    g_kinks = [mb["gouraud"][s]["p99_kink_levels"] for s in up_to]
    ratio4 = mb["phong"][4]["p99_kink_levels"] / mb["gouraud"][4]["p99_kink_levels"]
    ratio6 = mb["phong"][6]["p99_kink_levels"] / mb["gouraud"][6]["p99_kink_levels"]
    return (body + "\n\n"
            f"Flat shading keeps steps of a level or more at {spread(shares)} % of the "
            f"neighbouring pixel pairs up to {count(20 * 4 ** up_to[-1])} triangles, and at "
            f"{sig(100 * mb['flat'][last]['share_steps_over_1_level'])} % still at "
            f"{count(20 * 4 ** last)} (the largest step: "
            + ", ".join(f"{sig(mb['flat'][s]['max_step_levels'])} levels at subdivision {s}"
                        for s in (subs[0], 5, last))
            + f"). Gouraud's 99th-percentile kink stays at {spread(g_kinks)} levels up to "
              f"subdivision {up_to[-1]}; Phong's is {sig(ratio4)} of Gouraud's at subdivision 4 "
              f"and {sig(ratio6)} at 6.")


# -------------------------------------------------------------------------------------------
# Supersampling

def section_supersampling(d):
    rs = sorted(rows(d, "supersampling"), key=lambda r: r["settings"]["render.samples"])
    if not rs:
        return _missing("the supersampling study")
    study = d["supersampling"]["study"]
    ref = study["reference"]["images"][0].get("samples")
    body = table(["samples", "frame ms", "coverage error (px)", "silhouette px", "rmse",
                  "rmse inside", "max"],
                 [[r["settings"]["render.samples"], ms(r["frame_seconds"]),
                   sig(r["coverage_error"], 3), r["silhouette_pixels"], sci(r["rmse"]),
                   sci(r["rmse_interior"]), sig(r["max_abs"])] for r in rs])
    falls = [a["coverage_error"] / b["coverage_error"] for a, b in zip(rs, rs[1:])]
    costs = [b["frame_seconds"] / a["frame_seconds"] for a, b in zip(rs, rs[1:])]
    slope = fit_slope([r["settings"]["render.samples"] for r in rs],
                      [r["coverage_error"] for r in rs])
    first, last = rs[0], rs[-1]
    return (command(d, "supersampling") + "\n\n"
            f"Against the analytic image at {count(ref)} samples per pixel, which stands for "
            f"the pixel-area integral, on {count(first['triangles'])} triangles drawn:\n\n"
            + body + "\n\n" + timing_note(d, "supersampling", "frame ms") + "\n\n"
            f"The coverage error falls by {', '.join(sig(f) for f in falls)} for each "
            f"{step_of([r['settings']['render.samples'] for r in rs])}step of samples "
            f"(log-log slope {minus(f'{slope:.2f}')}; a regular grid sampling a smooth edge "
            f"gives n^−¾), for {', '.join(sig(c) for c in costs)} times the frame time, so "
            f"{last['settings']['render.samples']} samples buy "
            f"{sig(first['coverage_error'] / last['coverage_error'])} times less silhouette "
            f"error for {sig(last['frame_seconds'] / first['frame_seconds'])} times the frame "
            f"(the whole render, meshes built each time: {ms(first['seconds'])} → "
            f"{ms(last['seconds'])} ms).")


# -------------------------------------------------------------------------------------------
# Perspective-correct against affine

def section_perspective(d):
    a = d["perspective"]["analysis"]
    if a is None:
        return _missing("the perspective study")
    lines = a["lines"]
    pc = {r["settings"]["objects[0].divisions"]: r for r in
          rows(d, "perspective", **{"render.perspective_correct": True})}
    af = {r["settings"]["objects[0].divisions"]: r for r in
          rows(d, "perspective", **{"render.perspective_correct": False})}
    divs = sorted(pc)
    body = table(["divisions", "triangles drawn", "perspective-correct: rmse inside",
                  "affine: rmse inside", "affine: max"],
                 [[n, count(pc[n]["triangles"]), sci(pc[n]["rmse_interior"]),
                   sci(af[n]["rmse_interior"]), sig(af[n]["max_abs"], 3)] for n in divs])
    per_doubling = [af[a_]["rmse_interior"] / af[b]["rmse_interior"]
                    for a_, b in zip(divs, divs[1:]) if a_ >= 8]
    all_ms = [ln[k] for ln in lines for k in ("ms_perspective", "ms_affine")]
    whole = [pc[n]["rmse"] for n in divs]
    silhouette = sorted({pc[n]["silhouette_pixels"] for n in divs})
    return (command(d, "perspective") + "\n\n" + body + "\n\n"
            f"Perspective-correct: rmse inside {spread([pc[n]['rmse_interior'] for n in divs], sci)} "
            f"for any number of triangles. Affine is off by up to {sig(af[divs[0]]['max_abs'], 3)} "
            f"at {divs[0]} division, where the exact image's brightest channel is "
            f"{sig(a['reference_max_channel'], 3)}, and falls ÷{spread(per_doubling)} per "
            f"doubling from 8 divisions on, to {sci(af[divs[-1]]['rmse_interior'])} at "
            f"{divs[-1]} × {divs[-1]} quads. Both cost {spread(all_ms, lambda x: ms(x / 1e3))} ms here "
            f"({timing_note(d, 'perspective').strip('*.').split(': ', 1)[1]}). The whole-image "
            f"rmse of the perspective-correct rows ({spread(whole, sci)}) is "
            f"{'–'.join(str(s) for s in silhouette)} silhouette pixel(s), at the far corners, "
            f"where the 1/256-sample vertex snap decides coverage.")


# -------------------------------------------------------------------------------------------
# Phong against Blinn

def section_blinn(d):
    a = d["blinn"]["analysis"]
    if a is None:
        return _missing("the Blinn analysis")
    lines = a["lines"]
    angles = sorted({ln["light_angle_deg"] for ln in lines})
    ns = sorted({ln["phong_n"] for ln in lines})
    at = {(ln["light_angle_deg"], ln["phong_n"]): ln for ln in lines}

    def cell(ln, first):
        m = ln["blinn_m"]
        value = f"{m:.0f}" if m >= 1000 else f"{m:.1f}"
        return (f"m = {value} ({ln['ratio']:.2f} n)" if first else f"{value} ({ln['ratio']:.2f} n)")
    body = table(["light from view axis", *[f"n = {n}" for n in ns]],
                 [[f"{ang:g}°", *[cell(at[(ang, n)], i == 0 and ang == angles[0])
                                  for i, n in enumerate(ns)]] for ang in angles])
    half = [abs(ln["half_max_area_blinn_px"] - ln["half_max_area_phong_px"])
            / ln["half_max_area_phong_px"] for ln in lines]
    lit = [ln for ln in lines if ln["phong_n"] >= 32]
    best = min(lit, key=lambda ln: ln["rmse_phong_vs_blinn_m"])
    worst = max(lit, key=lambda ln: ln["rmse_phong_vs_blinn_m"])
    gain = [ln["rmse_phong_vs_blinn_4n"] / ln["rmse_phong_vs_blinn_m"] for ln in lit]
    ratios = {ang: [at[(ang, n)]["ratio"] for n in ns] for ang in angles}
    return (f"`python bench/accuracy.py --only blinn`: {a['image']}; {a['size_measure']} "
            f"(`blinn/analysis.json`):\n\n" + body + "\n\n"
            f"m / n is {spread(ratios[angles[0]])} with the light at {angles[0]:g}° and "
            f"{spread(ratios[angles[-1]])} at {angles[-1]:g}°. At the equal-size m the "
            f"half-maximum areas agree within {sig(100 * max(half))} %, and the lit sphere "
            f"(k_d 0.7) differs from Phong's by RMSE {sci(best['rmse_phong_vs_blinn_m'])} "
            f"({best['light_angle_deg']:g}°, n = {best['phong_n']}) to "
            f"{sci(worst['rmse_phong_vs_blinn_m'])} ({worst['light_angle_deg']:g}°, n = "
            f"{worst['phong_n']}): {spread(gain)} times less than with m = 4n exactly, for "
            f"n ≥ 32.")


# -------------------------------------------------------------------------------------------
# float32

def _srgb_to_linear(c):
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def section_float32(d):
    a = d["shading"]["analysis"]
    p = d["perspective"]["analysis"]
    if a is None or p is None:
        return _missing("the shading and perspective analyses")
    f = a["floor"]
    phong = {s: r for s, r in _by_sub(d, "phong").items()}
    top = max(phong)
    pc = [r["rmse_interior"] for r in rows(d, "perspective",
                                           **{"render.perspective_correct": True})]
    formula = f["float32_formula"]
    level = _srgb_to_linear(128 / 255) - _srgb_to_linear(127 / 255)
    snap = math.sqrt(2.0 / 12.0) / 256
    return (f"- the sphere at {count(20 * 4 ** top)} triangles, Phong: **RMSE inside "
            f"{sci(phong[top]['rmse_interior'])}, max {sci(phong[top]['max_abs'])}** (the end "
            f"of the Phong curve above; {sci(phong[top - 1]['rmse_interior'])} at "
            f"{count(20 * 4 ** (top - 1))});\n"
            f"- the plane, where geometry is exact: **RMSE inside {spread(pc, sci, ' to ')}** "
            f"for any division;\n"
            f"- the float32 illumination kernel itself, fed the exact float32-rounded points, "
            f"normals and view vectors of the {count(formula['points'])} sphere pixels, against "
            f"the float64 formula: **RMSE {sci(formula['rmse'])}, max "
            f"{sci(formula['max_abs'])}** — `shading/analysis.json` \"floor\".\n\n"
            f"So the floor of the error curve is not float32 arithmetic "
            f"({times(phong[top]['rmse_interior'], formula['rmse'])} times smaller) but "
            f"position: the rasterizer snaps vertices to 1/256 of a sample, moving what a "
            f"sample sees by up to 1/512 pixel. Shifting every sample of the analytic image by "
            f"1/512 pixel changes it by RMSE {sci(f['shift_1_512_px_rmse_interior'])}, by the "
            f"RMS snap offset ({sig(snap)} px) {sci(f['shift_rms_snap_px_rmse_interior'])} — "
            f"the size of the floor. Either is far below one 8-bit level (about "
            f"{sci(level, 0)} near mid-grey in linear units).")


# -------------------------------------------------------------------------------------------
# The effects

def section_fresnel(d):
    a = d["effects"]["analysis"]
    rs = rows(d, "effects")
    if a is None or not rs:
        return _missing("the effects study")
    ff = a["fresnel_formula"]
    return (command(d, "effects") + "\n\n"
            f"RMSE inside {spread([r['rmse_interior'] for r in rs], sci, ' to ')} for every "
            f"model (fog and transparency are in every row); "
            f"{'–'.join(str(s) for s in sorted({r['silhouette_pixels'] for r in rs}))} "
            f"silhouette pixel(s) of the spheres ({count(rs[0]['triangles'])} triangles drawn) "
            f"set the whole-image RMSE at {spread([r['rmse'] for r in rs], sci)}. The Fresnel "
            f"kernel itself against the textbook equations in float64 (complex arithmetic for "
            f"the conductor), indices "
            + "; ".join(f"{m} {_indices(ff[m]['indices'])}"
                        for m in ("schlick", "dielectric", "conductor"))
            + ": largest difference "
            + ", ".join(f"{sci(ff[m]['max_abs_difference'])} ({m})"
                        for m in ("schlick", "dielectric", "conductor"))
            + " (`effects/analysis.json`).")


def _indices(grid):
    """A grid of (n, k) as `0.2–3 + 0–6i`, or the list of n where k is 0."""
    ns = sorted({n for n, _ in grid})
    ks = sorted({k for _, k in grid})
    if ks == [0.0]:
        return ", ".join(f"{n:g}" for n in ns)
    return f"{ns[0]:g}–{ns[-1]:g} + {ks[0]:g}–{ks[-1]:g}i"


def section_area(d):
    a = d["area"]["analysis"]
    rs = sorted(rows(d, "area"), key=lambda r: r["settings"]["lights[0].samples"])
    if a is None or not rs:
        return _missing("the area study")
    own = [e["rmse"] for e in a["analytic_sampling_error"]]
    falls = [x / y for x, y in zip([r["rmse_interior"] for r in rs],
                                   [r["rmse_interior"] for r in rs[1:]])]
    return (command(d, "area") + "\n\n"
            f"The renderer's RMSE inside, at {', '.join(str(r['settings']['lights[0].samples']) for r in rs)} "
            f"samples: {', '.join(sci(r['rmse_interior']) for r in rs)}; the analytic "
            f"reference's own sampling error: {', '.join(sci(e) for e in own)} "
            f"(`area/analysis.json`): ÷{spread(falls[:-1] if len(falls) > 1 else falls)} per "
            f"{step_of([r['settings']['lights[0].samples'] for r in rs])}step of samples up to "
            f"{rs[-2]['settings']['lights[0].samples']}. Frame time "
            f"{ms(rs[0]['frame_seconds'])} ms at {rs[0]['settings']['lights[0].samples']} "
            f"sample, {ms(rs[-1]['frame_seconds'])} ms at "
            f"{rs[-1]['settings']['lights[0].samples']} "
            f"({timing_note(d, 'area').strip('*.').split(': ', 1)[1]}).")


def section_shadows(d):
    rs = rows(d, "shadows")
    if not rs:
        return _missing("the shadows study")
    sizes = sorted({r["settings"]["lights[0].shadow_map_size"] for r in rs})
    at = {(r["settings"]["lights[0].shadow_map_size"], r["settings"]["lights[0].shadow_filter"]):
          r for r in rs}
    body = table(["map size", "filter 0: rmse", "filter 1 (3 × 3)", "filter 2 (5 × 5)",
                  "frame ms (filter 1)"],
                 [[f"{s}" + (" (default)" if s == 1024 else ""),
                   *[sci(at[(s, k)]["rmse"]) for k in (0, 1, 2)],
                   ms(at[(s, 1)]["frame_seconds"])] for s in sizes])
    per_doubling = [at[(a, 0)]["rmse"] / at[(b, 0)]["rmse"] for a, b in zip(sizes, sizes[1:])]
    return (command(d, "shadows") + "\n\n" + body + "\n\n" + timing_note(d, "shadows",
                                                                          "frame ms") + "\n\n"
            f"The error is at the shadow's edge (max "
            + ", ".join(f"{sig(max(at[(s, k)]['max_abs'] for s in sizes))} with filter {k}"
                        for k in (0, 1, 2))
            + f": a pixel on the wrong side), falling ÷{spread(per_doubling)} for each doubling "
              f"of the unfiltered map.")


# -------------------------------------------------------------------------------------------
# In motion: the highlight of a turning sphere, frame by frame

def _motion_at(a, mode, segments):
    return next(x for x in a["sweep"][mode] if x["segments"] == segments)


def _strip_segments(a):
    """The sweep point the strip and the table show: the scene file's own tessellation."""
    return 16 if any(x["segments"] == 16 for x in a["sweep"]["gouraud"]) else \
        a["sweep"]["gouraud"][0]["segments"]


def section_motion(d):
    a = d["motion"]["analysis"]
    if a is None:
        return _missing("the motion study")
    n = _strip_segments(a)
    exact = a["exact"]["peak"]
    frames = len(_motion_at(a, "gouraud", n)["peak"])

    def pct(v):
        return f"{100 * v / exact:+.2g} %".replace("+-", "−").replace("-", "−")
    body = table([f"{n} segments, {count(_motion_at(a, 'gouraud', n)['triangles'])} triangles",
                  f"peak over the {frames} frames", f"against the exact {sig(exact, 4)}",
                  "flicker", "in 8-bit levels", "largest jump of the peak"],
                 [[NAMES[m], f"{sig(x['peak_min'], 3)} – {sig(x['peak_max'], 3)}",
                   f"{pct(x['peak_error_min'])} to {pct(x['peak_error_max'])}",
                   sig(x["flicker"], 2), sig(x["flicker_levels"], 2),
                   f"{sig(x['position_jump_max_px'], 2)} px"]
                  for m in MODES for x in [_motion_at(a, m, n)]], right_from=99)
    g, p = _motion_at(a, "gouraud", n), _motion_at(a, "phong", n)
    fine = [x["flicker"] for x in a["sweep"]["phong"] if x["triangles"] >= 9000]
    first_fine = next(x["triangles"] for x in a["sweep"]["phong"] if x["triangles"] >= 9000)
    step = 360.0 / n / (frames - 1)
    return (f"The sweep: {a['sweep']['gouraud'][0]['segments']} to "
            f"{a['sweep']['gouraud'][-1]['segments']} segments, {frames} frames each, "
            f"{sig(step, 4)}° a frame at {n} segments; the exact sphere's frames 1 and 7 differ "
            f"by {sig(a['exact']['frames_1_and_7_differ_by'])} (`motion/analysis.json`).\n\n"
            + body + "\n\n"
            f"Gouraud's peak swells by {sig(100 * (g['peak_max'] / g['peak_min'] - 1), 2)} % "
            f"as a vertex turns through the highlight and wanders "
            f"{sig(g['position_jump_max_px'], 2)} px; Phong's flicker is "
            f"{sig(p['flicker'], 2)} at {count(p['triangles'])} triangles and "
            f"{spread(fine, sci)} from {count(first_fine)} triangles on.")


def section_motion_flicker(d):
    a = d["motion"]["analysis"]
    if a is None:
        return _missing("the motion study")
    sweep = a["sweep"]["gouraud"]
    top = max(range(len(sweep)), key=lambda i: sweep[i]["flicker"])
    coarse = sweep[:top]
    falling = sweep[top:]
    slope = fit_slope([x["triangles"] for x in falling], [x["flicker"] for x in falling])
    below = a["below_limit"]
    gb = below["gouraud"]
    levels = next((x for i, x in enumerate(sweep)
                   if all(y["flicker_levels"] < 1 for y in sweep[i:])), None)
    at = next(x for x in sweep if x["triangles"] == gb["triangles"]) if gb else None
    text = (f"Gouraud's flicker is largest, {sig(sweep[top]['flicker'], 2)}, at "
            f"{count(sweep[top]['triangles'])} triangles; below that ("
            + ", ".join(f"{count(x['triangles'])}: flicker {sig(x['flicker'], 2)}, peak at "
                        f"most {sig(x['peak_max'], 2)}" for x in coarse)
            + f") the highlight is missing or partial, and from "
              f"{count(sweep[top]['triangles'])} on the flicker falls with a log-log slope of "
              f"{minus(f'{slope:.2f}')} (" + ", ".join(
                  f"{sig(x['flicker'], 2)} at {count(x['triangles'])}" for x in falling) + "). ")
    if gb is None:
        return text + "**Gouraud's flicker stays above 1/255 over the whole sweep.**"
    text += (f"**Gouraud's flicker falls below 1/255 at {count(gb['triangles'])} triangles "
             f"({gb['segments']} segments, {sig(at['flicker'], 2)})**")
    if gb.get("crossing_triangles"):
        text += (f"; between {count(gb['previous_triangles'])} and {count(gb['triangles'])} "
                 f"triangles the log-log line crosses 1/255 near "
                 f"{count(round(gb['crossing_triangles'], -3))} triangles")
    if levels is not None:
        text += (f". In an 8-bit image it is below one level from {count(levels['triangles'])} "
                 f"triangles on ({sig(levels['flicker_levels'], 2)} levels)")
    exact = a["exact"]["peak"]
    text += (f". There Gouraud's peak is {sig(-100 * at['peak_error_max'] / exact, 2)}–"
             f"{sig(-100 * at['peak_error_min'] / exact, 2)} % low; flat shading's flicker "
             + (f"falls below 1/255 at {count(below['flat']['triangles'])} triangles"
                if below["flat"] else "stays above 1/255")
             + " and Phong's " + (f"is below it from {count(below['phong']['triangles'])} "
                                  f"triangles on" if below["phong"] else "stays above it")
             + ".")
    return text
# The band count

def section_spectral(d):
    a = d["spectral"]["analysis"]
    if a is None:
        return _missing("the spectral study")
    rs = a["rows"]
    body = table(["wavelengths", "ΔE00 mean", "ΔE00 p95", "ΔE00 max", "RMSE", "frame ms",
                  "frame / RGB"],
                 [[f"{r['wavelengths']}{' (RGB)' if r['wavelengths'] == 3 else ''}",
                   sig(r["delta_e2000"]), sig(r["delta_e2000_p95"]), sig(r["delta_e2000_max"]),
                   sig(r["rmse"]), ms(r["frame_ms"] / 1e3), f"{r['frame_ratio_to_rgb']:.2f}×"]
                  for r in rs])
    below = a["below_one"]

    def bands(n):
        return "none of these" if n is None else f"{n} bands"
    rgb = next(r for r in rs if r["wavelengths"] == 3)
    worse = [r["wavelengths"] for r in rs if r["wavelengths"] > 3
             and r["delta_e2000"] > rgb["delta_e2000"]]
    against_rgb = (f"{', '.join(str(n) for n in worse)} bands do worse than RGB in the mean "
                   f"({sig(rgb['delta_e2000'])}): RGB is a different approximation from a few bands, not the limit of one"
                   if worse else "every band count does better than RGB in the mean "
                                 f"({sig(rgb['delta_e2000'])})")
    last, before = rs[-1], rs[-2]
    up = a["upsampling"]
    sizes = ", ".join(f"{sig(v)} at {k}" for k, v in up["correction"].items())
    return (command(d, "spectral") + "\n\n"
            f"Reference: the same scene in {a['reference_bands']} bands "
            f"(`spectral/analysis.json`).\n\n" + body + "\n\n"
            f"ΔE00 stays below 1 from {bands(below['mean'])} on in the mean over the covered "
            f"pixels, from {bands(below['p95'])} in the 95th percentile and from "
            f"{bands(below['max'])} in the largest pixel; {against_rgb}. From "
            f"{before['wavelengths']} to {last['wavelengths']} bands the largest pixel's "
            f"ΔE00 goes from {sig(before['delta_e2000_max'])} to "
            f"{sig(last['delta_e2000_max'])}.\n\n"
            f"Upsampling: {up['method']}; its round trip through the 1 nm integration is within "
            f"{sig(up['round_trip_error_1nm'])} of the primaries. The 3 × 3 correction that "
            f"makes it exact at N bands changes the sampled basis by {sizes} bands. With 3 "
            "wavelengths a tabulated ior is read at "
            + ", ".join(f"{w:.0f}" for w in a["dominant_wavelengths_nm"])
            + " nm (the dominant wavelengths of sRGB's red, green and blue against D65).\n\n"
            + timing_note(d, "spectral", "frame ms"))


# -------------------------------------------------------------------------------------------
# Anisotropic highlights against Blinn's

def _ms_range(x):
    """An interleaved timing as `12.3 [11.9–14.0]`."""
    return f"{sig(x['ms'], 3)} [{sig(x['min_ms'], 3)}–{sig(x['max_ms'], 3)}]"


def _same(variant, image):
    """Whether a no-op got the plain scene's variant and bytes."""
    return ("the same variant" if variant else "**another variant**") + (
        ", the same bytes" if image else ", **other bytes**")


def section_anisotropy(d):
    a = d["anisotropy"]["analysis"]
    if a is None or d["anisotropy"]["study"] is None:
        return _missing("the anisotropy study")
    e = a["exponents"]
    by = {m: {ln["subdivisions"]: ln for ln in a["modes"][m]} for m in ("gouraud", "phong")}
    subs = sorted(by["phong"])
    body = table(["subdivisions", "triangles", "Gouraud: Blinn", "Gouraud: anisotropic",
                  "Phong: Blinn", "Phong: anisotropic", "ms, Phong: Blinn → anisotropic",
                  "ms, Gouraud: Blinn → anisotropic"],
                 [[s, count(by["phong"][s]["triangles"]),
                   *[sci(by[m][s][f"{h}_rmse_interior"]) for m in ("gouraud", "phong")
                     for h in ("blinn", "anisotropic")],
                   *[f"{ms(by[m][s]['blinn_total_ms'] / 1e3)} → "
                     f"{ms(by[m][s]['anisotropic_total_ms'] / 1e3)} "
                     f"({by[m][s]['time_ratio']:.2f}×)" for m in ("phong", "gouraud")]]
                  for s in subs])
    # How the two errors compare, from the rows.
    top = subs[-1]
    worse = {m: by[m][top]["anisotropic_rmse_interior"] / by[m][top]["blinn_rmse_interior"]
             for m in ("gouraud", "phong")}
    g_over_p = (by["gouraud"][top]["anisotropic_rmse_interior"]
                / by["phong"][top]["anisotropic_rmse_interior"])
    ratios = {m: [by[m][s]["time_ratio"] for s in subs] for m in ("gouraud", "phong")}
    c = a["cost"]
    cost = table(["shading", "triangles", "Blinn, ms",
                  f"anisotropic ({e['blinn_shininess']:g}, {e['blinn_shininess']:g}), ms",
                  "its variant and bytes", f"anisotropic ({e['shininess_u']:g}, "
                  f"{e['shininess_v']:g}), ms", "÷ Blinn", "shade stage, ms"],
                 [[NAMES[x["shading"]], count(x["triangles"]), _ms_range(x["blinn"]),
                   _ms_range(x["equal"]), _same(x["equal_same_variant"],
                                                x["equal_is_blinn_bytes"]),
                   _ms_range(x["anisotropic"]), f"**{x['ratio_anisotropic']:.2f}×**",
                   f"{sig(x['blinn']['stage_ms']['shade'])} → "
                   f"{sig(x['anisotropic']['stage_ms']['shade'])}"] for x in c["cases"]],
                 left=(4,))
    st = a["stretch"]
    off = max(abs(st[k]["rendered_error_px"]) for k in ("T", "B"))
    return (command(d, "anisotropy") + "\n\n"
            f"RMSE inside, each highlight against its own exact image (Blinn's of exponent "
            f"{e['blinn_shininess']:g}, the mean; the anisotropic one of n_u = "
            f"{e['shininess_u']:g}, n_v = {e['shininess_v']:g}), and the whole render's time "
            f"(`anisotropy/analysis.json`):\n\n" + body + "\n\n"
            + timing_note(d, "anisotropy") + "\n\n"
            f"At {count(by['phong'][top]['triangles'])} triangles the anisotropic highlight's "
            f"error is {sig(worse['phong'])} times Blinn's with Phong shading and "
            f"{sig(worse['gouraud'])} times with Gouraud's, where it is "
            f"{sig(g_over_p)} times Phong's. The whole render takes "
            f"{spread(ratios['phong'])} times Blinn's time with Phong shading and "
            f"{spread(ratios['gouraud'])} with Gouraud's over the sweep.\n\n"
            f"The cost, the three scenes rendered in turn at {c['size']} × {c['size']} (median "
            f"[min–max] of {c['repeat']} rounds; the variant "
            f"`{c['cases'][0]['anisotropic']['variant']}` for the anisotropic highlight):\n\n"
            + cost + "\n\n"
            f"The stretch (`anisotropy/stretch.png`): on a {st['scene']}, n_u = {st['n_u']:g}, "
            f"n_v = {st['n_v']:g}, the rendered highlight falls to half at "
            f"{sig(st['T']['rendered'], 4)} along T and {sig(st['B']['rendered'], 4)} along B "
            f"(world units), the closed form's cos^n θ_H = ½ at {sig(st['T']['closed_form'], 4)} "
            f"and {sig(st['B']['closed_form'], 4)}: within {sci(off)} pixel, a stretch of "
            f"{sig(st['stretch_rendered'], 3)} (closed form {sig(st['stretch_closed_form'], 3)}).")


# -------------------------------------------------------------------------------------------
# Light profiles

def section_profile(d):
    a = d["profile"]["analysis"]
    if a is None or d["profile"]["study"] is None:
        return _missing("the profile study")
    at = {(r["spacing_deg"], r["shading"], r["divisions"]): r for r in a["rows"]}
    spacings = sorted({r["spacing_deg"] for r in a["rows"]}, reverse=True)
    divs = sorted({r["divisions"] for r in a["rows"]})
    mid = divs[len(divs) // 2]
    lk, tb = a["lookup"], a["table_vs_beam_image"]
    body = table(["table every", "angles", "Phong", *[f"Gouraud, {n} div." for n in divs],
                  "table against the beam", "lookup against the table, max",
                  f"frame ms (Phong, {mid} div.)"],
                 [[f"{s}°", f"{90 // s + 1} × {90 // s + 1}",
                   sci(at[(s, "phong", mid)]["rmse_interior"]),
                   *[sci(at[(s, "gouraud", n)]["rmse_interior"]) for n in divs],
                   sci(tb[str(s)]["rmse_interior"]), sci(lk[str(s)]["kernel_vs_table_max"]),
                   ms(at[(s, "phong", mid)]["frame_ms"] / 1e3)] for s in spacings])
    phong_all = [r["rmse_interior"] for r in a["rows"] if r["shading"] == "phong"]
    none = a["without_profile"]
    finest = spacings[-1]
    g_fine = {n: at[(finest, "gouraud", n)]["rmse_interior"] for n in divs}
    g_none = {n: none["gouraud"][str(n)]["rmse_interior"] for n in divs}
    frame = [at[(s, "phong", mid)]["frame_ms"] for s in spacings]
    c = a["cost"]
    cost = table(["shading", "divisions", "no profile, ms", "a constant profile, ms",
                  "its variant and bytes", "the beam every 5°, ms", "÷ no profile",
                  "shade stage, ms"],
                 [[NAMES[x["shading"]], x["divisions"], _ms_range(x["none"]),
                   _ms_range(x["constant"]), _same(x["constant_same_variant"],
                                                   x["constant_is_none_bytes"]),
                   _ms_range(x["profile"]), f"**{x['ratio_profile']:.2f}×**",
                   f"{sig(x['none']['stage_ms']['shade'])} → "
                   f"{sig(x['profile']['stage_ms']['shade'])}"] for x in c["cases"]],
                 left=(4,))
    return (command(d, "profile") + "\n\n"
            f"The beam: {a['beam']}. RMSE inside against the exact image of the same table "
            f"(the analytic reference evaluates the table bilinearly in float64 at the exact "
            f"angles); beside it the exact image of each table against that of the beam itself, "
            f"and the kernel's lookup (float32) against the table's exact value at "
            f"{count(lk[str(finest)]['directions'])} directions (`profile/analysis.json`):\n\n"
            + body + "\n\n" + timing_note(d, "profile", "frame ms") + "\n\n"
            f"Phong shading looks the table up per pixel: its error is "
            f"{spread(phong_all, sci, ' to ')} for every table and division, and without a "
            f"profile {spread([v['rmse_interior'] for v in none['phong'].values()], sci, ' to ')}. "
            f"Gouraud looks it up per vertex: with the table every {finest}° its error is "
            + ", ".join(f"{sci(g_fine[n])} at {n}" for n in divs)
            + " divisions against " + ", ".join(f"{sci(g_none[n])}" for n in divs)
            + " without a profile. The frame costs "
            f"{spread(frame, lambda x: ms(x / 1e3))} ms from {90 // spacings[0] + 1}² to "
            f"{90 // finest + 1}² candela values.\n\n"
            f"The cost, the three scenes rendered in turn at {c['size']} × {c['size']} (median "
            f"[min–max] of {c['repeat']} rounds; the variant "
            f"`{c['cases'][0]['profile']['variant']}` with the profile):\n\n" + cost)
# Environment and reflection: the cube map's size

def section_reflection(d):
    a = d["reflection"]["analysis"]
    if a is None:
        return _missing("the reflection study")
    rs = a["rows"]
    body = table(["reflection_map_size", "mirror: mean error", "p95", "max", "image rmse",
                  "frame ms"],
                 [[f"{r['size']}" + (" (default)" if r["size"] == 256 else ""),
                   sci(r["mirror_mean"]), sci(r["mirror_p95"]), sig(r["mirror_max"]),
                   sci(r["rmse"]), ms(r["ms"] / 1e3)] for r in rs])
    first, last = rs[0], rs[-1]
    falling = [b["mirror_mean"] < a_["mirror_mean"] for a_, b in zip(rs, rs[1:])]
    default = next((r for r in rs if r["size"] == 256), last)
    return (command(d, "reflection") + "\n\n" + body + "\n\n"
            + timing_note(d, "reflection", "frame ms") + "\n\n"
            f"Over the {count(first['mirror_pixels'])} pixels of the mirror's inside the mean "
            f"error against the ray-traced reference goes from {sci(first['mirror_mean'])} at "
            f"{first['size']} texels a side to {sci(default['mirror_mean'])} at "
            f"{default['size']} and {sci(last['mirror_mean'])} at {last['size']} "
            + ("(falling at every step)" if all(falling) else
               "(not at every step: past the texels' error it is the parallax's)")
            + f"; its 95th percentile from {sci(first['mirror_p95'])} to "
            f"{sci(default['mirror_p95'])} and {sci(last['mirror_p95'])}. The frame goes from "
            f"{ms(first['ms'] / 1e3)} to {ms(last['ms'] / 1e3)} ms (the six faces are rendered "
            "every frame, their share growing with the size squared). "
            "What the largest sizes keep is the map's parallax — it is seen from the sphere's "
            "centre while the reflected rays leave its surface, so the other objects' "
            "reflected edges are displaced (the largest pixel errors: an edge on the wrong "
            "side) — and the tessellation's; it grows as other objects come closer to the "
            "mirror.")


SECTIONS = {"run": section_run, "shading": section_shading, "slopes": section_slopes,
            "phong": section_phong, "pareto": section_pareto, "highlight": section_highlight,
            "mach-bands": section_mach_bands, "supersampling": section_supersampling,
            "perspective": section_perspective, "blinn": section_blinn,
            "float32": section_float32, "fresnel": section_fresnel, "area": section_area,
            "shadows": section_shadows, "motion": section_motion,
            "motion-flicker": section_motion_flicker, "spectral": section_spectral,
            "anisotropy": section_anisotropy, "profile": section_profile,
            "reflection": section_reflection}

#: the page, for bench/docs.py (`make docs`)
PAGE = generated.Page("docs/ACCURACY.md", PREFIX, SECTIONS, load)


if __name__ == "__main__":
    sys.exit(generated.main([PAGE]))
