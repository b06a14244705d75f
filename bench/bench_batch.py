"""`make bench`, part 6: many images from one command (issue 9's targets). Prints the tables
and writes bench/batch.json (--quick: bench/batch-quick.json).

The scene is the seed's shiny sphere (bench/common.py's SCENE) turning about its axis, one
[animation] track: frame f is rotated by 5(f - 1) degrees.

- Sequence against processes: 12 frames of 320x240 (5,120 triangles) as one
  `shadeline render SCENE --frames 1-12 -o f_##.png -q`, against 12 processes
  `shadeline render SCENE --frames F -o f_##.png -q` one after another (their wall times
  summed), alternated round by round.
- Per frame in a sequence: in one Python process, renderer.batch's plan and run of 24 frames
  (every frame validated, rendered with the reuse between frames, written as PNG on the
  writer thread, stats) divided by 24, against the same 24 frame scenes, made beforehand,
  each as `renderer.render(scene)` and `renderer.write_image(path, rgba)`; alternated.
- Worker processes: the same sphere with 81,920 triangles at 320x240, a frame whose time is
  single-threaded-bound (turning, it rebuilds its world geometry each frame, in serial numpy;
  the bench records the frame at 1 and 2 threads to show it). Frames per second of
  `shadeline render ... --jobs 2 --stats` against `--jobs 1`, each taken as the images come
  out (a line of stats each), from the image a quarter of the way in to the last, so that
  the start of the processes is left out; alternated round by round.
- A Dask cluster: 2 single-threaded workers and a scheduler on 127.0.0.1 (distributed's
  LocalCluster, processes), warmed by one run; `shadeline render ... --scheduler ADDRESS`
  against `--jobs 2`, rates taken as above, alternated.

    python bench/bench_batch.py            # the full run (a few minutes on 2 cores)
    python bench/bench_batch.py --quick    # fewer rounds and frames (about a minute)
"""
import argparse
import logging
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(1, ROOT)

from common import (json_path, load_average, machine_facts, scene_text,  # noqa: E402
                    shadeline_command, write_json)

TURN = """
[animation]
start = 1
end = 240
[[animation.tracks]]
path = "objects[0].rotate"
frames = [1, 241]
values = [[0.0, 0.0, 0.0], [0.0, 1200.0, 0.0]]
"""
SEQUENCE = dict(width=320, height=240, shading="phong", cull="true", subdivisions=4)
SERIAL = dict(width=320, height=240, shading="phong", cull="true", subdivisions=6)


def write_scene(folder, name, params):
    path = os.path.join(folder, name)
    with open(path, "w") as f:
        f.write(scene_text(params) + TURN)
    return path


def run(args, folder):
    """Seconds of one `shadeline render ARGS` process."""
    t = time.perf_counter()
    proc = subprocess.run(shadeline_command() + ["render", *args], cwd=folder,
                          capture_output=True, text=True)
    seconds = time.perf_counter() - t
    if proc.returncode:
        raise RuntimeError(f"shadeline render {' '.join(args)}: exit {proc.returncode}: "
                           f"{proc.stderr.strip()[-400:]}")
    return seconds


def spread(times):
    return dict(median_s=statistics.median(times), min_s=min(times), max_s=max(times),
                runs=times)


# -------------------------------------------------------------------------------------------

def sequence_vs_processes(folder, frames, rounds):
    scene = write_scene(folder, "turn-5120.toml", SEQUENCE)
    one, separate = [], []
    run([scene, "--frames", "1", "-o", "warm_##.png", "-q"], folder)       # warm the caches
    for _ in range(rounds):
        one.append(run([scene, "--frames", f"1-{frames}", "-o", "a_##.png", "-q"], folder))
        separate.append(sum(run([scene, "--frames", str(f), "-o", "b_##.png", "-q"], folder)
                            for f in range(1, frames + 1)))
    return dict(frames=frames, size="320x240", triangles=5120,
                one_process=spread(one), separate_processes=spread(separate),
                ratio=statistics.median(one) / statistics.median(separate),
                command=f"shadeline render turn.toml --frames 1-{frames} -o a_##.png -q")


