"""The end of `make bench`: issue 8's, 9's, 10's and 12's targets printed as one summary,
and every table and figure of docs/BENCHMARKS.md rendered from the bench JSON.

    python bench/report.py            # print the summary; rewrite docs/BENCHMARKS.md's sections
    python bench/report.py --check    # exit 1 where docs/BENCHMARKS.md is not what the JSON gives
    python bench/report.py --quick    # the summary of the --quick files (the docs as above)

Sources: for each bench of common.BENCHES, the committed bench/NAME.json (a full run), else
bench/NAME-quick.json (a --quick run, labelled as such wherever it is shown), else nothing
("not measured"). The docs are generated text between markers, `<!-- bench:KEY -->` and
`<!-- /bench:KEY -->`, one pair for each of SECTIONS; the prose around them is hand-written
and states no measured figure (tests/test_docs_bench.py checks both). The markers are
bench/sections.py's, the mechanism every page of docs/ shares (it says how to add a
section); `make docs` regenerates every page. Standard library only: the docs test imports
this module.
"""
import argparse
import json
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

import sections as generated  # noqa: E402
from common import BENCHES  # noqa: E402
from sections import table  # noqa: E402,F401  (the tables of every section below)
from targets import evaluate, limit_text, value_text, verdict  # noqa: E402

DOC = os.path.join(ROOT, "docs", "BENCHMARKS.md")
PREFIX = "bench"
MARKER = generated.marker(PREFIX)


# -------------------------------------------------------------------------------------------
# Sources

def sources(folder=HERE, quick_only=False):
    """NAME -> dict(path (relative to the repo), quick, data), for the benches that have a
    file: bench/NAME.json first, else bench/NAME-quick.json."""
    out = {}
    for name in BENCHES:
        candidates = [f"{name}-quick.json"] if quick_only else [f"{name}.json",
                                                                f"{name}-quick.json"]
        for file in candidates:
            path = os.path.join(folder, file)
            if os.path.exists(path):
                with open(path) as f:
                    data = json.load(f)
                out[name] = dict(path=f"bench/{file}", quick=file.endswith("-quick.json"),
                                 data=data)
                break
    return out


def source_line(src, what):
    """Where a section's figures come from, in one sentence."""
    if src is None:
        return f"*{what}: not measured yet (no bench JSON committed): run `make bench`.*"
    d = src["data"]
    load = ""
    if d.get("load_average_at_start") and d.get("load_average_at_end"):
        load = (f", load average {d['load_average_at_start'][0]:.2f} before and "
                f"{d['load_average_at_end'][0]:.2f} after")
    label = ("a `--quick` run (smaller rows, fewer runs; not figures of record)"
             if src["quick"] else "a full run")
    return f"*{what}: `{src['path']}`, {label}{load}.*"


# -------------------------------------------------------------------------------------------
# Formatting

def ms(seconds):
    """Milliseconds to three significant figures or so."""
    if seconds is None:
        return "–"
    x = seconds * 1e3
    return f"{x:.0f}" if x >= 100 else f"{x:.1f}" if x >= 10 else f"{x:.2f}"


def ms_spread(median, low, high):
    return f"{ms(median)} [{ms(low)}–{ms(high)}]"


def s_spread(median, low, high):
    return f"{median:.2f} [{low:.2f}–{high:.2f}]"


def not_measured(src, what, key):
    if src is None or key not in src["data"]:
        return source_line(None, what)
    return None


# -------------------------------------------------------------------------------------------
# The targets

def target_rows(srcs):
    """Every target row, each with the file it came from."""
    out = []
    for name in BENCHES:
        if name in srcs:
            out += [dict(r, source=srcs[name]["path"]) for r in evaluate(name, srcs[name]["data"])]
    return out


def section_summary(srcs):
    rows = target_rows(srcs)
    if not rows:
        return source_line(None, "Targets")
    passed = sum(r["passed"] is True for r in rows)
    failed = sum(r["passed"] is False for r in rows)
    unknown = sum(r["passed"] is None for r in rows)
    body = table(["target", "limit", "measured", "value", "result", "from"],
                 [[r["target"], limit_text(r, "≤", "×"), r["measured"], value_text(r, "×"),
                   "**pass**" if r["passed"] else verdict(r), f"`{r['source']}`"]
                  for r in rows], right_from=1, left=(4, 5))
    quick = sorted(s["path"] for s in srcs.values() if s["quick"])
    missing = [f"`bench/{n}.json`" for n in ("results", "compile", "write") if n not in srcs]
    notes = [f"{passed} of {len(rows)} targets pass, {failed} fail, {unknown} not measured."]
    if quick:
        notes.append("From --quick runs: " + ", ".join(f"`{q}`" for q in quick)
                     + " (smaller rows, fewer runs, on whatever machine ran them: not the "
                       "figures the issues are judged by).")
    if missing:
        notes.append("No file yet: " + ", ".join(missing) + ".")
    return body + "\n\n" + " ".join(notes)


