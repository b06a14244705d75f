"""`make bench`, part 2: what a new machine and a new effect set cost to compile. Writes
bench/compile.json (--quick: bench/compile-quick.json).

1. Cold: `shadeline render scenes/default.toml -q` with SHADELINE_CACHE_DIR, NUMBA_CACHE_DIR
   and XDG_CACHE_HOME pointed at empty folders (a new machine: every kernel, variant and
   mesh cache empty), then the same command warm, --warm times (the median).
2. Each further effect set: with the caches warm from that run, default.toml with one effect
   added (fog, shadows, spot, area, fresnel, transparency, emission, attenuation, spectral: 16 wavelengths,
   anisotropy, profile, reflection, environment) and with
   the other shading modes: the first run of each (its variant compiles) and --warm runs
   after it; compile = first - median warm. Each variant's `--stats` effects are checked:
   it must turn on exactly the effect it is named for, on top of the default scene's.
3. `shadeline cost scenes/effects.toml` from empty caches (every variant `cost` renders
   compiles), and warm once after it (not with --quick unless --cost).

Every figure is the wall time of the whole process, as the user waits for it.

    python bench/bench_compile.py            # ~3-4 minutes on 2 cores with today's kernels
    python bench/bench_compile.py --quick    # cold, warm and two effect sets (~40 s)
    python bench/bench_compile.py --quick --only anisotropy profile   # those sets only
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

from common import (empty_cache_env, json_path, load_average, machine_facts,  # noqa: E402
                    shadeline_command, write_json)

DEFAULT = os.path.join(ROOT, "scenes", "default.toml")
EFFECTS = os.path.join(ROOT, "scenes", "effects.toml")

#: (name, kind, TOML appended to default.toml, --set overrides): one effect each on top of
#: default.toml's (ambient, diffuse, specular), or another shading mode
VARIANTS = (
    ("fog", "effect", '\n[fog]\nmode = "exp"\ndensity = 0.05\n', ()),
    ("shadows", "effect", "", ("lights[0].shadows=true",)),
    ("spot", "effect", '\n[[lights]]\ntype = "spot"\nposition = [0.0, 3.0, 0.0]\n'
                       'direction = [0.0, -1.0, 0.0]\ncutoff = 30.0\nintensity = 0.5\n', ()),
    ("area", "effect", '\n[[lights]]\ntype = "area"\nposition = [-2.0, 3.0, -1.0]\n'
                       'edge1 = [1.0, 0.0, 0.0]\nedge2 = [0.0, 0.0, 1.0]\nsamples = 4\n'
                       'intensity = 0.3\n', ()),
    ("fresnel", "effect", "", ('materials.plastic.fresnel="dielectric"',)),
    ("transparency", "effect", "", ("materials.plastic.opacity=0.6",)),
    ("emission", "effect", "", ("materials.plastic.emission=[0.05, 0.0, 0.0]",)),
    ("attenuation", "effect", "", ("lights[0].attenuation=[1.0, 0.05, 0.01]",)),
    ("spectral", "effect", "", ("render.wavelengths=16",)),
    ("anisotropy", "effect", "", ('materials.plastic.highlight="anisotropic"',
                                  "materials.plastic.shininess_u=10.0",
                                  "materials.plastic.shininess_v=200.0")),
    ("profile", "effect", "", ('lights[0].profile="' + os.path.join(
        ROOT, "scenes", "profiles", "downlight.ies").replace("\\", "/") + '"',
                               "lights[0].profile_up=[-0.6, -0.6, -0.5]")),
    ("reflection", "effect", "", ("materials.plastic.reflectivity=0.5",)),
    ("environment", "effect", '\n[environment]\ntop = [0.3, 0.5, 0.9]\n'
                              'bottom = [0.8, 0.8, 0.7]\n', ()),
    ("gouraud", "shading", "", ('render.shading="gouraud"',)),
    ("flat", "shading", "", ('render.shading="flat"',)),
)
QUICK_VARIANTS = ("fog", "shadows")


def first_run_profile(log, launched, wait_s=180):
    """What each process of the cold run compiled, from the logs its processes wrote to `log`
    (SHADELINE_COMPILE_LOG): the render's, then the warm-up process it started, waited for
    (up to `wait_s`: it goes on compiling for later scenes after the render ends). Times in
    seconds from the command's launch (`launched`, time.time()). None where the render wrote
    no log."""
    def read(name):
        try:
            with open(os.path.join(log, name)) as f:
                return json.load(f)
        except (OSError, ValueError):
            return None
    render = next((r for r in map(read, sorted(os.listdir(log)))
                   if r and r.get("argv", [None, None])[1:2] == ["render"]), None)
    if render is None:
        return None
    processes = [("render", render)]
    if render.get("warmup_pid"):
        deadline = time.time() + wait_s
        while ((warm := read(f"compiles-{render['warmup_pid']}.json")) is None
               and time.time() < deadline):
            time.sleep(0.5)
        if warm is not None:
            processes.append(("warm-up", warm))
    out = dict(processes=[])
    for role, record in processes:
        offset = record["began"] - launched
        out["processes"].append(dict(
            role=role, ended_s=round(offset + record["ended"], 3),
            compiles=[[name, round(offset + t0, 3), round(offset + t1, 3)]
                      for name, depth, t0, t1 in record["compiles"] if depth == 0]))
    return out


def timed(cmd, env, cwd):
    """(wall seconds, stdout) of one process; a failure stops the bench with its stderr."""
    t = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    seconds = time.perf_counter() - t
    if proc.returncode:
        sys.exit(f"error: {' '.join(cmd)}: exit {proc.returncode}\n{proc.stderr.strip()[-600:]}")
    return seconds, proc.stdout


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="two effect sets, no `cost`")
    ap.add_argument("--warm", type=int, default=None, help="warm runs each (default 3, quick 2)")
    ap.add_argument("--cost", action="store_true", help="time `cost` with --quick too")
    ap.add_argument("--only", nargs="+", metavar="NAME",
                    choices=[v[0] for v in VARIANTS],
                    help="only these effect sets (after the cold run; for development)")
    ap.add_argument("--json", help="default bench/compile.json (--quick: compile-quick.json)")
    args = ap.parse_args()
    warm_runs = args.warm or (2 if args.quick else 3)
    json_file = args.json or json_path("compile", args.quick)
    started, load_before = time.perf_counter(), load_average()
    machine = machine_facts()
    exe = shadeline_command()

    with tempfile.TemporaryDirectory() as folder:
        caches = os.path.join(folder, "caches")
        env = empty_cache_env(caches)
        out_png = os.path.join(folder, "out.png")

        # 1. Cold, then warm
        print("cold: shadeline render scenes/default.toml, empty caches", file=sys.stderr,
              flush=True)
        render = exe + ["render", DEFAULT, "-o", out_png, "-q"]
        log = os.path.join(folder, "compile-log")
        os.mkdir(log)
        launched = time.time()
        cold_s, _ = timed(render, dict(env, SHADELINE_COMPILE_LOG=log), folder)
        profile = first_run_profile(log, launched)
        warm = [timed(render, env, folder)[0] for _ in range(warm_runs)]
        _, stats = timed(render + ["--stats"], env, folder)
        base_effects = json.loads(stats)["effects"]
        cold = dict(command="shadeline render scenes/default.toml -q", seconds=cold_s,
                    warm_s=statistics.median(warm), warm_runs=warm,
                    compile_s=cold_s - statistics.median(warm), effects=base_effects,
                    variant=json.loads(stats).get("variant"), profile=profile)
        print(f"  cold {cold_s:.2f} s, warm {cold['warm_s']:.2f} s", file=sys.stderr)

        # 2. One further effect set at a time, the caches warm from the cold run
        variants = []
        for name, kind, extra, sets in VARIANTS:
            if (name not in args.only if args.only else
                    args.quick and name not in QUICK_VARIANTS):
                continue
            scene = os.path.join(folder, f"default-{name}.toml")
            with open(DEFAULT) as f:
                text = f.read()
            with open(scene, "w") as f:
                f.write(text + extra)
            cmd = exe + ["render", scene, "-o", out_png, "-q"] + [f"--set={s}" for s in sets]
            first_s, _ = timed(cmd, env, folder)
            runs = [timed(cmd, env, folder)[0] for _ in range(warm_runs)]
            _, stats = timed(cmd + ["--stats"], env, folder)
            stats = json.loads(stats)
            added = sorted(set(stats["effects"]) - set(base_effects))
            lost = sorted(set(base_effects) - set(stats["effects"]))
            if kind == "effect" and (added != [name] or lost):
                sys.exit(f"error: the {name} variant turns on {added} and off {lost}; "
                         f"expected only {name!r} added")
            row = dict(name=name, kind=kind, appended=extra.strip(), set=list(sets),
                       first_s=first_s, warm_s=statistics.median(runs), warm_runs=runs,
                       compile_s=first_s - statistics.median(runs), effects=stats["effects"],
                       variant=stats.get("variant"))
            variants.append(row)
            print(f"  + {name}: first {first_s:.2f} s, warm {row['warm_s']:.2f} s, compile "
                  f"{row['compile_s']:.2f} s ({row['variant']})", file=sys.stderr, flush=True)

        # 3. `cost` from empty caches, then warm
        cost_cold, cost_skipped = None, None
        if args.quick and not args.cost:
            cost_skipped = "not run (--quick)"
        else:
            print("cost: shadeline cost scenes/effects.toml, empty caches", file=sys.stderr,
                  flush=True)
            env = empty_cache_env(os.path.join(folder, "cost-caches"))
            cost = exe + ["cost", EFFECTS]
            seconds, report = timed(cost, env, folder)
            cost_cold = dict(command="shadeline cost scenes/effects.toml", seconds=seconds,
                             report=report.strip().splitlines())
            if not args.quick:
                cost_cold["warm_s"] = timed(cost, env, folder)[0]
            print(f"  cost cold {seconds:.1f} s" + (f", warm {cost_cold['warm_s']:.1f} s"
                                                   if "warm_s" in cost_cold else ""),
                  file=sys.stderr)

    load_after = load_average()
    print(f"\nfirst run on a new machine (scenes/default.toml, empty caches): {cold_s:.2f} s; "
          f"warm {cold['warm_s']:.2f} s (median of {warm_runs})")
    print("first run of a further effect set, caches warm (first - warm = compile):")
    for v in variants:
        print(f"  {'+ ' + v['name']:<16} {v['first_s']:6.2f} s - {v['warm_s']:5.2f} s = "
              f"{v['compile_s']:5.2f} s   {v['variant']}")
    if cost_cold:
        print(f"shadeline cost scenes/effects.toml, empty caches: {cost_cold['seconds']:.1f} s")
    print(f"load average {load_before[0]:.2f} before, {load_after[0]:.2f} after "
          f"({time.perf_counter() - started:.0f} s)")

    from targets import evaluate
    result = dict(bench="compile", quick=args.quick, machine=machine,
                  load_average_at_start=load_before, load_average_at_end=load_after,
                  warm_runs=warm_runs, cold=cold, variants=variants, cost_cold=cost_cold,
                  cost_skipped=cost_skipped, seconds=time.perf_counter() - started)
    result["targets"] = evaluate("compile", result)
    write_json(json_file, result)


if __name__ == "__main__":
    main()