def per_frame_in_sequence(folder, frames, rounds):
    import renderer
    from renderer import animation, batch
    from renderer.render_file import ImageOptions
    scene_path = write_scene(folder, "turn-seq.toml", SEQUENCE)
    options = ImageOptions()
    first = renderer.load_scene(scene_path)
    scenes = [animation.frame_scene(first, f) for f in range(1, frames + 1)]
    out = os.path.join(folder, "seq")
    os.makedirs(out, exist_ok=True)

    def sequence():
        t = time.perf_counter()
        plan = batch.plan([scene_path], options, frames=f"1-{frames}",
                          pattern=os.path.join(out, "s_###.png"))
        failures = batch.run(plan.jobs, options)
        assert not failures, failures
        return (time.perf_counter() - t) / frames

    def repeated():
        t = time.perf_counter()
        for i, scene in enumerate(scenes):
            result = renderer.render(scene)
            renderer.write_image(os.path.join(out, f"r_{i:03d}.png"), result.rgba)
        return (time.perf_counter() - t) / frames
    sequence(), repeated()                                             # warm-up
    seq, rep = [], []
    for _ in range(rounds):
        seq.append(sequence())
        rep.append(repeated())
    return dict(frames=frames, size="320x240", triangles=5120, sequence=spread(seq),
                render_and_write=spread(rep),
                ratio=statistics.median(seq) / statistics.median(rep))


def thread_scaling(scene_path, frames=12):
    """The serial scene's frame at 1 and at 2 threads (what makes it single-threaded-bound)."""
    from renderer import animation, jit, pipeline
    from renderer.scene_file import load_scene
    first = load_scene(scene_path)
    out = {}
    for threads in (1, 2):
        jit.set_threads(threads)
        pipeline.REUSE.clear()
        times = []
        for f in range(1, frames + 1):
            scene = animation.frame_scene(first, f)
            t = time.perf_counter()
            pipeline.render(scene)
            times.append(time.perf_counter() - t)
        out[str(threads)] = spread(times[2:])
    jit.set_threads(os.cpu_count() or 1)
    return out