def print_summary(srcs):
    rows = target_rows(srcs)
    print("\nissue 8's, 9's, 10's and 12's targets (bench/report.py):")
    width = max((len(r["target"]) for r in rows), default=10)
    for r in rows:
        print(f"  {r['target']:<{width}}  {limit_text(r):>8}  {value_text(r):>8}  "
              f"{verdict(r):<12}  {r['measured']}")
    print(f"  {sum(r['passed'] is True for r in rows)} of {len(rows)} pass "
          f"({', '.join(sorted({r['source'] for r in rows}))})")


# -------------------------------------------------------------------------------------------
# The machine

MACHINE_FIELDS = (("CPU", lambda m: m.get("cpu_model") or m.get("processor") or "–"),
                  ("cores (usable)", lambda m: f"{m.get('cpus')} ({m.get('cpus_usable', '–')})"),
                  ("vector units", lambda m: ", ".join(m.get("cpu_flags", [])) or "–"),
                  ("memory", lambda m: f"{m['memory_gib']:.0f} GiB" if m.get("memory_gib")
                   else "–"),
                  ("Python", lambda m: m.get("python", "–")),
                  ("NumPy / Numba / llvmlite", lambda m: " / ".join(
                      str(m.get(k) or "–") for k in ("numpy", "numba", "llvmlite"))),
                  ("OpenImageIO", lambda m: m.get("openimageio") or "–"),
                  ("moderngl", lambda m: m.get("moderngl") or "–"),
                  ("shadeline (commit)", lambda m: f"{m.get('shadeline', '–')} "
                                                   f"({m.get('commit') or '–'})"))


def section_machine(srcs):
    names = [n for n in BENCHES if n in srcs]
    if not names:
        return source_line(None, "The machine")
    header = ["", *[f"`{srcs[n]['path']}`" for n in names]]
    rows = [[label, *[get(srcs[n]["data"].get("machine", {})) if srcs[n]["data"].get("machine")
                      else "not recorded" for n in names]] for label, get in MACHINE_FIELDS]

    def load(d):
        a, b = d.get("load_average_at_start"), d.get("load_average_at_end")
        if a and b:
            return f"{a[0]:.2f} → {b[0]:.2f}"
        return f"{a[0]:.2f} → –" if a else "not recorded"
    rows.append(["load average (1 min), before → after",
                 *[load(srcs[n]["data"]) for n in names]])
    rows.append(["the run took", *[f"{srcs[n]['data']['seconds']:.0f} s"
                                   if "seconds" in srcs[n]["data"] else "–" for n in names]])
    rows.append(["a --quick run", *["yes" if srcs[n]["quick"] else "no" for n in names]])
    gl = srcs.get("results", {}).get("data", {})
    gl_text = (f"OpenGL: {gl['gl'].get('GL_RENDERER')}, {gl['gl'].get('GL_VERSION')} "
               "(moderngl, headless EGL)" if gl.get("gl")
               else f"OpenGL: {gl.get('gl_skipped') or 'not measured'}")
    return table(header, rows, right_from=99) + "\n\n" + gl_text + "."


# -------------------------------------------------------------------------------------------
# Frames

def _row_label(r):
    label = {"triangles": f"{r['width']}×{r['height']}, {r['case']}",
             "resolution": f"{r['case'].replace('x', '×')}, subdivisions "
                           f"{r['params']['subdivisions']}",
             "shading": f"{r['case']}, subdivisions {r['params']['subdivisions']}"}[r["section"]]
    return label + (" (= " + r["same_as"] + ")" if r.get("same_as") else "")


def _by_case(rows):
    """(section, case) -> {threads: row}, in the rows' order."""
    out = {}
    for r in rows:
        out.setdefault((r["section"], r["case"]), {})[r["threads"]] = r
    return out


