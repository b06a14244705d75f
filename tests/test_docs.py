"""What the README and docs/ say agrees with the code, and their pictures with what the
documented commands render."""
import ast
import inspect
import re
import shlex
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli
from renderer import clip
from tests.images import read_image

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


def words(text):
    return re.sub(r"\s+", " ", text)


def test_the_readme_clips_as_clip_py_does():
    # clip.py: a new vertex is computed from the edge's inside vertex towards its outside one.
    assert "computed from the edge's inside vertex towards its outside one" in words(clip.__doc__)
    assert "computed from the edge's inside vertex towards its outside one" in words(README)
    assert "from the outside vertex towards the inside" not in words(README)


def test_the_readme_states_the_depth_rule_the_cli_applies():
    # Refused, never ignored: --bits 16 outside png/tif, --half outside exr (test_output.py).
    rows = [line for line in README.splitlines() if line.startswith("| `--")]
    for option in ("`--bits 8", "`--half`"):
        row, = [line for line in rows if line.startswith(f"| {option}")]
        assert "refused, exit 2" in row, row


# --- every picture in the docs comes from a documented command -------------------------------

def makefile_recipe(target):
    """The command lines of a Makefile target."""
    lines = (ROOT / "Makefile").read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"{target}:"))
    recipe = []
    for line in lines[start + 1:]:
        if not line.startswith("\t"):
            break
        recipe.append(line.strip())
    return recipe


def docs_image_commands():
    """image path (relative to the repo) -> the shadeline arguments `make docs-images` runs."""
    commands = {}
    for line in makefile_recipe("docs-images"):
        words = shlex.split(line)
        assert words[0] == "$(VENV)/bin/shadeline", line
        args = words[1:]
        commands[args[args.index("-o") + 1]] = args
    return commands


def accuracy_images():
    """Images `make accuracy` (bench/accuracy.py) writes: each study's plots (as
    renderer.study.write_all names them) and the plots it draws itself."""
    from renderer import study_report as study
    source = (ROOT / "bench" / "accuracy.py").read_text()
    tree = ast.parse(source)
    studies = next(node.value for node in tree.body if isinstance(node, ast.Assign)
                   and getattr(node.targets[0], "id", None) == "STUDIES")
    names = [key.value for key in studies.keys]
    plots = [p for p in ("pareto.png", "sheet.png") if f'"{p}"' in inspect.getsource(study.write_all)]
    out = {f"docs/accuracy/{n}/{p}" for n in names for p in plots}
    for node in ast.walk(tree):          # os.path.join(OUT, "shading", "convergence.png")
        if (isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "join"
                and node.args and getattr(node.args[0], "id", None) == "OUT"
                and all(isinstance(a, ast.Constant) for a in node.args[1:])
                and str(node.args[-1].value).endswith(".png")):
            out.add("docs/accuracy/" + "/".join(a.value for a in node.args[1:]))
    return out


def referenced_images():
    """(markdown file, image path relative to the repo) for every picture the docs show."""
    found = []
    for md in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        text = md.read_text()
        for target in re.findall(r"!\[[^\]]*\]\(([^)\s]+)", text) + re.findall(
                r"<img[^>]*\bsrc=\"([^\"]+)\"", text):
            found.append((md.relative_to(ROOT).as_posix(),
                          (md.parent / target).resolve().relative_to(ROOT).as_posix()))
    return found


def test_every_picture_in_the_docs_comes_from_a_documented_command():
    made = set(docs_image_commands()) | accuracy_images()
    shown = referenced_images()
    assert len(shown) >= 3
    for md, image in shown:
        assert (ROOT / image).is_file(), (md, image)
        assert image in made, f"{md} shows {image}, which neither `make docs-images` nor " \
                              "`make accuracy` writes"
    # And make docs-images writes nothing the docs do not show.
    assert set(docs_image_commands()) <= {image for _, image in shown}


def test_each_readme_caption_names_the_scene_its_picture_is_rendered_from():
    for image, args in docs_image_commands().items():
        caption = re.search(re.escape(f"]({image})") + r"\s*\n\s*\n\*`([^`]+)`", README)
        assert caption, image
        assert caption.group(1) == args[1], (image, caption.group(1), args)


def read_pixels(path):
    return read_image(path, "uint8")[0].astype(np.int16)


@pytest.mark.parametrize("image", sorted(docs_image_commands()))
def test_each_picture_is_what_its_command_renders_now(tmp_path, monkeypatch, image):
    # The documented command, written beside the test instead: the same encoder, so only
    # rounding of the render itself may differ (a renderer or scene change shows at once).
    args = docs_image_commands()[image]
    fresh = tmp_path / Path(image).name
    args = [str(fresh) if a == image else a for a in args]
    monkeypatch.chdir(ROOT)
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    committed, now = read_pixels(ROOT / image), read_pixels(fresh)
    assert committed.shape == now.shape, (image, committed.shape, now.shape)
    diff = np.abs(committed - now)
    assert diff.mean() < 0.5 and (diff > 4).mean() < 1e-3, \
        f"{image} is stale: run `make docs-images` (mean {diff.mean():.2f}, max {diff.max()})"
