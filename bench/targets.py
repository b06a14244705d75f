"""Issue 8's, 9's and 12's targets, each computed from the JSON of the bench that measures it.

`evaluate(name, data)` gives the target rows of one bench file (bench/NAME.json): each a dict
of target (what is compared), limit (the largest value that passes; the smallest, where
at_least is true), value (the measured ratio or seconds; None when the run did not measure
it), passed (None then too), unit ("x" for a ratio, "s" for seconds), measured (the figures
behind the value, as text) and issue (where the target is written). Every bench script stores its rows in its JSON ("targets");
bench/report.py recomputes them from the rest of the file, prints them all at the end of
`make bench` and renders them into docs/BENCHMARKS.md. Standard library only.
"""

#: (limit, where issue 8 states it)
PHONG_FRAME = (1.0, "Targets: every Phong row at 2 threads <= 1.0x llvmpipe (aim 0.5x)")
PROCESS = {(1920, 1080): (1.0, "Targets: whole process to a PNG, 1080p, 81,920 triangles"),
           (640, 480): (1.3, "Targets: whole process to a PNG, 640x480, 20,480 triangles")}
PNG_WRITE = (1.2, "Targets: PNG write of a 1080p frame <= 1.2x OpenImageIO's own")
COLD_RUN = (5.0, "item 4: the first run on a new machine <= 5 s")
EFFECT_COMPILE = (3.0, "item 4: each further effect set <= 3 s to compile")
COST_COLD = (20.0, "item 4: `cost` on scenes/effects.toml from empty caches <= 20 s")
NORMALS = (0.5, "item 1: smooth normals of 1.3 million triangles <= 0.5 s")
NORMALS_TRIANGLES = 1_310_720
#: issue 12's (spectral rendering)
SPECTRAL_BANDS = (3.0, "issue 12, Targets: 16 bands cost <= 3x the RGB frame (same run)")
RGB_UNCHANGED = (1.02, "issue 12, Targets: RGB frames unchanged in time (<= 1.02x)")
TARGET_THREADS = 2
# Issue 9.
SEQUENCE_PROCESSES = (0.4, "issue 9: 12 frames of 320x240 in one process <= 0.4x 12 processes")
SEQUENCE_FRAME = (1.2, "issue 9: a frame inside a sequence <= 1.2x renderer.render + its write")
JOBS_SPEEDUP = (1.6, "issue 9: --jobs 2 >= 1.6x the frames per second of --jobs 1")
DASK_JOBS = (1.3, "issue 9: a 2-worker loopback Dask cluster within 1.3x of --jobs 2")


def _row(target, limit, value, unit, measured, issue, at_least=False):
    passed = None if value is None else (value >= limit if at_least else value <= limit)
    return dict(target=target, limit=limit, value=value, unit=unit, measured=measured,
                issue=issue, passed=passed, at_least=at_least)


def _ms(seconds):
    return f"{seconds * 1e3:.1f} ms" if seconds < 1 else f"{seconds:.2f} s"


def _frame_rows(data):
    limit, issue = PHONG_FRAME
    out = []
    for r in data.get("rows", []):
        if r.get("same_as") or r["params"]["shading"] != "phong" or r["threads"] != TARGET_THREADS:
            continue
        side = "two-sided" if r["params"]["cull"] == "false" else "culled"
        what = (f"frame, {r['width']}x{r['height']}, {r['triangles']:,} triangles, Phong "
                f"{side}, {TARGET_THREADS} threads: shadeline / llvmpipe")
        if r.get("gl_frame_s"):
            out.append(_row(what, limit, r["frame_s"] / r["gl_frame_s"], "x",
                            f"{_ms(r['frame_s'])} / {_ms(r['gl_frame_s'])}", issue))
        else:
            out.append(_row(what, limit, None, "x", f"{_ms(r['frame_s'])} / no GL "
                            f"({data.get('gl_skipped') or 'not measured'})", issue))
    return out


def _process_rows(data):
    out = []
    for c in data.get("process", {}).get("cases", []):
        limit, issue = PROCESS.get((c["width"], c["height"]), (None, None))
        if limit is None:
            continue
        what = (f"whole process to a PNG, {c['width']}x{c['height']}, {c['triangles']:,} "
                "triangles: shadeline render / GL harness")
        if c.get("gl_s"):
            out.append(_row(what, limit, c["shadeline_s"] / c["gl_s"], "x",
                            f"{c['shadeline_s']:.2f} s / {c['gl_s']:.2f} s", issue))
        else:
            out.append(_row(what, limit, None, "x", f"{c['shadeline_s']:.2f} s / no GL", issue))
    return out


def _normals_rows(data):
    n = data.get("normals")
    limit, issue = NORMALS
    what = f"smooth normals of {NORMALS_TRIANGLES:,} triangles"
    if not n or n["triangles"] != NORMALS_TRIANGLES:
        got = f"{n['triangles']:,} triangles measured" if n else "not measured"
        return [_row(what, limit, None, "s", got, issue)]
    return [_row(what, limit, n["median_s"], "s",
                 f"{n['median_s']:.2f} s [{n['min_s']:.2f}-{n['max_s']:.2f}]", issue)]


def _compile_rows(data):
    out = []
    cold = data.get("cold")
    limit, issue = COLD_RUN
    what = "first run on a new machine: shadeline render scenes/default.toml, empty caches"
    out.append(_row(what, limit, cold["seconds"] if cold else None, "s",
                    f"{cold['seconds']:.2f} s (warm {cold['warm_s']:.2f} s)" if cold
                    else "not measured", issue))
    limit, issue = EFFECT_COMPILE
    for v in data.get("variants", []):
        if v.get("kind") != "effect":
            continue
        out.append(_row(f"compile, default.toml + {v['name']}: first run - warm run", limit,
                        v["compile_s"], "s",
                        f"{v['first_s']:.2f} s - {v['warm_s']:.2f} s", issue))
    cost = data.get("cost_cold")
    limit, issue = COST_COLD
    out.append(_row("shadeline cost scenes/effects.toml, empty caches", limit,
                    cost["seconds"] if cost else None, "s",
                    f"{cost['seconds']:.1f} s" if cost else
                    data.get("cost_skipped") or "not measured", issue))
    return out