def section_frames(srcs):
    src = srcs.get("results")
    missing = not_measured(src, "Frames", "rows")
    if missing:
        return missing
    d = src["data"]
    threads = d.get("threads") or sorted({r["threads"] for r in d["rows"]})
    header = ["section", "row", "triangles"]
    header += [f"shadeline, {t} thr" for t in threads] + [f"GL, {t} thr" for t in threads]
    header += [f"ratio, {t} thr" for t in threads] + ["GL rmse"]
    rows = []
    for (section, _), by_t in _by_case(d["rows"]).items():
        any_row = next(iter(by_t.values()))
        cells = [section, _row_label(any_row), f"{any_row['triangles']:,}"]
        cells += [ms_spread(by_t[t]["frame_s"], by_t[t]["frame_min_s"], by_t[t]["frame_max_s"])
                  if t in by_t else "–" for t in threads]
        cells += [ms_spread(by_t[t]["gl_frame_s"], by_t[t]["gl_min_s"], by_t[t]["gl_max_s"])
                  if t in by_t and by_t[t].get("gl_frame_s") else "–" for t in threads]
        cells += [f"{by_t[t]['frame_s'] / by_t[t]['gl_frame_s']:.2f}"
                  if t in by_t and by_t[t].get("gl_frame_s") else "–" for t in threads]
        rmse = next((r["gl_rmse"] for r in by_t.values() if r.get("gl_rmse") is not None), None)
        cells.append(f"{rmse:.1e}" if rmse is not None else "–")
        rows.append(cells)
    rounds = sorted({len(r.get("wake_frames") or r["frames"]) for r in d["rows"]})
    burst = d["rows"][0].get("burst", 1) if d["rows"] else 1
    counted = (f"; each round {burst} frames of each back to back, the first not counted"
               if burst > 1 else "")
    note = (f"ms, median [min–max] of {rounds[0]}–{rounds[-1]} rounds (at most {d['repeat']}; "
            f"fewer where a round passes {d['budget_s']:g} s{counted}). "
            f"ratio = shadeline ÷ GL.")
    return source_line(src, "Frames") + "\n\n" + table(header, rows, right_from=2) + "\n\n" + note


def section_stages(srcs):
    src = srcs.get("results")
    missing = not_measured(src, "Stages", "rows")
    if missing:
        return missing
    d = src["data"]
    stage_names = list(dict.fromkeys(k for r in d["rows"] for k in r["stages"]))
    header = ["row", "threads", *stage_names, "frame", "first call", "builds in timed frames"]
    rows = []
    for r in d["rows"]:
        if r.get("same_as"):
            continue
        builds = r.get("builds_in_timed_frames")
        builds = ("no `REUSE`" if builds is None else
                  ", ".join(f"{k} {v}" for k, v in builds.items()) or "none")
        rows.append([_row_label(r), r["threads"], *[ms(r["stages"].get(k)) for k in stage_names],
                     ms(r["frame_s"]), ms(r["first_s"]), builds])
    return (table(header, rows, right_from=1, left=(len(header) - 1,)) + "\n\nms, medians over the timed frames of each "
            "stage `renderer.render` reports in its stats; first call: the row's warm-up "
            "(its meshes built, its kernels loaded).")


def section_threads(srcs):
    src = srcs.get("results")
    missing = not_measured(src, "Threads", "rows")
    if missing:
        return missing
    d = src["data"]
    lines = []
    threads = d.get("threads") or [1, 2]
    if len(threads) >= 2:
        lo, hi = threads[0], threads[-1]
        speedups = []
        for (section, case), by_t in _by_case(d["rows"]).items():
            if lo in by_t and hi in by_t and not by_t[hi].get("same_as"):
                speedups.append((by_t[lo]["frame_s"] / by_t[hi]["frame_s"], by_t[hi]))
        if speedups:
            values = [s for s, _ in speedups]
            slower = [f"{_row_label(r)} ({s:.2f}×)" for s, r in speedups if s < 1.0]
            lines.append(f"- Speed-up of shadeline's frame from {lo} to {hi} threads (the "
                         f"{lo}-thread frame ÷ the {hi}-thread one): {statistics.median(values):.2f}× "
                         f"at the median of {len(values)} rows, from {min(values):.2f}× to "
                         f"{max(values):.2f}×.")
            lines.append(f"- Rows where {hi} threads are slower than {lo}: "
                         + ("; ".join(slower) if slower else "none") + ".")
            gl = [by_t[lo]["gl_frame_s"] / by_t[hi]["gl_frame_s"]
                  for by_t in _by_case(d["rows"]).values()
                  if lo in by_t and hi in by_t and by_t[hi].get("gl_frame_s")
                  and not by_t[hi].get("same_as")]
            if gl:
                lines.append(f"- llvmpipe's speed-up, the same way: {statistics.median(gl):.2f}× at the "
                             f"median, from {min(gl):.2f}× to {max(gl):.2f}×.")
    for name, o in d.get("parallel_region_overhead", {}).items():
        if "error" in o:
            lines.append(f"- An empty parallel region, {name}: failed ({o['error']}).")
            continue
        per = ", ".join(f"{o[str(t)]['median_s'] * 1e6:.0f} µs at {t} thread"
                        f"{'s' if t > 1 else ''}" for t in threads if str(t) in o)
        lines.append(f"- An empty parallel region, `{name}` (layer {o.get('layer')}): {per} "
                     "(median of 200).")
    return source_line(src, "Threads") + "\n\n" + "\n".join(lines)


