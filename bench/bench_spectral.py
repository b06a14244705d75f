"""Spectral bench (part of `make bench`): what 16 bands cost against the RGB frame, and that
the RGB frame is what it was before spectral rendering landed (issue 12's targets). Writes
bench/spectral.json (--quick: bench/spectral-quick.json, 960x540, fewer rounds).

1. Bands: scenes/gold.toml (three metals of tabulated n, k: Fresnel per band at every
   point, the dearest case) and docs/accuracy/scenes/spectral.toml (saturated diffuse
   colours, gold, a blackbody lamp: the accuracy study's scene), each with
   `render.wavelengths` = 3 and = 16, timed as `renderer.render(scene)` again on its loaded
   scene in this process, interleaved 3 16 16 3 3 16 ... (each order as often: the
   machine's drift and whatever the first of a pair leaves behind hit both alike).
2. RGB before and now: scenes/default.toml and scenes/effects.toml (every RGB effect) in
   worker processes, PROCESSES importing this tree's renderer and as many the tree of
   BASELINE (main just before spectral rendering landed: the first parent of the commit that
   brought renderer/spectral.py onto main's first-parent line, `git archive`d into the cache
   folder once), each pair told in turn to render two frames back to back, the second
   counted (BURST), before now now before before now ...; the same scene, the same
   settings, the same interpreter and libraries. Several
   processes a side, because one process's frames share its accidents (where its arrays and
   threads landed): two single processes of the same tree differ by up to 10 % here. Each
   worker also hashes the rgba of its warm-up render: all the images must be the same bytes.

    python bench/bench_spectral.py                 # 1920x1080, 12 rounds, 3 processes a side
    python bench/bench_spectral.py --quick         # 960x540, 6 rounds, 2 processes a side
    python bench/bench_spectral.py --baseline REF  # another commit to compare RGB against
"""
import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(1, ROOT)

from common import json_path, load_average, machine_facts, write_json  # noqa: E402

#: (scene file relative to the repo) for the band count's cost
BAND_SCENES = ("scenes/gold.toml", "docs/accuracy/scenes/spectral.toml")
BANDS = (3, 16)
#: RGB scenes for before against now (files the baseline reads too)
RGB_SCENES = ("scenes/default.toml", "scenes/effects.toml")
#: the workers of part 2, in the order of the even rounds (odd rounds: reversed)
ORDER = ("before", "now")
#: frames a worker renders back to back at its turn in part 2; only the last is counted (on
#: a 2-core virtual machine a frame that follows the other worker's turn, 10 ms or more of
#: idling, ran at about one core's speed: bench_render.BURST)
BURST = 2
#: the file whose first commit is the spectral feature's
FEATURE_FILE = "renderer/spectral.py"

# A worker: imports the renderer of the tree given as its argument, then answers one JSON
# line per command line (load: render once, report effects, variant and the image's digest;
# frame: render once, report the seconds). Replies go to the real stdout, anything the
# renderer prints to stderr.
WORKER = r"""
import hashlib, json, sys, time
tree = sys.argv[1]
sys.path.insert(0, tree)
reply_to, sys.stdout = sys.stdout, sys.stderr
import numpy as np
import renderer
scenes = {}
for line in sys.stdin:
    command = json.loads(line)
    if command["op"] == "load":
        scene = renderer.load_scene(command["path"], command["overrides"])
        result = renderer.render(scene)
        scenes[command["path"]] = scene
        rgba = np.ascontiguousarray(result.rgba)
        reply = dict(effects=list(result.stats["effects"]),
                     variant=result.stats.get("variant"),
                     wavelengths=result.stats.get("wavelengths", 3),
                     digest=hashlib.sha256(rgba.tobytes()).hexdigest(),
                     shape=list(rgba.shape), dtype=str(rgba.dtype),
                     renderer=renderer.__file__)
    else:
        scene = scenes[command["path"]]
        times = []
        for _ in range(command.get("count", 1)):
            started = time.perf_counter()
            renderer.render(scene)
            times.append(time.perf_counter() - started)
        reply = dict(seconds=times[-1], times=times)
    reply_to.write(json.dumps(reply) + "\n")
    reply_to.flush()
"""


def git(*args):
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=60, check=True).stdout.strip()


