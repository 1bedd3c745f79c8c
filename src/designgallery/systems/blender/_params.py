"""Parameters of a ``.blend``: Blender data paths with ranges, as the input space.

A parameter is a table ``{path, low, high, log, type, choices, name}``. ``path`` is a data
path relative to ``bpy.data`` (what Blender's *Copy Data Path* and *Copy Full Data Path*
give, without the leading ``bpy.data.``): ``objects["Key"].data.energy``,
``objects["Key"].location[2]``,
``materials["Floor"].node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value``,
``objects["Grid"].modifiers["GeometryNodes"]["Socket_2"]`` (a geometry-nodes input),
``worlds["World"].node_tree.nodes["Background"].inputs["Strength"].default_value``,
``cameras["Camera"].lens``. ``type`` is ``real`` (the default; ``log = true`` for a range
uniform in log space), ``integer`` or ``choice`` (``choices = [...]``: enum identifiers,
numbers or booleans).

:func:`check` resolves every path in the open file and checks the range against the
property before anything renders; a problem is one sentence naming the path.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass

from ...space import Choice, Integer, Real

__all__ = ["Param", "parse_params", "check", "apply", "snippet"]

_TAIL = re.compile(r'^(?P<head>.+?)(?:\.(?P<attr>[A-Za-z_]\w*)|\[(?P<index>\d+)\]|\[(?P<key>"(?:[^"\\]|\\.)*"|\'[^\']*\')\])$')


@dataclass(frozen=True)
class Param:
    """One parameter: a Blender data path and its dimension of the input space."""

    path: str
    kind: str                 # "real", "integer", "choice"
    low: float | None = None
    high: float | None = None
    log: bool = False
    choices: tuple = ()
    name: str = ""

    def dimension(self):
        if self.kind == "choice":
            return Choice(self.name, self.choices)
        if self.kind == "integer":
            return Integer(self.name, int(self.low), int(self.high))
        return Real(self.name, float(self.low), float(self.high), log=self.log)

    def value(self, v):
        """Native input-vector value → the Python value set in Blender."""
        if self.kind == "choice":
            return self.choices[int(v)]
        if self.kind == "integer":
            return int(round(float(v)))
        return float(v)

    def split(self):
        """``(head, attr, index, key)``: the owner's path and how the last step reaches the value."""
        m = _TAIL.match(self.path)
        if not m:
            raise ValueError(f"blender parameter {self.path!r} is not a data path; expected e.g. "
                             f"'objects[\"Key\"].data.energy'")
        key = m["key"]
        return m["head"], m["attr"], None if m["index"] is None else int(m["index"]), \
            None if key is None else json.loads(key) if key[0] == '"' else key[1:-1]


def parse_params(spec) -> list[Param]:
    """Parameter tables (a config's ``[[system.parameters]]``) → :class:`Param` list."""
    if not isinstance(spec, (list, tuple)) or not spec:
        raise ValueError("parameters must be a non-empty list of tables {path, low, high} "
                         "(or {path, choices}); see docs/systems/blender.md")
    out = []
    for i, p in enumerate(spec):
        if isinstance(p, Param):
            out.append(p)
            continue
        if not isinstance(p, dict) or not isinstance(p.get("path"), str):
            raise ValueError(f"parameters[{i}] must be a table with a 'path' (a Blender data path), got {p!r}")
        path = p["path"].strip()
        if path.startswith("bpy.data."):
            path = path[len("bpy.data."):]
        unknown = set(p) - {"path", "low", "high", "log", "type", "choices", "name"}
        if unknown:
            raise ValueError(f"parameter {path!r}: unknown key(s) {', '.join(sorted(unknown))}; "
                             f"expected path, low, high, log, type, choices, name")
        kind = p.get("type", "choice" if "choices" in p else "real")
        if kind not in ("real", "integer", "choice"):
            raise ValueError(f"parameter {path!r}: type must be 'real', 'integer' or 'choice', got {kind!r}")
        name = str(p.get("name") or path)
        if kind == "choice":
            ch = p.get("choices")
            if not isinstance(ch, (list, tuple)) or len(ch) < 2:
                raise ValueError(f"parameter {path!r}: a choice needs choices = [at least two values]")
            q = Param(path, "choice", choices=tuple(ch), name=name)
        else:
            lo, hi = p.get("low"), p.get("high")
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in (lo, hi)) \
                    or not lo < hi:
                raise ValueError(f"parameter {path!r}: needs numbers low < high, got low = {lo!r}, high = {hi!r}")
            if p.get("log") and lo <= 0:
                raise ValueError(f"parameter {path!r}: log = true needs low > 0, got {lo}")
            if kind == "integer" and (int(lo) != lo or int(hi) != hi):
                raise ValueError(f"parameter {path!r}: an integer parameter needs integer low and high")
            q = Param(path, kind, float(lo), float(hi), bool(p.get("log", False)), name=name)
        q.split()
        out.append(q)
    names = [q.name for q in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"parameter {dup[0]!r} is listed twice")
    return out