def section_process(srcs):
    src = srcs.get("results")
    missing = not_measured(src, "Whole process", "process")
    if missing:
        return missing
    p = src["data"]["process"]
    rows = []
    for c in p["cases"]:
        gl = "gl_s" in c
        slow = "without_quick_start_s" in c
        numba_ = "without_replay_s" in c
        rows.append([c["case"].replace("x", "×", 1),
                     s_spread(c["shadeline_s"], c["shadeline_min_s"], c["shadeline_max_s"]),
                     s_spread(c["without_replay_s"], c["without_replay_min_s"],
                              c["without_replay_max_s"]) if numba_ else "–",
                     s_spread(c["without_quick_start_s"], c["without_quick_start_min_s"],
                              c["without_quick_start_max_s"]) if slow else "–",
                     s_spread(c["gl_s"], c["gl_min_s"], c["gl_max_s"]) if gl else "–",
                     f"{c['shadeline_s'] / c['gl_s']:.2f}" if gl else "–",
                     f"{c['png_max_diff']} ({c['png_share_differing'] * 100:.1f} % of pixels)"
                     if gl else "–"])
    body = table(["scene", "`shadeline render … -q`", "the same, replay off",
                  "the same, quick start off", "GL harness",
                  "ratio", "PNGs differ by at most (levels)"], rows)
    stages = []
    for c in p["cases"]:
        sl = c.get("shadeline_stages", {})
        parts = ", ".join(f"{k} {ms(v)}" for k, v in sl.items() if k != "total")
        stages.append(f"- {c['case'].replace('x', '×', 1)}, shadeline's own `--stats` in its "
                      f"warm-up run (ms): {parts}; total {ms(sl.get('total'))} of the process.")
        gl = c.get("gl_stages")
        if gl:
            marks = [(k, v) for k, v in gl.items() if k != "triangles"]
            steps, before = [], 0.0
            for k, v in marks:
                steps.append(f"{k} {ms(v - before)}")
                before = v
            stages.append(f"  The GL harness's steps in its warm-up run (ms, from its first "
                          f"line): {', '.join(steps)}.")
    attrs = ", ".join(f"`{k}` {v}" for k, v in p.get("png_attributes", [])) or "none"
    note = (f"s, median [min–max] of {p['runs']} runs each, alternated; ratio = shadeline ÷ "
            f"GL harness; both at all {src['data']['machine'].get('cpus')} cores (their "
            f"defaults). PNG attributes on both sides: {attrs}. Replay off: "
            f"`SHADELINE_REPLAY=0`, the kernels loaded through Numba (renderer/replay.py). "
            f"Quick start off: "
            f"`SHADELINE_QUICK_START=0`, a warm process's short ways to start turned off "
            f"(\"–\": not measured in this run).")
    floor = p.get("floor")
    if floor:
        stages.append(f"- Numba's own import, `{floor['command']}` and nothing else (scipy, "
                      f"yaml and importlib.metadata with it, which a shadeline process leaves "
                      f"out), as a whole process: "
                      f"{s_spread(floor['s'], floor['min_s'], floor['max_s'])} s (median "
                      f"[min–max] of {len(floor['runs'])} runs, before the others).")
    return (source_line(src, "Whole process") + "\n\n" + body + "\n\n" + note + "\n\n"
            + "\n".join(stages))


def section_normals(srcs):
    src = srcs.get("results")
    missing = not_measured(src, "Smooth normals", "normals")
    if missing:
        return missing
    n = src["data"]["normals"]
    return (source_line(src, "Smooth normals") + "\n\n"
            f"`renderer.mesh.vertex_normals(positions, faces, \"smooth\", "
            f"{n['crease_degrees']})` on the icosphere of {n['triangles']:,} triangles: "
            f"{s_spread(n['median_s'], n['min_s'], n['max_s'])} s (median [min–max] of "
            f"{n['runs']}, after one untimed call).")


# -------------------------------------------------------------------------------------------
# Compiling

def first_run_profile(profile, shortest=0.1):
    """The cold run's compiles per process (bench_compile's `profile`), those of `shortest`
    seconds or more that began before the render ended, as a line and a nested table."""
    render_end = profile["processes"][0]["ended_s"]
    rows, sums = [], []
    for p in profile["processes"]:
        before = [(name, t0, min(t1, render_end)) for name, t0, t1 in p["compiles"]
                  if t0 < render_end]
        sums.append(f"{sum(t1 - t0 for _, t0, t1 in before):.2f} s of the {p['role']} process")
        rows += [[p["role"], f"`{name}`", f"{t0:.2f}", f"{t1:.2f}", f"{t1 - t0:.2f}"]
                 for name, t0, t1 in before if t1 - t0 >= shortest]
    rows.sort(key=lambda r: float(r[2]))
    head = (f"- Where that first run's time went (each process's compile events, "
            f"`SHADELINE_COMPILE_LOG`; seconds from the command's start): the render's "
            f"process ended at {render_end:.2f} s; up to then, compiling took "
            + " and ".join(sums) + f". The kernels of {shortest} s or more:")
    table_lines = table(["process", "kernel (with those it called)", "from", "to", "s"], rows)
    return head + "\n\n" + "\n".join("  " + line for line in table_lines.splitlines()) + "\n"