def baseline_commit(ref=None):
    """The commit to compare RGB frames against: `ref`, else main just before FEATURE_FILE
    landed: the first parent of the commit that added it on the first-parent line (the
    feature's merge; the feature branch's own base lacks what main gained meanwhile)."""
    if ref:
        return git("rev-parse", "--verify", f"{ref}^{{commit}}")
    added = git("log", "--first-parent", "--diff-filter=A", "--format=%H", "--",
                FEATURE_FILE).splitlines()
    if not added:
        raise RuntimeError(f"no commit adds {FEATURE_FILE}")
    return git("rev-parse", f"{added[-1]}^1")


def baseline_tree(commit):
    """The baseline's renderer/, cli/ and scenes/, extracted once into the cache folder
    (Numba's caches of its kernels then persist between runs)."""
    from renderer.cache import cache_dir
    folder = cache_dir() / "bench-baseline" / commit[:12]
    if (folder / "renderer" / "__init__.py").is_file():
        return str(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    temp = tempfile.mkdtemp(dir=folder.parent, prefix=f".{commit[:12]}-")
    try:
        archive = subprocess.run(["git", "archive", "--format=tar", commit, "renderer", "cli",
                                  "scenes"], cwd=ROOT, capture_output=True, timeout=120,
                                 check=True).stdout
        with tarfile.open(fileobj=__import__("io").BytesIO(archive)) as tar:
            tar.extractall(temp, filter="data")
        os.replace(temp, folder)
    finally:
        if os.path.exists(temp):
            shutil.rmtree(temp)
    return str(folder)


class Worker:
    """A process rendering with the renderer of `tree`."""

    def __init__(self, tree):
        self.tree = tree
        self.process = subprocess.Popen([sys.executable, "-c", WORKER, tree],
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                        text=True, cwd=tree)

    def ask(self, **command):
        self.process.stdin.write(json.dumps(command) + "\n")
        self.process.stdin.flush()
        line = self.process.stdout.readline()
        if not line:
            raise RuntimeError(f"the worker of {self.tree} stopped (exit "
                               f"{self.process.wait()})")
        return json.loads(line)

    def close(self):
        self.process.stdin.close()
        self.process.wait(timeout=60)


def bench_bands(args):
    """Part 1: per scene, the frames at each band count, interleaved."""
    import renderer
    out = []
    for path in BAND_SCENES:
        scenes = {n: renderer.load_scene(os.path.join(ROOT, path), args.size + [
            f"render.wavelengths={n}"]) for n in BANDS}
        stats = {n: renderer.render(scene).stats for n, scene in scenes.items()}   # warm-up
        frames = {n: [] for n in BANDS}
        for i in range(args.repeat):
            for n in (BANDS if i % 2 == 0 else BANDS[::-1]):
                scene = scenes[n]
                started = time.perf_counter()
                renderer.render(scene)
                frames[n].append(time.perf_counter() - started)
        medians = {n: statistics.median(ts) for n, ts in frames.items()}
        print(f"  {path}: " + ", ".join(
            f"{n} bands {medians[n] * 1e3:.1f} ms [{min(frames[n]) * 1e3:.1f}–"
            f"{max(frames[n]) * 1e3:.1f}] ({', '.join(stats[n]['effects'])})" for n in BANDS)
            + f"; 16 / 3 = {medians[16] / medians[3]:.2f}", flush=True)
        out.append(dict(scene=path, frames={str(n): frames[n] for n in BANDS},
                        medians={str(n): medians[n] for n in BANDS},
                        effects={str(n): stats[n]["effects"] for n in BANDS},
                        variants={str(n): stats[n].get("variant") for n in BANDS},
                        wavelengths={str(n): stats[n].get("wavelengths") for n in BANDS},
                        triangles=stats[3].get("triangles")))
    return out


def bench_rgb(args, tree):
    """Part 2: per RGB scene, frames rendered by the baseline's renderer and by this tree's,
    in args.processes workers a side, interleaved, and their warm-up images' digests."""
    pairs = [{"before": Worker(tree), "now": Worker(ROOT)} for _ in range(args.processes)]
    assert all(tuple(p) == ORDER for p in pairs)
    out = []
    try:
        for path in RGB_SCENES:
            full = os.path.join(ROOT, path)
            loaded = [{k: w.ask(op="load", path=full, overrides=args.size)
                       for k, w in p.items()} for p in pairs]
            for p, answers in zip(pairs, loaded):
                for k, w in p.items():
                    if not os.path.realpath(answers[k]["renderer"]).startswith(
                            os.path.realpath(w.tree)):
                        raise RuntimeError(f"the {k} worker imported {answers[k]['renderer']}, "
                                           f"not the renderer of {w.tree}")
            # Each round: every pair in turn, its two sides in alternating order.
            frames = {k: [] for k in ORDER}
            per_process = [{k: [] for k in ORDER} for _ in pairs]
            for i in range(args.repeat):
                for p, mine in zip(pairs, per_process):
                    for k in (ORDER if i % 2 == 0 else ORDER[::-1]):
                        # The burst's first frame follows the other worker's turn: not counted.
                        t = p[k].ask(op="frame", path=full, count=BURST)["times"][-1]
                        frames[k].append(t)
                        mine[k].append(t)
            medians = {k: statistics.median(ts) for k, ts in frames.items()}
            digests = {k: sorted({a[k]["digest"] for a in loaded}) for k in ORDER}
            same = len(digests["before"]) == 1 and digests["before"] == digests["now"]
            process_medians = {k: [statistics.median(m[k]) for m in per_process] for k in ORDER}
            print(f"  {path}: before {medians['before'] * 1e3:.1f} ms, now "
                  f"{medians['now'] * 1e3:.1f} ms; now / before = "
                  f"{medians['now'] / medians['before']:.3f} (per process: before "
                  + ", ".join(f"{t * 1e3:.1f}" for t in process_medians["before"])
                  + "; now " + ", ".join(f"{t * 1e3:.1f}" for t in process_medians["now"])
                  + f" ms); images {'the same bytes' if same else 'DIFFER'}", flush=True)
            out.append(dict(scene=path, frames=frames, medians=medians,
                            processes=len(pairs), process_medians=process_medians,
                            effects={k: v["effects"] for k, v in loaded[0].items()},
                            variants={k: v["variant"] for k, v in loaded[0].items()},
                            digests={k: v[0] for k, v in digests.items()},
                            identical=same))
    finally:
        for p in pairs:
            for w in p.values():
                w.close()
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="960x540, 6 rounds")
    ap.add_argument("--repeat", type=int, default=None, help="rounds (default 12, quick 6; even: both orders as often)")
    ap.add_argument("--width", type=int, default=None)
    ap.add_argument("--height", type=int, default=None)
    ap.add_argument("--baseline", default=None, metavar="REF",
                    help=f"the commit to compare RGB frames against (default: the parent of "
                         f"the commit that added {FEATURE_FILE})")
    ap.add_argument("--no-baseline", action="store_true", help="skip part 2")
    ap.add_argument("--processes", type=int, default=None,
                    help="worker processes a side in part 2 (default 3, quick 2)")
    ap.add_argument("--json", help="default bench/spectral.json (--quick: spectral-quick.json)")
    args = ap.parse_args()
    args.repeat = args.repeat or (6 if args.quick else 12)
    args.processes = args.processes or (2 if args.quick else 3)
    args.width = args.width or (960 if args.quick else 1920)
    args.height = args.height or (540 if args.quick else 1080)
    args.size = [f"render.width={args.width}", f"render.height={args.height}"]
    args.json = args.json or json_path("spectral", args.quick)
    started, load_before = time.perf_counter(), load_average()
    machine = machine_facts()
    from renderer import jit

    print(f"spectral at {args.width}x{args.height}, median of {args.repeat} interleaved frames")
    bands = bench_bands(args)
    baseline, rgb = {}, []
    if args.no_baseline:
        baseline["skipped"] = "--no-baseline"
    else:
        try:
            baseline["commit"] = baseline_commit(args.baseline)
            baseline["chosen"] = (f"`--baseline {args.baseline}`" if args.baseline else
                                  f"main just before `{FEATURE_FILE}` landed (the first "
                                  f"parent of its merge)")
            baseline["subject"] = git("log", "-1", "--format=%s", baseline["commit"])
            tree = baseline_tree(baseline["commit"])
        except (RuntimeError, OSError, subprocess.SubprocessError) as e:
            baseline["skipped"] = f"no baseline tree: {e}"
        else:
            print(f"RGB before ({baseline['commit'][:12]}) and now")
            rgb = bench_rgb(args, tree)
    load_after = load_average()
    print(f"load average {load_before[0]:.2f} before, {load_after[0]:.2f} after "
          f"({time.perf_counter() - started:.0f} s)")
    result = dict(bench="spectral", quick=args.quick, machine=machine, threads=jit.get_threads(),
                  load_average_at_start=load_before, load_average_at_end=load_after,
                  resolution=[args.width, args.height], repeat=args.repeat, bands=bands,
                  baseline=baseline, rgb=rgb, seconds=time.perf_counter() - started)
    from targets import evaluate
    result["targets"] = evaluate("spectral", result)
    write_json(args.json, result)


if __name__ == "__main__":
    main()
