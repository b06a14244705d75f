"""The options commands share, each defined once, with its choices taken from the library's
own constants (renderer.scene, renderer.render_file: light modules, so `--help` stays fast)."""
import click

from renderer.render_file import AOV_NAMES, BIT_DEPTHS, SHADING_MODES

SHADING = click.Choice(list(SHADING_MODES))
AOVS = click.Choice(list(AOV_NAMES))
BITS = click.Choice([str(b) for b in BIT_DEPTHS])


def overrides(help="Override any scene key by its dotted path (repeatable, in order)."):
    return click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help=help)


def size_and_samples(verb="Override"):
    """--width, --height, --samples: the [render] keys as options."""
    def apply(f):
        for name, what in (("samples", "samples"), ("height", "height"), ("width", "width")):
            f = click.option(f"--{name}", type=click.IntRange(min=1),
                             help=f"{verb} [render] {what}.")(f)
        return f
    return apply


def shading():
    return click.option("--shading", type=SHADING, help="Override the shading of every object.")


def aovs(help="Also write an extra channel set (repeatable)."):
    return click.option("--aov", "aovs", multiple=True, type=AOVS, help=help)


def bits(help="Integer depth for PNG and TIFF."):
    return click.option("--bits", type=BITS, default=str(BIT_DEPTHS[0]), show_default=True,
                        help=help)


def half(help="16-bit half floats in an EXR (default 32-bit)."):
    return click.option("--half", is_flag=True, help=help)


def frames(help="Which frames: 7, 1-48, 1-48:4 (every 4th) or a comma list of these "
                "(default: the scene's [animation] start-end, else frame 1)."):
    return click.option("--frames", "frames", metavar="SPEC", help=help)


def threads(help="Worker threads (default: all cores)."):
    return click.option("--threads", type=click.IntRange(min=1), help=help)


def quiet(help="Nothing on stderr but errors."):
    return click.option("-q", "--quiet", is_flag=True, help=help)