def section_compile(srcs):
    src = srcs.get("compile")
    missing = not_measured(src, "Compiling", "cold")
    if missing:
        return missing
    d = src["data"]
    c = d["cold"]
    lines = [f"- First run on a new machine, `{c['command']}` with every cache empty: "
             f"**{c['seconds']:.2f} s**; warm {s_spread(c['warm_s'], min(c['warm_runs']), max(c['warm_runs']))} s "
             f"(median [min–max] of {len(c['warm_runs'])}): {c['compile_s']:.2f} s of "
             f"compiling and caching. Effects: {', '.join(c['effects'])}."]
    profile = c.get("profile")
    if profile:
        lines.append(first_run_profile(profile))
    cost = d.get("cost_cold")
    if cost:
        warm = f"; warm, right after: {cost['warm_s']:.1f} s" if "warm_s" in cost else ""
        lines.append(f"- `{cost['command']}` with every cache empty: **{cost['seconds']:.1f} s**"
                     f"{warm}.")
    else:
        lines.append(f"- `shadeline cost scenes/effects.toml` from empty caches: "
                     f"{d.get('cost_skipped') or 'not measured'}.")
    rows = [[f"+ {v['name']}" if v["kind"] == "effect" else f"shading = {v['name']}",
             f"{v['first_s']:.2f}", s_spread(v["warm_s"], min(v["warm_runs"]), max(v["warm_runs"])),
             f"**{v['compile_s']:.2f}**", f"`{v.get('variant')}`"] for v in d["variants"]]
    body = table(["default.toml with", "first run (s)", "warm (s)", "compile (s)",
                  "variant"], rows)
    return source_line(src, "Compiling") + "\n\n" + "\n".join(lines) + "\n\n" + body


# -------------------------------------------------------------------------------------------
# Effects

def section_effects(srcs):
    src = srcs.get("effects")
    missing = not_measured(src, "Effects", "frames")
    if missing:
        return missing
    d = src["data"]
    med = d["medians"]
    variants = d.get("variants", {})
    rows = []
    for name, times in d["frames"].items():
        effects = d["effects"][name]
        same = (" (the same)" if name != "absent" and variants.get(name)
                and variants.get(name) == variants.get("absent") else "")
        rows.append([name, ms_spread(med[name], min(times), max(times)),
                     ", ".join(effects) if len(effects) < 6 else f"all {len(effects)}",
                     f"`{variants[name]}`{same}" if variants.get(name) else "not recorded"])
    w, h = d["resolution"]
    runs = len(next(iter(d["frames"].values())))
    head = table(["scene", f"frame, ms (median [min–max] of {runs})", "effects", "variant"], rows,
                 left=(2, 3))
    ratios = (f"**no-op ÷ absent = {med['no-op'] / med['absent']:.3f}**; present ÷ absent = "
              f"{med['present'] / med['absent']:.2f} ({w} × {h}"
              + (f", {d['threads']} threads" if "threads" in d else "") + ").")
    head += "\n\n" + ratios + "\n\n" + _effects_alone(d)
    if not d.get("cost"):
        return (source_line(src, "Effects") + "\n\n" + head + "\n\n"
                "`shadeline cost`'s table: not in this run.")
    cost_rows = []
    full = d["cost"][0]
    for r in d["cost"][1:]:
        if r.get("cost_seconds") is not None and r["cost_seconds"] < 0:   # an older file
            costs = f"none told from the noise ({ms(r['cost_seconds'])} ms)"
        elif r.get("cost_seconds") is not None:
            costs = f"{ms(r['cost_seconds'])} ms ({r['cost_fraction'] * 100:.0f} %)"
        elif "verdict" in r:
            costs = f"{r['verdict']} ({ms(r['difference_seconds'])} ms)"
        else:
            costs = "within noise"
        cost_rows.append([r["effect"], ms_spread(r["seconds"], *r["spread"]), costs,
                          f"{r['rmse']:.2e}", f"{r['max_diff']:.3f}"])
    cost = table(["effect removed", "frame without it, ms", "it costs", "RMSE it makes",
                  "max diff"], cost_rows)
    return (source_line(src, "Effects") + "\n\n" + head + "\n\n"
            f"`shadeline cost`'s measurement of the present scene (all effects: "
            f"{ms_spread(full['seconds'], *full['spread'])} ms):\n\n" + cost)


