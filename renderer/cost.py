"""`shadeline cost`: what each effect costs in time and changes in the image.

The scene is rendered as it is and then with each of its effects removed in turn
(`effects.without`), each time with its own compiled variant. The first render of each
variant, which may compile, is not timed; then the timed renders go round all the
configurations `repeat` times (A B C … A B C …, each round starting one further on), so that
the machine's drift hits each alike. Each configuration's figure is the median of its runs
with their spread (min – max).

An effect's cost is the difference of the medians with and without it, and it is reported
as a cost only when the runs tell the two apart: every run with the effect slower than every
run without it (the min – max ranges do not overlap). Otherwise it is "within noise" (the
ranges overlap), "faster with it" (every run with it faster), or, with one run each, "one
run" (no spread to judge by). A negative difference is never printed as a cost.
"""
import statistics
import time

import numpy as np

from .effects import scene_effects, without

COSTS, WITHIN_NOISE, FASTER_WITH_IT, ONE_RUN = "costs", "within noise", "faster with it", \
    "one run"


def summarize(times):
    """The median and the spread of a configuration's runs: dict(median, min, max)."""
    return {"median": statistics.median(times), "min": min(times), "max": max(times)}


def verdict(with_times, without_times):
    """Whether the runs with an effect (`with_times`) are told apart from those without it:
    COSTS when every run with it is slower than every run without it, FASTER_WITH_IT when
    every one is faster, WITHIN_NOISE when the min – max ranges overlap, ONE_RUN when either
    side has a single run."""
    if len(with_times) < 2 or len(without_times) < 2:
        return ONE_RUN
    if min(with_times) > max(without_times):
        return COSTS
    if max(with_times) < min(without_times):
        return FASTER_WITH_IT
    return WITHIN_NOISE


def measure(scene, repeat=3, progress=None, render=None, clock=time.perf_counter):
    """Rows: one for the full scene, then one per effect removed: dict(effect, seconds,
    spread, times, variant) and, for each effect, difference_seconds (median with it −
    median without it), verdict, cost_seconds and cost_fraction (None unless the verdict
    is COSTS), rmse and max_diff. `render(config)` (default: `pipeline.render` with the
    scene's meshes built once) and `clock` are parameters for the tests."""
    configs = [("(all)", scene)] + [(e, without(scene, e)) for e in scene_effects(scene)]
    precompiling = None
    if render is None:
        from . import pipeline, variants
        meshes = pipeline.load_meshes(scene)

        def render(config):
            return pipeline.render(config, meshes=meshes)

        # The configurations' variants compile in processes of their own on the other cores,
        # the first's first, while this one compiles the render kernels (and no warm-up
        # process besides: its work would be done twice).
        precompiling = variants.Precompiling([scene_effects(c) for _, c in configs],
                                             _spare_cores())
        if precompiling.submitted:
            from . import warmup
            warmup.decline()
    try:
        # Render each configuration once untimed (compiling or loading its variant). After
        # the first, this process compiles the variants no worker has begun, the last first.
        results, times = {}, {name: [] for name, _ in configs}
        for index, (name, config) in enumerate(configs):
            if progress:
                progress("all effects" if name == "(all)" else f"without {name}")
            if precompiling is not None and index > 0:
                precompiling.load(scene_effects(config))
            # (The first's: the render waits for it once its kernels are compiled.)
            results[name] = render(config)
            if index == 0 and precompiling is not None:
                for _, later in reversed(configs[1:]):
                    if precompiling.take_back(scene_effects(later)) is False:
                        break                 # a worker's: so are those before it
    finally:
        if precompiling is not None:
            precompiling.close()
    # Time the rounds, each starting one configuration further on.
    for round_index in range(repeat):
        start = round_index % len(configs)
        for name, config in configs[start:] + configs[:start]:
            t = clock()
            render(config)
            times[name].append(clock() - t)
    full = results["(all)"]
    full_times = times["(all)"]
    full_s = statistics.median(full_times)
    rows = []
    for name, _ in configs:
        summary = summarize(times[name])
        row = dict(effect=name, seconds=summary["median"],
                   spread=(summary["min"], summary["max"]), times=list(times[name]),
                   variant=results[name].stats["variant"])
        if name != "(all)":
            difference = full_s - summary["median"]
            judged = verdict(full_times, times[name])
            diff = full.rgba - results[name].rgba
            row.update(difference_seconds=difference, verdict=judged,
                       cost_seconds=difference if judged == COSTS else None,
                       cost_fraction=difference / full_s if judged == COSTS else None,
                       rmse=float(np.sqrt(np.mean(diff ** 2))),
                       max_diff=float(np.abs(diff).max()))
        rows.append(row)
    return rows


def _spare_cores():
    """The cores this process may use, less the one it runs on."""
    from .batch import cores
    return max(0, cores() - 1)


def _ms_spread(row):
    return (f"{row['seconds'] * 1e3:.1f} [{row['spread'][0] * 1e3:.1f} – "
            f"{row['spread'][1] * 1e3:.1f}]")


def table(rows):
    """The rows as a printed table: per configuration the median ms and its spread; a cost
    only where the runs tell it from the noise."""
    full = rows[0]
    runs = len(full["times"])
    lines = [f"all effects: {_ms_spread(full)} ms per frame (median [min – max] of {runs} "
             f"run{'s' if runs != 1 else ''}), variant {full['variant']}",
             f"{'effect':<14}{'without, ms':>26}{'costs':>16}{'share':>8}{'RMSE':>11}"
             f"{'max diff':>11}"]
    for r in rows[1:]:
        if r["verdict"] == COSTS:
            cost = f"{r['cost_seconds'] * 1e3:.1f} ms"
            share = f"{r['cost_fraction'] * 100:.1f}%"
        else:
            cost, share = r["verdict"], "-"
        lines.append(f"{r['effect']:<14}{_ms_spread(r):>26}{cost:>16}{share:>8}"
                     f"{r['rmse']:>11.2e}{r['max_diff']:>11.2e}")
    if len(rows) == 1:
        lines.append("(the scene turns no effect on)")
    else:
        lines.append("costs: the difference of the medians, where every run with the effect "
                     "is slower than every run without it; within noise: the runs' ranges "
                     "overlap")
    return "\n".join(lines)
