"""Effects bench (part of `make bench`): what an effect costs, and that a no-op costs nothing.
Writes bench/effects.json (--quick: bench/effects-quick.json, 960x540, 3 rounds).

1. The same 1080p scene with effects absent, present but no-op (ambient 0, fog density 0,
   attenuation [1, 0, 0], opacity 1, fresnel on a k_s = 0 material, shadows on a light of
   intensity 0), and present (every effect, an anisotropic highlight and a light profile
   among them): each timed as `renderer.render(scene)` again on its loaded
   scene, frames interleaved A B C A B C ... so the machine's noise hits all alike; the
   ratios of the medians are the figures.
2. Effects that shape a term rather than add one, each on its own: the absent scene with
   the effect absent (Blinn's highlight of exponent 210; a light without a profile; no
   [environment]; no reflectivity), as a no-op (an anisotropic highlight of equal exponents,
   210 and 210; a profile of constant candela; an environment hidden by [render]
   background; a reflectivity with a black specular_color: each must get the absent scene's
   variant) and present (exponents 20 and 400, the default tangent;
   scenes/profiles/downlight.ies aimed at the sphere; a sky gradient as the background; the
   sphere mirroring the sky and the floor, k_r = 0.8), interleaved as in 1.
3. The cost of each effect at 1080p: a scene with every effect on, each removed in turn
   (`shadeline cost`'s measurement, `renderer.cost.measure`; not with --quick unless --cost).

The present scene's area light emits downwards (edge1 x edge2 = -Y), onto the objects: the
analysis drops a light that reaches nothing, as it did this one while it faced up.
"""
import argparse
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(1, ROOT)

from common import json_path, load_average, machine_facts, write_json  # noqa: E402

HEAD = """
[render]
width = {width}
height = {height}
{head}
[camera]
position = [0.0, 1.5, 5.0]
look_at = [0.0, 0.2, 0.0]
fov = 40.0
"""
BODY = """
[materials.m]
color = [0.9, 0.3, 0.2]
diffuse = 0.7
{material}
[materials.floor]
color = [0.6, 0.6, 0.6]
[[lights]]
type = "point"
position = [3.0, 4.0, 4.0]
{light}
[[objects]]
primitive = "icosphere"
subdivisions = 5
material = "m"
[[objects]]
primitive = "plane"
size = 8.0
divisions = 4
translate = [0.0, -1.0, 0.0]
material = "floor"
"""
ABSENT = dict(material="", light="", extra="")
NO_OP = dict(material='specular = 0.0\nfresnel = "dielectric"\nopacity = 1.0\n'
                      'emission = [0.0, 0.0, 0.0]',
             light="attenuation = [1.0, 0.0, 0.0]",
             extra='[ambient]\nintensity = 0.0\n[fog]\nmode = "exp"\ndensity = 0.0\n'
                   '[[lights]]\ntype = "spot"\nposition = [0.0, 3.0, 0.0]\n'
                   'direction = [0.0, -1.0, 0.0]\nintensity = 0.0\nshadows = true\n')
PRESENT = dict(material='specular = 0.5\nshininess = 40.0\nfresnel = "dielectric"\n'
                        'opacity = 0.7\nemission = [0.02, 0.0, 0.0]\n'
                        'highlight = "anisotropic"\nshininess_u = 20.0\nshininess_v = 80.0',
               light="attenuation = [1.0, 0.05, 0.01]\nshadows = true\nshadow_map_size = 1024\n"
                     'profile = "{downlight}"\nprofile_up = [-0.4685, -0.6247, -0.6247]',
               extra='[ambient]\nintensity = 0.1\n[fog]\nmode = "exp"\ndensity = 0.05\n'
                     '[[lights]]\ntype = "spot"\nposition = [0.0, 3.0, 0.0]\n'
                     'direction = [0.0, -1.0, 0.0]\nintensity = 0.5\n'
                     '[[lights]]\ntype = "area"\nposition = [-2.0, 3.0, -1.0]\n'
                     'edge1 = [1.0, 0.0, 0.0]\nedge2 = [0.0, 0.0, 1.0]\nsamples = 4\n'
                     'intensity = 0.3\n')