def steady_rate(args, folder, frames, label):
    """Frames per second of one `shadeline render ARGS --stats` run of `frames` frames, as
    the images come out: from the image a quarter of the way in to the last (the workers'
    start and first frames left out), and over the whole command."""
    cmd = shadeline_command() + ["render", *args, "--frames", f"1-{frames}", "--stats",
                                 "-o", f"{label}_###.png"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    stamps = [time.perf_counter() for _ in iter(proc.stdout.readline, "")]
    err = proc.stderr.read()
    if proc.wait() or len(stamps) != frames:
        raise RuntimeError(f"{' '.join(cmd)}: exit {proc.returncode}, {len(stamps)} images: "
                           f"{err.strip()[-400:]}")
    total = time.perf_counter() - t0
    k = frames // 4
    return dict(frames_per_second=(frames - 1 - k) / (stamps[-1] - stamps[k]),
                whole_command_fps=frames / total)


def jobs_and_cluster(folder, frames, rounds, with_dask):
    scene = write_scene(folder, "turn-81920.toml", SERIAL)
    run([scene, "--frames", "1-2", "-o", "warm_##.png", "-q", "--jobs", "2"], folder)
    out = {"scene": "the seed's sphere, 81,920 triangles, 320x240, turning",
           "threads": thread_scaling(scene), "frames": frames}
    cluster = None
    if with_dask:
        from distributed import Client, LocalCluster
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None,
                               silence_logs=logging.ERROR)
        Client(cluster).wait_for_workers(2)
        run([scene, "--frames", "1-4", "-o", "warm_##.png", "-q", "--scheduler",
             cluster.scheduler_address], folder)
    rows = {"jobs_1": [], "jobs_2": [], "dask": []}
    try:
        for r in range(rounds):
            rows["jobs_1"].append(steady_rate([scene, "-q", "--jobs", "1"], folder, frames,
                                              f"j1_{r}"))
            rows["jobs_2"].append(steady_rate([scene, "-q", "--jobs", "2"], folder, frames,
                                              f"j2_{r}"))
            if cluster is not None:
                rows["dask"].append(steady_rate([scene, "-q", "--scheduler",
                                                 cluster.scheduler_address], folder, frames,
                                                f"dk_{r}"))
    finally:
        if cluster is not None:
            cluster.close()

    def merge(runs):
        rates = [x["frames_per_second"] for x in runs]
        return dict(frames_per_second=statistics.median(rates), min=min(rates),
                    max=max(rates), runs=rates,
                    whole_command_fps=statistics.median(x["whole_command_fps"] for x in runs))
    out["jobs_1"], out["jobs_2"] = merge(rows["jobs_1"]), merge(rows["jobs_2"])
    out["jobs_speedup"] = out["jobs_2"]["frames_per_second"] / out["jobs_1"]["frames_per_second"]
    if rows["dask"]:
        out["dask"] = merge(rows["dask"])
        out["dask_over_jobs_2"] = (out["jobs_2"]["frames_per_second"]
                                   / out["dask"]["frames_per_second"])
        out["cluster"] = "distributed.LocalCluster: 2 worker processes, 1 thread each, 127.0.0.1"
    else:
        out["dask_skipped"] = "--no-dask"
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer rounds and frames")
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask cluster row")
    ap.add_argument("--json", help="where to write (default bench/batch.json, --quick "
                                   "bench/batch-quick.json)")
    args = ap.parse_args()
    rounds = 2 if args.quick else 5
    frames = 24 if args.quick else 60
    started, load_before = time.perf_counter(), load_average()
    machine = machine_facts()
    with tempfile.TemporaryDirectory() as folder:
        print("  12 frames: one process against 12", file=sys.stderr, flush=True)
        processes = sequence_vs_processes(folder, 12, rounds)
        print("  per frame in a sequence", file=sys.stderr, flush=True)
        sequence = per_frame_in_sequence(folder, 24, rounds + 1)
        print("  --jobs 2 against --jobs 1" + ("" if args.no_dask else ", and a Dask cluster"),
              file=sys.stderr, flush=True)
        workers = jobs_and_cluster(folder, frames, rounds, not args.no_dask)
    load_after = load_average()
    print(f"\n12 frames of 320x240: one process {processes['one_process']['median_s']:.2f} s, "
          f"12 processes {processes['separate_processes']['median_s']:.2f} s: "
          f"{processes['ratio']:.2f}x")
    print(f"per frame: in a sequence {sequence['sequence']['median_s'] * 1e3:.1f} ms, render "
          f"+ write {sequence['render_and_write']['median_s'] * 1e3:.1f} ms: "
          f"{sequence['ratio']:.2f}x")
    t = workers["threads"]
    print(f"the serial scene's frame: {t['1']['median_s'] * 1e3:.1f} ms at 1 thread, "
          f"{t['2']['median_s'] * 1e3:.1f} ms at 2")
    print(f"--jobs 1 {workers['jobs_1']['frames_per_second']:.1f} fps, --jobs 2 "
          f"{workers['jobs_2']['frames_per_second']:.1f} fps: {workers['jobs_speedup']:.2f}x")
    if "dask" in workers:
        print(f"Dask, 2 workers {workers['dask']['frames_per_second']:.1f} fps: --jobs 2 is "
              f"{workers['dask_over_jobs_2']:.2f}x its rate")
    print(f"load average {load_before[0]:.2f} before, {load_after[0]:.2f} after "
          f"({time.perf_counter() - started:.0f} s)")

    from targets import evaluate
    result = dict(bench="batch", quick=args.quick, machine=machine,
                  load_average_at_start=load_before, load_average_at_end=load_after,
                  rounds=rounds, processes=processes, sequence=sequence, workers=workers,
                  seconds=time.perf_counter() - started)
    result["targets"] = evaluate("batch", result)
    write_json(args.json or json_path("batch", args.quick), result)


if __name__ == "__main__":
    main()