def _effects_alone(d):
    """The effects that shape a term or what a surface sees (anisotropy, profile,
    environment, reflection), each alone: absent, no-op and present, their frames and
    variants."""
    alone = d.get("alone")
    if not alone:
        return ("Anisotropy, profile, environment and reflection alone: not in this run (the "
                "file predates them).")
    rows = []
    for effect, a in alone.items():
        med, variants = a["medians"], a["variants"]
        for name, times in a["frames"].items():
            same = (" (the same)" if name != "absent" and variants.get(name)
                    and variants.get(name) == variants.get("absent") else "")
            ratio = "" if name == "absent" else f"{med[name] / med['absent']:.3f}"
            rows.append([effect if name == "absent" else "", name,
                         ms_spread(med[name], min(times), max(times)), ratio,
                         f"`{variants[name]}`{same}" if variants.get(name) else "not recorded"])
    runs = len(next(iter(next(iter(alone.values()))["frames"].values())))
    return ("Each alone, on the absent scene (interleaved the same way):\n\n"
            + table(["effect", "scene", f"frame, ms (median [min–max] of {runs})", "÷ absent",
                     "variant"], rows, right_from=2, left=(4,)))


# -------------------------------------------------------------------------------------------
# Writing PNG

def section_write(srcs):
    src = srcs.get("write")
    missing = not_measured(src, "Writing PNG", "frames")
    if missing:
        return missing
    d = src["data"]
    shipped = d["shipped"]["row"]
    frames = d["frames"]
    names = [r["row"] for r in frames[0]["rows"]]
    header = ["PNG write of a frame"]
    for f in frames:
        header += [f"`{f['scene']}`, ms", "kB", "÷ OIIO"]
    rows = []
    for name in names:
        label = f"**{name}: shipped**" if name == shipped else name
        cells = [label]
        for f in frames:
            r = next(x for x in f["rows"] if x["row"] == name)
            cells += [ms_spread(r["median_s"], r["min_s"], r["max_s"]), f"{r['bytes'] / 1e3:.0f}",
                      f"{r['ratio_to_openimageio']:.2f}"]
        rows.append(cells)
    body = table(header, rows)
    size = frames[0]["size"].replace("x", " × ")
    notes = [f"{size}, ms, median [min–max] of {d['repeat']} writes; ÷ OIIO: ÷ the first row "
             f"(OpenImageIO's default write of the same 8-bit array, straight alpha)."]
    same = "OpenImageIO, straight alpha, write_image's settings"
    for f in frames:
        rows_of = {r["row"]: r for r in f["rows"]}
        mine, base, alone = rows_of[shipped], rows_of["OpenImageIO, defaults, straight alpha"], \
            rows_of.get(same)
        parts = [f"- `{f['scene']}`: the shipped write is {mine['ratio_to_openimageio']:.2f}× "
                 f"OpenImageIO's default write, its file {mine['bytes'] / base['bytes'] * 100:.0f} "
                 f"% of that one's size"]
        if alone:
            parts.append(f"; {ms(mine['median_s'] - alone['median_s'])} ms more than "
                         "OpenImageIO alone at the same settings (the encoding, checks, metadata "
                         "and rename)")
        enc = f.get("encode", {})
        if enc:
            parts.append("; the sRGB encoding alone: " + ", ".join(
                f"{k} {ms(v['median_s'])} ms" for k, v in enc.items()))
        notes.append("".join(parts) + ".")
    settings = ", ".join(f"`{k}` {v}" for k, v in d["shipped"]["settings"])
    notes.append(f"- Shipped (`output.WRITE_SETTINGS`): {settings}.")
    return (source_line(src, "Writing PNG") + "\n\n" + body + "\n\n" + notes[0] + "\n\n"
            + "\n".join(notes[1:]))


# -------------------------------------------------------------------------------------------
# Many images

