"""PNG write bench (part of `make bench`): `renderer.write_image` at several PNG settings
against OpenImageIO's own write of the same already-encoded 8-bit array.

Two rendered 1080p frames (scenes/default.toml and scenes/effects.toml at 1920 x 1080) are
rendered once. Then, interleaved round by round so the machine's noise hits every row alike,
each row writes the frame to PNG and is timed:

- "OpenImageIO ..." rows: `ImageOutput` writing the uint8 RGBA array `renderer.srgb` made,
  at OpenImageIO's defaults (compression level 6, libpng's adaptive filter); once telling
  it the alpha is straight (the bytes written are the array's, as write_image's), once at
  every default (it then un-premultiplies colour by alpha in float first).
  A third row writes it at the settings write_image ships (output.WRITE_SETTINGS): the
  difference to write_image's own row at those settings is what the project adds.
- "write_image ..." rows: the whole of `renderer.write_image(path, rgba_float)` (checks, the
  sRGB encoding, metadata, the temporary file and the rename) with output.WRITE_SETTINGS
  set to each candidate; "as before" is the numpy encoding it replaced, at the defaults.

Prints the median (min-max) of --repeat writes and the file size per row, the ratio of each
write_image row to OpenImageIO's straight-alpha default write, and writes bench/write.json.
"""
import argparse
import json
import os
import statistics
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(1, ROOT)

from common import json_path, machine_facts  # noqa: E402

FRAMES = (("default", "scenes/default.toml"), ("effects", "scenes/effects.toml"))
NONE, SUB, UP, PAETH = 8, 16, 32, 128     # libpng's PNG_FILTER_* bits for `png:filter`
CANDIDATES = (
    ("defaults (level 6, adaptive)", ()),
    ("level 1", (("png:compressionLevel", 1),)),
    ("level 3", (("png:compressionLevel", 3),)),
    ("filter none", (("png:filter", NONE),)),
    ("level 1, filter none", (("png:compressionLevel", 1), ("png:filter", NONE))),
    ("level 2, filter none", (("png:compressionLevel", 2), ("png:filter", NONE))),
    ("level 4, filter none", (("png:compressionLevel", 4), ("png:filter", NONE))),
    ("level 5, filter none", (("png:compressionLevel", 5), ("png:filter", NONE))),
    ("level 9, filter none", (("png:compressionLevel", 9), ("png:filter", NONE))),
    ("level 1, filter sub", (("png:compressionLevel", 1), ("png:filter", SUB))),
    ("level 1, filter up", (("png:compressionLevel", 1), ("png:filter", UP))),
    ("level 1, filter paeth", (("png:compressionLevel", 1), ("png:filter", PAETH))),
)
BASELINE = "OpenImageIO, defaults, straight alpha"


def numpy_quantize(rgba, bits=8, channels=4):
    """The encoding write_image used before renderer.srgb: float64 numpy over the image."""
    import numpy as np
    from renderer.output import srgb_encode
    scale, dtype = (65535, np.uint16) if bits == 16 else (255, np.uint8)
    clamped = np.clip(rgba, 0.0, 1.0)
    encoded = np.concatenate([srgb_encode(clamped[..., :3]), clamped[..., 3:]], axis=2)
    return np.rint(encoded * scale).astype(dtype)[..., :channels]


def oiio_write(path, pixels, straight_alpha, settings=()):
    """OpenImageIO's own PNG write of a uint8 (H, W, 4) array, its defaults otherwise."""
    import OpenImageIO as oiio
    h, w, c = pixels.shape
    out = oiio.ImageOutput.create(path)
    spec = oiio.ImageSpec(w, h, c, oiio.UINT8)
    if straight_alpha:
        spec.attribute("oiio:UnassociatedAlpha", 1)
    for key, value in settings:
        spec.attribute(key, value)
    if not (out.open(path, spec) and out.write_image(pixels) and out.close()):
        raise RuntimeError(oiio.geterror())