def _resolve_data_path(bpy, path: str, full: str | None = None):
    """``bpy.data.path_resolve``, or a sentence naming the parameter's ``full`` path and
    saying how far it resolved."""
    full = full or path
    try:
        return bpy.data.path_resolve(path)
    except ValueError:
        pass
    steps = [m.end() for m in re.finditer(r'(?:\.[A-Za-z_]\w*|\[[^\]]*\])', path)]
    good = ""
    for end in [m.end() for m in re.finditer(r'^[A-Za-z_]\w*', path)] + steps:
        try:
            bpy.data.path_resolve(path[:end])
            good = path[:end]
        except ValueError:
            break
    if not good:
        first = path.split("[")[0].split(".")[0]
        raise ValueError(f"blender parameter {full!r} does not resolve: bpy.data has no {first!r}")
    rest = path[len(good):]
    owner = bpy.data.path_resolve(good)
    hint = ""
    m = re.match(r'\["([^"]*)"\]', rest)
    if m and hasattr(owner, "keys"):
        try:
            names = list(owner.keys())[:12]
            hint = f" (it has: {', '.join(names)})" if names else " (it is empty)"
        except TypeError:
            pass
    step = m[1] if m else re.match(r'\.?([^.\[]*)', rest)[1] or rest
    raise ValueError(f"blender parameter {full!r} does not resolve: {good!r} has no {step!r}{hint}")


def _rna_prop(owner, attr):
    try:
        return owner.bl_rna.properties[attr]
    except (AttributeError, KeyError):
        return None


def _key_range(owner, key):
    """The limits of an ID property: a geometry-nodes modifier's input takes them from its
    node group's interface socket; another ID property from its UI data."""
    group = getattr(owner, "node_group", None)
    if group is not None:
        for item in group.interface.items_tree:
            if getattr(item, "identifier", None) == key and hasattr(item, "min_value"):
                return item.min_value, item.max_value
    try:
        ui = owner.id_properties_ui(key).as_dict()
        if "min" in ui and "max" in ui:
            return ui["min"], ui["max"]
    except (TypeError, AttributeError, KeyError):
        pass
    return None