def section_batch(srcs):
    src = srcs.get("batch")
    missing = not_measured(src, "Many images", "processes")
    if missing:
        return missing
    d = src["data"]
    p, q, w = d["processes"], d["sequence"], d["workers"]

    def sec(x):
        return s_spread(x["median_s"], x["min_s"], x["max_s"])

    def msec(x):
        return ms_spread(x["median_s"], x["min_s"], x["max_s"])

    def fps(x):
        return f"{x['frames_per_second']:.1f} [{x['min']:.1f}–{x['max']:.1f}]"
    rows = [[f"{p['frames']} frames of {p['size'].replace('x', '×')} ({p['triangles']:,} "
             "triangles), s", f"one process: {sec(p['one_process'])}",
             f"{p['frames']} processes: {sec(p['separate_processes'])}", f"{p['ratio']:.2f}×"],
            [f"a frame of {q['size'].replace('x', '×')}, ms", f"in a {q['frames']}-frame "
             f"sequence: {msec(q['sequence'])}",
             f"`renderer.render` + `write_image`: {msec(q['render_and_write'])}",
             f"{q['ratio']:.2f}×"],
            ["frames per second (81,920 triangles, 320×240)", f"--jobs 2: {fps(w['jobs_2'])}",
             f"--jobs 1: {fps(w['jobs_1'])}", f"{w['jobs_speedup']:.2f}×"]]
    if "dask" in w:
        rows.append(["frames per second (the same)", f"--jobs 2: {fps(w['jobs_2'])}",
                     f"Dask, 2 workers: {fps(w['dask'])}", f"{w['dask_over_jobs_2']:.2f}×"])
    body = table(["what", "measured", "against", "ratio"], rows, right_from=1,
                 left=(1, 2))
    t = w["threads"]
    speedup = t["1"]["median_s"] / t["2"]["median_s"]
    bound = ("so a second thread does not speed it up: single-threaded-bound" if speedup < 1.2
             else f"so a second thread speeds it up {speedup:.2f}×: not single-threaded-bound, "
                  "and --jobs 2 has less to gain")
    notes = [f"- The worker rows' scene: {w['scene']}; its frame takes "
             f"{ms(t['1']['median_s'])} ms at 1 thread and {ms(t['2']['median_s'])} ms at 2 "
             f"(medians), {bound}.",
             f"- Frames per second as the images come out of a {w['frames']}-frame run, "
             "from the image a quarter of the way in to the last (the workers' start left "
             f"out), median [min–max] of {d['rounds']} rounds; whole commands: --jobs 1 "
             f"{w['jobs_1']['whole_command_fps']:.1f}, --jobs 2 "
             f"{w['jobs_2']['whole_command_fps']:.1f}"
             + (f", Dask {w['dask']['whole_command_fps']:.1f}" if "dask" in w else "")
             + " frames per second (the workers' start included)."]
    if "dask" in w:
        notes.append(f"- The cluster: {w['cluster']}, warmed by one run before the rounds.")
    else:
        notes.append(f"- The Dask row: {w.get('dask_skipped') or 'not measured'}.")
    return (source_line(src, "Many images") + "\n\n" + body + "\n\n" + "\n".join(notes))


# -------------------------------------------------------------------------------------------
# Spectral rendering

def section_spectral(srcs):
    src = srcs.get("spectral")
    missing = not_measured(src, "Spectral rendering", "bands")
    if missing:
        return missing
    d = src["data"]
    w, h = d["resolution"]
    rows = []
    for s in d["bands"]:
        med, frames = s["medians"], s["frames"]
        rows.append([f"`{s['scene']}`", f"{s['triangles']:,}" if s.get("triangles") else "–",
                     *[ms_spread(med[n], min(frames[n]), max(frames[n])) for n in ("3", "16")],
                     f"**{med['16'] / med['3']:.2f}**",
                     ", ".join(e for e in s["effects"]["16"] if e not in s["effects"]["3"])
                     or "none"])
    bands = table(["scene", "triangles", "RGB (wavelengths = 3), ms", "16 bands, ms",
                   "16 bands ÷ RGB", "effects 16 bands add"], rows, left=(5,))
    note = (f"{w} × {h}, {d['threads']} threads; ms, median [min–max] of {d['repeat']} frames "
            "of each, interleaved.")
    base = d.get("baseline") or {}
    if not d.get("rgb"):
        return (source_line(src, "Spectral rendering") + "\n\n" + bands + "\n\n" + note
                + "\n\nRGB before and now: " + (base.get("skipped") or "not measured") + ".")
    rows = []
    for s in d["rgb"]:
        med, frames = s["medians"], s["frames"]
        rows.append([f"`{s['scene']}`",
                     *[ms_spread(med[k], min(frames[k]), max(frames[k])) for k in ("before",
                                                                                   "now")],
                     f"**{med['now'] / med['before']:.3f}**",
                     "yes" if s["identical"] else "**no**",
                     ", ".join(s["effects"]["now"]) if s["effects"]["now"] ==
                     s["effects"]["before"] else
                     f"before: {', '.join(s['effects']['before'])}; now: "
                     f"{', '.join(s['effects']['now'])}"])
    rgb = table(["scene", f"before ({base['commit'][:12]}), ms", "now, ms", "now ÷ before",
                 "the same image bytes", "effects"], rows, left=(4, 5))
    # How far the frames of one side spread (max - min over the median), against the
    # target's margin: whether a ratio this near 1 can be told from the noise at all.
    from targets import RGB_UNCHANGED
    spreads = [(max(ts) - min(ts)) / s["medians"][k] for s in d["rgb"]
               for k, ts in s["frames"].items()]
    margin = RGB_UNCHANGED[0] - 1
    noise = (f"The frames of one side spread over {min(spreads) * 100:.0f}–"
             f"{max(spreads) * 100:.0f} % of their median (max − min), "
             + ("wider than the target's margin: in this run a ratio that near 1 is not told "
                "from the noise, and the same image bytes and the RGB variant's flags "
                "(tests/test_spectral.py) are the sharper check."
                if min(spreads) > margin else "within the target's margin."))
    return (source_line(src, "Spectral rendering") + "\n\n" + bands + "\n\n" + note + "\n\n"
            + rgb + "\n\n"
            f"Before: `{base['commit'][:12]}`, "
            f"{base.get('chosen', 'the commit before spectral rendering')}; ms, median "
            f"[min–max] of {d['repeat']} frames rendered by each of "
            f"{d['rgb'][0].get('processes', 1)} worker processes a side in turn. " + noise)