def _write_rows(data):
    limit, issue = PNG_WRITE
    shipped = (data.get("shipped") or {}).get("row")
    out = []
    for frame in data.get("frames", []):
        rows = {r["row"]: r for r in frame["rows"]}
        base = rows.get("OpenImageIO, defaults, straight alpha")
        mine = rows.get(shipped)
        what = (f"PNG write, {frame['scene']} at {frame['size']}: "
                "write_image / OpenImageIO's default write of the 8-bit array")
        if base and mine:
            out.append(_row(what, limit, mine["median_s"] / base["median_s"], "x",
                            f"{_ms(mine['median_s'])} / {_ms(base['median_s'])}", issue))
        else:
            out.append(_row(what, limit, None, "x", "not measured", issue))
    return out


def _batch_rows(data):
    out = []
    p = data.get("processes")
    limit, issue = SEQUENCE_PROCESSES
    what = "12 frames of 320x240: one shadeline render process / 12 processes"
    out.append(_row(what, limit, p["ratio"] if p else None, "x",
                    f"{p['one_process']['median_s']:.2f} s / "
                    f"{p['separate_processes']['median_s']:.2f} s" if p else "not measured",
                    issue))
    q = data.get("sequence")
    limit, issue = SEQUENCE_FRAME
    what = "a frame inside a 24-frame sequence / renderer.render(scene) + write_image"
    out.append(_row(what, limit, q["ratio"] if q else None, "x",
                    f"{_ms(q['sequence']['median_s'])} / "
                    f"{_ms(q['render_and_write']['median_s'])}" if q else "not measured",
                    issue))
    w = data.get("workers") or {}
    limit, issue = JOBS_SPEEDUP
    what = "frames per second, --jobs 2 / --jobs 1 (81,920 triangles, 320x240, turning)"
    out.append(_row(what, limit, w.get("jobs_speedup"), "x",
                    f"{w['jobs_2']['frames_per_second']:.1f} fps / "
                    f"{w['jobs_1']['frames_per_second']:.1f} fps" if "jobs_2" in w
                    else "not measured", issue, at_least=True))
    limit, issue = DASK_JOBS
    what = "frames per second, --jobs 2 / a 2-worker loopback Dask cluster"
    out.append(_row(what, limit, w.get("dask_over_jobs_2"), "x",
                    f"{w['jobs_2']['frames_per_second']:.1f} fps / "
                    f"{w['dask']['frames_per_second']:.1f} fps" if "dask" in w
                    else w.get("dask_skipped") or "not measured", issue))
    return out


def _spectral_rows(data):
    size = "x".join(str(x) for x in data.get("resolution", ())) or "?"
    out = []
    limit, issue = SPECTRAL_BANDS
    for s in data.get("bands", []):
        rgb, bands = s["medians"].get("3"), s["medians"].get("16")
        what = f"frame, {s['scene']} at {size}: 16 bands / RGB (wavelengths = 3)"
        out.append(_row(what, limit, bands / rgb if rgb and bands else None, "x",
                        f"{_ms(bands)} / {_ms(rgb)}" if rgb and bands else "not measured",
                        issue))
    limit, issue = RGB_UNCHANGED
    baseline = data.get("baseline") or {}
    for s in data.get("rgb", []):
        before, now = s["medians"]["before"], s["medians"]["now"]
        what = (f"RGB frame, {s['scene']} at {size}: now / before spectral rendering"
                + ("" if s.get("identical") else " (the images differ)"))
        out.append(_row(what, limit, now / before, "x",
                        f"{_ms(now)} / {_ms(before)} ({baseline.get('commit', '?')[:12]})",
                        issue))
    if not data.get("rgb"):
        out.append(_row("RGB frame: now / before spectral rendering", limit, None, "x",
                        baseline.get("skipped") or "not measured", issue))
    return out


EVALUATORS = {"results": (_frame_rows, _process_rows, _normals_rows),
              "compile": (_compile_rows,),
              "write": (_write_rows,),
              "batch": (_batch_rows,), "spectral": (_spectral_rows,)}


def evaluate(name, data):
    """The target rows bench/NAME.json measures ([] for a bench with none)."""
    return [row for f in EVALUATORS.get(name, ()) for row in f(data)]


def verdict(row):
    if row["passed"] is None:
        return "not measured"
    return "pass" if row["passed"] else "FAIL"


def _places(limit):
    """Decimals a limit needs: one (3.0, 1.2), two where it has them (1.02)."""
    return 1 if round(limit, 1) == limit else 2


def value_text(row, times="x"):
    if row["value"] is None:
        return "-"
    # One place more than the limit shows, at least two: 1.01 against 1.0, 1.019 against 1.02.
    places = max(2, _places(row["limit"]) + 1)
    return f"{row['value']:.{places}f}" + (times if row["unit"] == "x" else " s")


def limit_text(row, at_most="<=", times="x", at_least=None):
    """The limit with its sign: at most (<=), or at least (>=) for a row that must reach it."""
    if row.get("at_least"):
        sign = at_least or (">=" if at_most == "<=" else "≥")
    else:
        sign = at_most
    return f"{sign} {row['limit']:.{_places(row['limit'])}f}" + (times if row["unit"] == "x"
                                                              else " s")
