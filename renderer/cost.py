"""`shadeline cost`: what each effect costs in time and changes in the image.

The scene is rendered as it is and then with each of its effects removed in turn
(`effects.without`), each time with its own compiled variant; a figure is the median of
`repeat` warm renders, interleaved across the configurations (the first render of each
variant, which may compile, is not timed).
"""
import statistics
import time

import numpy as np

from . import pipeline
from .effects import scene_effects, without


def measure(scene, repeat=3, progress=None):
    """Rows: one for the full scene, then one per effect removed: dict(effect, seconds,
    spread, cost_seconds, cost_fraction, rmse, max_diff, variant).

    Every configuration renders once untimed (compiling or loading its variant), then the
    timed renders go round all configurations `repeat` times, so that the machine's drift
    hits each alike; a figure is the median of its renders."""
    meshes = pipeline.load_meshes(scene)
    configs = [("(all)", scene)] + [(e, without(scene, e)) for e in scene_effects(scene)]
    results, times = {}, {name: [] for name, _ in configs}
    for name, config in configs:
        if progress:
            progress("all effects" if name == "(all)" else f"without {name}")
        results[name] = pipeline.render(config, meshes=meshes)
    for _ in range(repeat):
        for name, config in configs:
            t = time.perf_counter()
            pipeline.render(config, meshes=meshes)
            times[name].append(time.perf_counter() - t)
    full = results["(all)"]
    full_s = statistics.median(times["(all)"])
    rows = []
    for name, _ in configs:
        seconds = statistics.median(times[name])
        row = dict(effect=name, seconds=seconds, spread=(min(times[name]), max(times[name])),
                   variant=results[name].stats["variant"])
        if name != "(all)":
            diff = full.rgba - results[name].rgba
            row.update(cost_seconds=full_s - seconds,
                       cost_fraction=(full_s - seconds) / full_s if full_s else 0.0,
                       rmse=float(np.sqrt(np.mean(diff ** 2))),
                       max_diff=float(np.abs(diff).max()))
        rows.append(row)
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