# -------------------------------------------------------------------------------------------
# Large images

def section_bands(srcs):
    src = srcs.get("bands")
    missing = not_measured(src, "Large images", "rows")
    if missing:
        return missing
    d = src["data"]
    rows = d["rows"]
    base = rows[0]["wall_s"] / rows[0]["pixels"]
    body = table(["image", "pieces", "whole process (s)", "Mpx/s", "s per pixel ÷ the first row's",
                  "peak resident memory", "file"],
                 [[f"{r['size']}×{r['size']}",
                   "one" if r["bands"] == 1 else f"{r['bands']} bands",
                   f"{r['wall_s']:.2f}" + (f" [{min(r['runs_s']):.2f}–{max(r['runs_s']):.2f}]"
                                          if len(r.get("runs_s", [])) > 1 else ""),
                   f"{r['pixels_per_s'] / 1e6:.2f}",
                   f"{r['wall_s'] / r['pixels'] / base:.2f}",
                   f"{r['peak_rss_bytes'] / 2 ** 30:.2f} GiB",
                   f"{r['file_bytes'] / 1e6:.1f} MB"] for r in rows])
    runs = sorted({len(r.get("runs_s", [])) for r in rows})
    notes = [f"`{d['command']}` in a process of its own at the default `--max-memory`, "
             + ("once per size" if runs == [1] else
                f"{runs[-1]} runs of each size below 16384² (the median shown, [min–max]) and "
                "one of each larger")
             + "; the peak resident memory is the process's own, from "
             + d.get("peak_memory", "`resource.getrusage`") + "."]
    if d.get("slope") is not None:
        notes.append(f"Seconds against pixels, least-squares log-log slope over the row: "
                     f"{d['slope']:.3f} (1 is linear).")
    return source_line(src, "Large images") + "\n\n" + body + "\n\n" + " ".join(notes)


SECTIONS = {"summary": section_summary, "machine": section_machine, "frames": section_frames,
            "stages": section_stages, "threads": section_threads, "process": section_process,
            "normals": section_normals, "compile": section_compile, "effects": section_effects,
            "write": section_write, "batch": section_batch,
            "spectral": section_spectral, "bands": section_bands}


# -------------------------------------------------------------------------------------------
# The document

def render_sections(srcs):
    return {key: make(srcs).rstrip() + "\n" for key, make in SECTIONS.items()}


def fill(text, sections):
    """`text` with the body between each pair of markers replaced by its section; a marker
    SECTIONS lacks, or a section without its markers, is an error."""
    return generated.fill(text, sections, PREFIX, "docs/BENCHMARKS.md")


def expected_doc(doc_text, folder=HERE):
    return fill(doc_text, render_sections(sources(folder)))


#: the page, for bench/docs.py (`make docs`)
PAGE = generated.Page("docs/BENCHMARKS.md", PREFIX, SECTIONS, sources)


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="only check docs/BENCHMARKS.md")
    ap.add_argument("--quick", action="store_true", help="summarize the --quick files")
    args = ap.parse_args()
    with open(DOC) as f:
        text = f.read()
    new = expected_doc(text)
    if args.check:
        if new != text:
            sys.exit("docs/BENCHMARKS.md differs from the bench JSON: run python bench/report.py")
        return
    print_summary(sources(quick_only=args.quick))
    if new != text:
        with open(DOC, "w") as f:
            f.write(new)
        print("rewrote docs/BENCHMARKS.md's sections from the bench JSON", file=sys.stderr)


if __name__ == "__main__":
    main()