def rows_for(frame, folder, metadata):
    """(name, write()) for every row of one frame; write() leaves its file at `path`."""
    from renderer import jit, output, srgb
    rgba, encoded = frame["rgba"], frame["encoded"]
    path = os.path.join(folder, f"{frame['name']}.png")

    def project(settings, quantize=srgb.quantize):
        def write():
            saved, output.WRITE_SETTINGS["png"] = output.WRITE_SETTINGS["png"], settings
            saved_quantize, srgb.quantize = srgb.quantize, quantize
            try:
                output.write_image(path, rgba, metadata=metadata)
            finally:
                output.WRITE_SETTINGS["png"], srgb.quantize = saved, saved_quantize
        return write

    rows = [(BASELINE, lambda: oiio_write(path, encoded, True)),
            ("OpenImageIO, every default (un-premultiplies)", lambda: oiio_write(path, encoded, False)),
            ("OpenImageIO, straight alpha, write_image's settings",
             lambda: oiio_write(path, encoded, True, output.WRITE_SETTINGS["png"])),
            ("write_image as before (numpy encoding, defaults)", project((), numpy_quantize))]
    rows += [(f"write_image, {name}", project(settings)) for name, settings in CANDIDATES]
    return rows, path


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=None,
                    help="timed writes per row (default 9; --quick 3)")
    ap.add_argument("--quick", action="store_true", help="3 writes per row")
    ap.add_argument("--json", help="default bench/write.json (--quick: bench/write-quick.json)")
    args = ap.parse_args()
    args.repeat = args.repeat or (3 if args.quick else 9)
    args.json = args.json or json_path("write", args.quick)
    import numpy as np
    import renderer
    from renderer import jit, output, srgb
    started, load_before = time.perf_counter(), list(os.getloadavg())

    # Render each frame once; encode it once for OpenImageIO's own rows
    frames = []
    for name, scene in FRAMES:
        loaded = renderer.load_scene(os.path.join(ROOT, scene), ["render.width=1920", "render.height=1080"])
        rgba = renderer.render(loaded).rgba
        frames.append(dict(name=name, scene=scene, rgba=rgba, encoded=srgb.quantize(rgba, 8, 4)))
        assert np.array_equal(frames[-1]["encoded"], numpy_quantize(rgba))
    metadata = {"Software": f"shadeline {renderer.__version__}", "shadeline:scene": "bench",
                "shadeline:settings": json.dumps({"render": {"width": 1920, "height": 1080}}),
                "shadeline:render_seconds": 0.5}

    # Time every row, one write each per round, after a warm-up round
    result = []
    with tempfile.TemporaryDirectory() as folder:
        for frame in frames:
            rows, path = rows_for(frame, folder, metadata)
            times = {name: [] for name, _ in rows}
            sizes = {}
            for round_ in range(1 + args.repeat):
                for name, write in rows:
                    t = time.perf_counter()
                    write()
                    if round_:
                        times[name].append(time.perf_counter() - t)
                    sizes[name] = os.path.getsize(path)
            # Time the encodings alone too
            encode = {}
            for label, quantize in (("renderer.srgb", srgb.quantize), ("numpy as before", numpy_quantize)):
                ts = []
                for _ in range(args.repeat):
                    t = time.perf_counter()
                    quantize(frame["rgba"])
                    ts.append(time.perf_counter() - t)
                encode[label] = dict(median_s=statistics.median(ts), min_s=min(ts), max_s=max(ts))
            base = statistics.median(times[BASELINE])
            result.append(dict(frame=frame["name"], scene=frame["scene"], size="1920x1080",
                               encode=encode, rows=[
                dict(row=name, median_s=statistics.median(ts), min_s=min(ts), max_s=max(ts),
                     bytes=sizes[name], ratio_to_openimageio=statistics.median(ts) / base)
                for name, ts in times.items()]))

    # The table
    shipped = "write_image, " + next((n for n, s in CANDIDATES if tuple(s) == tuple(output.WRITE_SETTINGS["png"])),
                                     "(not a listed candidate)")
    for frame in result:
        print(f"\n{frame['scene']} at 1920 x 1080, PNG 8-bit RGBA, median of {args.repeat} (min-max)")
        print(f"{'row':<52} {'ms':>7} {'min-max':>13} {'kB':>6} {'÷ OIIO':>7}")
        for r in frame["rows"]:
            mark = "  <- shipped" if r["row"] == shipped else ""
            print(f"{r['row']:<52} {r['median_s'] * 1e3:7.1f} "
                  f"{r['min_s'] * 1e3:6.1f}-{r['max_s'] * 1e3:<6.1f} {r['bytes'] / 1e3:6.0f} "
                  f"{r['ratio_to_openimageio']:7.2f}{mark}")
        print("encoding alone: " + ", ".join(f"{k} {v['median_s'] * 1e3:.1f} ms "
                                             f"({v['min_s'] * 1e3:.1f}-{v['max_s'] * 1e3:.1f})"
                                             for k, v in frame["encode"].items()))
    print(f"\nshipped: output.WRITE_SETTINGS['png'] = {output.WRITE_SETTINGS['png']}; "
          f"load average {load_before[0]:.2f} before, {os.getloadavg()[0]:.2f} after "
          f"({time.perf_counter() - started:.0f} s)")
    if args.json:
        with open(args.json, "w") as f:
            data = dict(bench="write", quick=args.quick, machine=machine_facts(),
                        load_average_at_start=load_before, load_average_at_end=list(os.getloadavg()),
                        repeat=args.repeat, threads=jit.get_threads(),
                        shipped=dict(row=shipped, settings=list(output.WRITE_SETTINGS["png"])),
                        frames=result, seconds=time.perf_counter() - started)
            from targets import evaluate
            data["targets"] = evaluate("write", data)
            json.dump(data, f, indent=1)
            f.write("\n")
        print(f"wrote {args.json}", file=sys.stderr)


if __name__ == "__main__":
    main()