def check(bpy, params: list[Param]) -> list:
    """Check every parameter against the open file; returns the current values (the
    file's own). Raises ValueError naming the first path that is wrong."""
    current = []
    for p in params:
        head, attr, index, key = p.split()
        owner = _resolve_data_path(bpy, head, p.path)
        lo_hi, enum, kind = None, None, None
        if attr is not None:
            prop = _rna_prop(owner, attr)
            if prop is None:
                raise ValueError(f"blender parameter {p.path!r} does not resolve: {head!r} has no property {attr!r}")
            if prop.is_readonly:
                raise ValueError(f"blender parameter {p.path!r} is read-only")
            if getattr(prop, "is_array", False) and prop.array_length > 0:
                raise ValueError(f"blender parameter {p.path!r} is an array of {prop.array_length}; "
                                 f"name one element, e.g. {p.path}[0]")
            kind = prop.type
            if kind in ("FLOAT", "INT"):
                lo_hi = (prop.hard_min, prop.hard_max)
            elif kind == "ENUM":
                enum = [it.identifier for it in prop.enum_items]
            value = getattr(owner, attr)
        elif index is not None:
            try:
                n = len(owner)
            except TypeError:
                raise ValueError(f"blender parameter {p.path!r}: {head!r} is not an array") from None
            if index >= n:
                raise ValueError(f"blender parameter {p.path!r}: index {index} is out of range ({head!r} has {n})")
            value = owner[index]
            h2, a2, _, _ = Param(head, "real").split() if _TAIL.match(head) else (None, None, None, None)
            if a2 is not None:
                prop = _rna_prop(bpy.data.path_resolve(h2), a2)
                if prop is not None and prop.type in ("FLOAT", "INT"):
                    lo_hi, kind = (prop.hard_min, prop.hard_max), prop.type
        else:
            try:
                value = owner[key]
            except (KeyError, TypeError):
                raise ValueError(f"blender parameter {p.path!r} does not resolve: {head!r} has no "
                                 f"input or property {key!r}") from None
            lo_hi = _key_range(owner, key)
        if p.kind == "choice":
            if enum is not None:
                bad = [c for c in p.choices if c not in enum]
                if bad:
                    raise ValueError(f"blender parameter {p.path!r}: {bad[0]!r} is not one of its values "
                                     f"({', '.join(enum)})")
            else:
                for c in p.choices:
                    if not isinstance(c, type(value)) and not (isinstance(value, float) and isinstance(c, int)
                                                               and not isinstance(c, bool)):
                        raise ValueError(f"blender parameter {p.path!r} holds {type(value).__name__} values, "
                                         f"but the choice {c!r} is a {type(c).__name__}")
                    if lo_hi and isinstance(c, (int, float)) and not lo_hi[0] <= c <= lo_hi[1]:
                        raise ValueError(f"blender parameter {p.path!r}: the choice {c!r} is outside "
                                         f"Blender's range [{lo_hi[0]:g}, {lo_hi[1]:g}]")
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"blender parameter {p.path!r} holds {type(value).__name__} "
                                 f"{value!r}, not a number; a range needs a number (use choices for others)")
            if kind == "INT" and p.kind == "real":
                raise ValueError(f"blender parameter {p.path!r} is an integer property; give it type = 'integer'")
            if isinstance(value, int) and p.kind == "real" and kind is None:
                raise ValueError(f"blender parameter {p.path!r} holds an integer; give it type = 'integer'")
            if lo_hi and not (lo_hi[0] <= p.low and p.high <= lo_hi[1]):
                raise ValueError(f"blender parameter {p.path!r}: the range [{p.low:g}, {p.high:g}] is outside "
                                 f"Blender's range [{lo_hi[0]:g}, {lo_hi[1]:g}]")
        current.append(value)
    return current


def apply(bpy, params: list[Param], x) -> None:
    """Set every parameter to its value in the input vector ``x`` (native units). Every
    parameter is set on every call, so no earlier input leaks into this one."""
    for p, v in zip(params, x):
        head, attr, index, key = p.split()
        owner = bpy.data.path_resolve(head)
        val = p.value(v)
        if attr is not None:
            setattr(owner, attr, val)
        elif index is not None:
            owner[index] = val
        else:
            owner[key] = val
            # an ID property (a geometry-nodes input) has no RNA update: tag its owner
            idd = getattr(owner, "id_data", None)
            if idd is not None:
                idd.update_tag()


def snippet(params: list[Param], x, header: str = "") -> str:
    """A short Python script that applies ``x`` to the file open in Blender."""
    lines = [f"# {header}" if header else "# values chosen in a Design Gallery", "import bpy", ""]
    for p, v in zip(params, x):
        lines.append(f"bpy.data.{p.path} = {p.value(v)!r}")
    lines.append("for ob in bpy.data.objects:  # geometry-nodes inputs need a nudge to re-evaluate")
    lines.append("    ob.update_tag()")
    return "\n".join(lines) + "\n"