SKY = "[environment]\ntop = [0.3, 0.5, 0.9]\nbottom = [0.8, 0.8, 0.7]\n"
#: effect -> (absent, no-op, present) of the effect alone, on top of ABSENT's scene; the
#: profile's light entries take the folder of the temporary constant file (`{folder}`)
ALONE = {
    "anisotropy": tuple(dict(ABSENT, material=m) for m in (
        'specular = 0.5\nshininess = 210.0\nhighlight = "blinn"',
        'specular = 0.5\nshininess = 210.0\nhighlight = "anisotropic"\n'
        'shininess_u = 210.0\nshininess_v = 210.0',
        'specular = 0.5\nshininess = 210.0\nhighlight = "anisotropic"\n'
        'shininess_u = 20.0\nshininess_v = 400.0')),
    "profile": tuple(dict(ABSENT, material="specular = 0.5\nshininess = 40.0", light=light)
                     for light in (
        "",
        'profile = "{folder}/constant.ies"',
        'profile = "{downlight}"\nprofile_up = [-0.4685, -0.6247, -0.6247]')),
    # The background: none, an [environment] the background hides ([render] background set,
    # nothing reflective: not drawn), a sky gradient drawn per sample.
    "environment": (ABSENT,
                    dict(ABSENT, head="background = [0.2, 0.2, 0.25]", extra=SKY),
                    dict(ABSENT, extra=SKY)),
    # What the sphere mirrors: nothing, a reflectivity whose specular_color is black (adds
    # nothing; the highlight's k_s neither), and k_r = 0.8 of the sky and the floor (a cube
    # map of 256 texels a side), no highlight in any of the three.
    "reflection": tuple(dict(ABSENT, extra=SKY, material=m) for m in (
        '',
        'specular = 0.5\nreflectivity = 0.8\nspecular_color = [0.0, 0.0, 0.0]',
        'reflectivity = 0.8')),
}
#: a profile of constant candela over the whole sphere (the same as none)
CONSTANT_IES = ("IESNA:LM-63-2002\n[TEST] constant candela\nTILT=NONE\n"
                "1 -1 1 3 1 1 2 0 0 0\n1.0 1.0 0\n0 90 180\n0\n1000 1000 1000\n")
DOWNLIGHT = os.path.join(ROOT, "scenes", "profiles", "downlight.ies")


