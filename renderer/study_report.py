"""What a study measured, written out: JSON, CSV, the table `shadeline study` prints, the
Pareto plot of error against time, the sheet of error maps, the images (study.py measures).
"""
import csv
import json
import math
import os
import platform
import tempfile
from contextlib import contextmanager

import numpy as np

from . import metrics
from .errors import OutputError
from .scene_file import parse_value
from .study import CSV_TIMING, TIME_COLUMNS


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
                    "coverage_error": "sum of |alpha - alpha_ref| (pixels)",
                    "delta_e2000": "CIEDE2000 over the covered pixels, mean (spectral "
                                   "studies; null otherwise)",
                    "delta_e2000_p95": "CIEDE2000, 95th percentile",
                    "delta_e2000_max": "CIEDE2000, largest"},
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
    if kind == "d":
        return f"{x:.3f}"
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
             "psnr dB": "psnr", "silh. px": "silhouette_pixels", "coverage px": "coverage_error",
             "ΔE00": "delta_e2000", "ΔE00 p95": "delta_e2000_p95",
             "ΔE00 max": "delta_e2000_max"}
    if any(row.get("delta_e2000") is not None for row in study.rows):
        columns += [("ΔE00", "d"), ("ΔE00 p95", "d"), ("ΔE00 max", "d")]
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
