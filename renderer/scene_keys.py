"""The key path language of `--set KEY=VALUE` (CLI.md) and of a track's `path`:
'lights[0].color' -> ['lights', 0, 'color'], a VALUE read as TOML, and the assignment of a
value at a path into the raw tables, creating only the tables the contract allows."""
import re
import tomllib

from .scene_schema import TOP_LEVEL, _did_you_mean, _Invalid, _path_text, _show


# ---------------------------------------------------------------------------------------
# --set KEY=VALUE
# ---------------------------------------------------------------------------------------

_SEGMENT = re.compile(r'\s*(?:([A-Za-z0-9_-]+)|"([^"\\]*)")((?:\[\s*\d+\s*\])*)\s*')
_INDEX = re.compile(r"\[\s*(\d+)\s*\]")

# The tables --set may create: top-level tables, and new materials under [materials].
CREATABLE = ("render", "camera", "ambient", "fog", "environment", "materials", "animation")


def parse_key(key):
    """A --set key path as its parts ('lights[0].color' -> ['lights', 0, 'color']), or a
    ValueError saying what is malformed."""
    try:
        return _parse_key(key)
    except _Invalid as e:
        raise ValueError(e.message) from None


def _parse_key(key):
    """'lights[0].color' -> ['lights', 0, 'color']."""
    parts, pos = [], 0
    while True:
        m = _SEGMENT.match(key, pos)
        if not m or m.end() == pos:
            raise _Invalid("malformed key: expected names like lights[0].color "
                           "(dotted, with optional [index] parts)")
        parts.append(m.group(1) if m.group(1) is not None else m.group(2))
        parts.extend(int(n) for n in _INDEX.findall(m.group(3)))
        pos = m.end()
        if pos == len(key):
            return parts
        if key[pos] != ".":
            raise _Invalid(f"malformed key: unexpected {key[pos]!r} at character {pos + 1}")
        pos += 1


def parse_value(text):
    """A --set VALUE as a TOML value, else as a plain string."""
    try:
        doc = tomllib.loads("v = " + text)
    except (tomllib.TOMLDecodeError, ValueError, RecursionError):
        return text.strip()
    return doc["v"] if list(doc) == ["v"] else text.strip()


def _assign(tables, parts, value):
    """Set the value at `parts`, creating the tables the contract allows; all or nothing."""
    # A dry run first, on detached new tables, so that a bad path changes nothing.
    for attach in (False, True):
        node, done = tables, []
        for part, following in zip(parts, parts[1:]):
            node = _step(node, part, following, done, attach)
            done.append(part)
        last = parts[-1]
        if isinstance(last, int):
            _check_index(node, last, done)
        elif not isinstance(node, dict):
            raise _Invalid(f"{_path_text(done)} is not a table (it is {_show(node)})")
    node[last] = value


def _step(node, part, following, done, attach):
    """The child `part` of `node`, a new table when missing and allowed (kept if `attach`)."""
    if isinstance(part, int):
        _check_index(node, part, done)
        return node[part]
    if not isinstance(node, dict):
        raise _Invalid(f"{_path_text(done)} is not a table (it is {_show(node)})")
    if part in node:
        return node[part]
    here = _path_text(done + [part])
    if isinstance(following, int):
        raise _Invalid(f"index {following} is past the end of {here}, which is not in the scene")
    if not _may_create(done, part):
        hint = _did_you_mean(part, node if done else TOP_LEVEL)
        raise _Invalid(f"{here} does not exist, and --set creates only the tables "
                       "render, camera, ambient, fog, environment, animation and materials.NAME"
                       + (f" ({hint})" if hint else ""))
    new = {}
    if attach:
        node[part] = new
    return new


def _may_create(done, part):
    return (not done and part in CREATABLE) or done == ["materials"]


def _check_index(node, index, done):
    here = _path_text(done)
    if not isinstance(node, list):
        raise _Invalid(f"{here} is not an array (it is {_show(node)})")
    if index >= len(node):
        entries = "entry" if len(node) == 1 else "entries"
        raise _Invalid(f"index {index} is past the end of {here}, which has {len(node)} {entries}")