def scene_text(parts, width, height):
    text = (HEAD.format(width=width, height=height, head=parts.get("head", "")) + parts["extra"]
            + BODY.format(material=parts["material"], light=parts["light"]))
    return text.replace("{downlight}", DOWNLIGHT.replace("\\", "/"))


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="960x540, 3 rounds, no cost table")
    ap.add_argument("--cost", action="store_true", help="the cost table with --quick too")
    ap.add_argument("--repeat", type=int, default=None, help="rounds (default 9, quick 3)")
    ap.add_argument("--width", type=int, default=None)
    ap.add_argument("--height", type=int, default=None)
    ap.add_argument("--json", help="default bench/effects.json (--quick: effects-quick.json)")
    args = ap.parse_args()
    args.repeat = args.repeat or (3 if args.quick else 9)
    args.width = args.width or (960 if args.quick else 1920)
    args.height = args.height or (540 if args.quick else 1080)
    args.json = args.json or json_path("effects", args.quick)
    started, load_before = time.perf_counter(), load_average()
    machine = machine_facts()

    import renderer
    from renderer import jit
    from renderer.cost import measure, table
    from renderer.scene_file import parse_scene

    scenes = {name: parse_scene(scene_text(parts, args.width, args.height))
              for name, parts in (("absent", ABSENT), ("no-op", NO_OP), ("present", PRESENT))}
    times = {name: [] for name in scenes}
    stats = {}
    for name, scene in scenes.items():                 # warm-up: compile or load each variant
        stats[name] = renderer.render(scene).stats
    for _ in range(args.repeat):
        for name, scene in scenes.items():
            t = time.perf_counter()
            renderer.render(scene)
            times[name].append(time.perf_counter() - t)
    med = {name: statistics.median(ts) for name, ts in times.items()}
    print(f"effects at {args.width}x{args.height}, median of {args.repeat} interleaved frames")
    for name in scenes:
        ts = times[name]
        print(f"  {name:<8} {med[name] * 1e3:8.1f} ms [{min(ts) * 1e3:.1f} – {max(ts) * 1e3:.1f}]"
              f"  effects: {', '.join(stats[name]['effects'])}  ({stats[name]['variant']})")
    print(f"  no-op / absent  = {med['no-op'] / med['absent']:.3f}")
    print(f"  present / absent = {med['present'] / med['absent']:.3f}")

    # 2. Each shaping effect alone: absent, no-op, present, interleaved.
    import tempfile
    alone = {}
    with tempfile.TemporaryDirectory() as folder:
        with open(os.path.join(folder, "constant.ies"), "w") as f:
            f.write(CONSTANT_IES)
        for effect, parts in ALONE.items():
            trio = {}
            for name, p in zip(("absent", "no-op", "present"), parts):
                p = {k: v.replace("{folder}", folder) for k, v in p.items()}
                trio[name] = parse_scene(scene_text(p, args.width, args.height))
            got = {name: renderer.render(scene).stats for name, scene in trio.items()}
            ts = {name: [] for name in trio}
            for _ in range(args.repeat):
                for name, scene in trio.items():
                    t = time.perf_counter()
                    renderer.render(scene)
                    ts[name].append(time.perf_counter() - t)
            m = {name: statistics.median(v) for name, v in ts.items()}
            alone[effect] = dict(frames=ts, medians=m,
                                 effects={k: v["effects"] for k, v in got.items()},
                                 variants={k: v.get("variant") for k, v in got.items()})
            same = got["no-op"].get("variant") == got["absent"].get("variant")
            print(f"\n{effect} alone:")
            for name in trio:
                print(f"  {name:<8} {m[name] * 1e3:8.1f} ms [{min(ts[name]) * 1e3:.1f} – "
                      f"{max(ts[name]) * 1e3:.1f}]  effects: {', '.join(got[name]['effects'])}  "
                      f"({got[name].get('variant')})")
            print(f"  no-op / absent  = {m['no-op'] / m['absent']:.3f} "
                  f"({'the same variant' if same else 'ANOTHER VARIANT'})")
            print(f"  present / absent = {m['present'] / m['absent']:.3f}")
            if not same or effect not in got["present"]["effects"]:
                sys.exit(f"error: {effect}: the no-op must get the absent scene's variant and "
                         f"the present scene must turn {effect} on")

    rows = []
    if args.cost or not args.quick:
        print("\ncost of each effect (`shadeline cost` on the scene with all of them):")
        rows = measure(scenes["present"], repeat=args.repeat)
        print(table(rows))
    load_after = load_average()
    print(f"load average {load_before[0]:.2f} before, {load_after[0]:.2f} after "
          f"({time.perf_counter() - started:.0f} s)")
    write_json(args.json, dict(
        bench="effects", quick=args.quick, machine=machine, threads=jit.get_threads(),
        load_average_at_start=load_before, load_average_at_end=load_after,
        resolution=[args.width, args.height], repeat=args.repeat, frames=times, medians=med,
        effects={k: v["effects"] for k, v in stats.items()},
        variants={k: v.get("variant") for k, v in stats.items()}, alone=alone, cost=rows,
        seconds=time.perf_counter() - started))


if __name__ == "__main__":
    main()
