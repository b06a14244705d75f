"""Large images bench (part of `make bench`): issue 10's targets. A sphere over a plane
rendered by `shadeline render -o out.exr --half -q --stats` at a row of sizes, each in a
process of its own that reports its peak resident memory (`bands.peak_resident_bytes`, the
kernel's high-water mark of the whole process) and its wall time:

- 4096², 8192², 16384² and 32768² (--quick: 1024², 2048², 4096²), at the default
  --max-memory (half the available memory): an image whose buffers fit is rendered in one
  piece, a larger one in bands streamed to the file.
- Targets (bench/targets.py): the 32768² render's peak memory <= 2 GiB; its throughput
  (pixels per second, of the whole process) within 1.3x of the 4096² render's; the cost
  linear in pixels (the log-log slope of seconds against pixels, 4096² to 32768²).

Every size is run once (the largest takes minutes and writes a file of a few GB on a loaded
machine: one run of it is the row); --repeat N runs the sizes below 16384² N times and keeps
the median. Writes bench/bands.json (--quick: bench/bands-quick.json).
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

from common import json_path, load_average, machine_facts, write_json  # noqa: E402

SIZES = (4096, 8192, 16384, 32768)
QUICK_SIZES = (1024, 2048, 4096)

SCENE = """\
[render]
width = 1024
height = 1024
[camera]
position = [0.0, 1.5, 5.0]
look_at = [0.0, 0.0, 0.0]
[ambient]
intensity = 0.2
[materials.red]
color = [0.9, 0.3, 0.2]
specular = 0.5
shininess = 40.0
[[lights]]
type = "directional"
direction = [-0.3, -1.0, -0.5]
[[objects]]
primitive = "sphere"
material = "red"
[[objects]]
primitive = "plane"
scale = [6.0, 1.0, 6.0]
translate = [0.0, -1.0, 0.0]
"""

#: the child: the CLI in this process, then its exit status, peak memory and wall time
MEASURE = textwrap.dedent("""
    import sys, time
    started = time.perf_counter()
    import cli.main
    try:
        cli.main.main(sys.argv[2:])
        status = 0
    except SystemExit as e:
        status = e.code or 0
    with open(sys.argv[1], "w") as f:
        from renderer.bands import peak_resident_bytes
        f.write(f"{status} {peak_resident_bytes()} "
                f"{time.perf_counter() - started}")
""")


def run(folder, scene, size, extra=()):
    """One render at size x size in a process of its own: its figures."""
    out = os.path.join(folder, "out.exr")
    report = os.path.join(folder, "report.txt")
    command = [sys.executable, "-c", MEASURE, report, "render", scene, "-o", out, "--half",
               "-q", "--stats", "--width", str(size), "--height", str(size), *extra]
    t = time.perf_counter()
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if done.returncode != 0:
        raise RuntimeError(f"{size}x{size}: exit {done.returncode}: {done.stderr.strip()}")
    status, peak, inside = open(report).read().split()
    stats = json.loads(done.stdout)
    row = dict(size=size, pixels=size * size, wall_s=wall, inside_s=float(inside),
               peak_rss_bytes=int(peak), bands=stats["bands"], file_bytes=os.path.getsize(out),
               seconds={k: v for k, v in stats["seconds"].items()})
    os.remove(out)
    return row


def slope(rows):
    """The least-squares slope of log(seconds) against log(pixels)."""
    xs = [math.log(r["pixels"]) for r in rows]
    ys = [math.log(r["wall_s"]) for r in rows]
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="sizes 1024² to 4096²")
    ap.add_argument("--sizes", type=lambda t: tuple(int(v) for v in t.split(",")),
                    help="comma-separated sides (default 4096,8192,16384,32768)")
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs of each size below 16384², the median kept (default 1)")
    ap.add_argument("--json", help="default bench/bands.json (--quick: bench/bands-quick.json)")
    args = ap.parse_args()
    sizes = args.sizes or (QUICK_SIZES if args.quick else SIZES)
    args.json = args.json or json_path("bands", args.quick)
    started, load_before = time.perf_counter(), load_average()

    rows = []
    with tempfile.TemporaryDirectory() as folder:
        scene = os.path.join(folder, "sphere_over_plane.toml")
        with open(scene, "w") as f:
            f.write(SCENE)
        run(folder, scene, 256)                   # warm the kernel cache; not a row
        for size in sizes:
            runs = [run(folder, scene, size)
                    for _ in range(args.repeat if size < 16384 else 1)]
            row = sorted(runs, key=lambda r: r["wall_s"])[len(runs) // 2]
            row["runs_s"] = [r["wall_s"] for r in runs]
            row["pixels_per_s"] = row["pixels"] / row["wall_s"]
            rows.append(row)
            print(f"{size:>6}²  {row['wall_s']:8.2f} s  {row['pixels_per_s'] / 1e6:7.2f} Mpx/s  "
                  f"peak {row['peak_rss_bytes'] / 2**30:5.2f} GiB  bands {row['bands']:>4}  "
                  f"file {row['file_bytes'] / 2**20:8.1f} MiB", flush=True)

    data = dict(bench="bands", quick=args.quick, machine=machine_facts(),
                load_average_at_start=load_before, load_average_at_end=load_average(),
                scene=SCENE, command="shadeline render SCENE -o out.exr --half -q --stats "
                                     "--width N --height N",
                peak_memory="VmHWM of /proc/self/status (bands.peak_resident_bytes)",
                rows=rows, slope=slope(rows) if len(rows) > 1 else None,
                seconds=time.perf_counter() - started)
    from targets import evaluate
    data["targets"] = evaluate("bands", data)
    for t in data["targets"]:
        print(f"  {t['target']}: {t['measured']} -> "
              f"{'not measured' if t['passed'] is None else 'pass' if t['passed'] else 'FAIL'}")
    write_json(args.json, data)


if __name__ == "__main__":
    main()
