"""`shadeline cost`: what each effect costs in time and changes in the image.

The scene is rendered as it is and then with each of its effects removed in turn
(`effects.without`), each time with its own compiled variant; a figure is the median of
`repeat` warm renders (the first render of each variant, which may compile, is not timed).
"""
import statistics
import time

import numpy as np

from . import pipeline
from .effects import scene_effects, without


def _timed(scene, meshes, repeat):
    result = pipeline.render(scene, meshes=meshes)          # warm-up: compile or load
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        result = pipeline.render(scene, meshes=meshes)
        times.append(time.perf_counter() - t)
    return result, statistics.median(times), times


def measure(scene, repeat=3, progress=None):
    """Rows: one for the full scene, then one per effect removed: dict(effect, seconds,
    seconds_without, cost_seconds, cost_fraction, rmse, max_diff, variant)."""
    meshes = pipeline.load_meshes(scene)
    if progress:
        progress("all effects")
    full, full_s, full_times = _timed(scene, meshes, repeat)
    rows = [dict(effect="(all)", seconds=full_s, spread=(min(full_times), max(full_times)),
                 variant=full.stats["variant"])]
    for effect in scene_effects(scene):
        if progress:
            progress(f"without {effect}")
        reduced = without(scene, effect)
        result, seconds, times = _timed(reduced, meshes, repeat)
        diff = full.rgba - result.rgba
        rows.append(dict(effect=effect, seconds=seconds, spread=(min(times), max(times)),
                         cost_seconds=full_s - seconds,
                         cost_fraction=(full_s - seconds) / full_s if full_s else 0.0,
                         rmse=float(np.sqrt(np.mean(diff ** 2))),
                         max_diff=float(np.abs(diff).max()),
                         variant=result.stats["variant"]))
    return rows


def table(rows):
    """The rows as a printed table."""
    full = rows[0]
    lines = [f"all effects: {full['seconds'] * 1e3:.1f} ms per frame "
             f"[{full['spread'][0] * 1e3:.1f} – {full['spread'][1] * 1e3:.1f}], "
             f"variant {full['variant']}",
             f"{'effect':<14}{'without':>12}{'costs':>12}{'share':>8}{'RMSE':>11}{'max diff':>11}"]
    for r in rows[1:]:
        lines.append(f"{r['effect']:<14}{r['seconds'] * 1e3:>9.1f} ms{r['cost_seconds'] * 1e3:>9.1f}"
                     f" ms{r['cost_fraction'] * 100:>7.1f}%{r['rmse']:>11.2e}{r['max_diff']:>11.2e}")
    if len(rows) == 1:
        lines.append("(the scene turns no effect on)")
    return "\n".join(lines)
