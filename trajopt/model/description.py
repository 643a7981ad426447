"""What a robot file says beyond its kinematic tree, read from either of its two forms.

A robot is a kinematic tree (URDF or MJCF, which Pinocchio reads) plus what those formats
cannot say: the base, loop closures, springs, actuators' envelopes, contacts and a nominal
posture. These come either from trajopt's custom elements inside the URDF or from a YAML side
file that names a plain URDF (or MJCF). Both are parsed here into one `RobotDescription` of
raw `Element`s, so :mod:`trajopt.model.load` validates and assembles them in one place
whatever the form; errors name the file and the element (URDF: tag and line; YAML: key path).

Side file keys (a contract: external tests use these names)::

    urdf: robot.urdf              # or mjcf: robot.xml; relative to this file
    package_dirs: [meshes]        # optional: where package:// URIs resolve
    base: {type: free_flyer, frame: Body}
    closures: [{name, frame1, frame2, type: point, plane_frame}]
    actuators: [{joint, peak_torque_nm, full_torque_speed_rad_s, no_load_speed_rad_s,
                 gear_ratio, rotor_inertia_kg_m2, torque_constant_nm_per_a, phase_resistance_ohm}]
    contacts: [{name, frame, radius_m}]
    springs: [{name, frame1, frame2, stiffness_n_per_m, natural_length_m, damping_ns_per_m,
               tension_only}]
    nominal_posture: {joint: rad, ...}
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

BASE_TYPES = ("fixed", "rail", "planar", "free_flyer")

# Element kind -> (side-file list key, URDF custom tag, allowed keys).
ELEMENT_KEYS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "closure": (
        "closures",
        "loop_closure",
        ("name", "frame1", "frame2", "type", "plane_frame"),
    ),
    "spring": (
        "springs",
        "spring",
        (
            "name",
            "frame1",
            "frame2",
            "stiffness_n_per_m",
            "natural_length_m",
            "damping_ns_per_m",
            "tension_only",
        ),
    ),
    "actuator": (
        "actuators",
        "actuator",
        (
            "name",
            "joint",
            "peak_torque_nm",
            "gear_ratio",
            "rotor_inertia_kg_m2",
            "full_torque_speed_rad_s",
            "no_load_speed_rad_s",
            "torque_constant_nm_per_a",
            "phase_resistance_ohm",
        ),
    ),
    "contact": ("contacts", "contact", ("name", "frame", "radius_m")),
}
SIDE_FILE_KEYS = (
    "urdf",
    "mjcf",
    "package_dirs",
    "base",
    "nominal_posture",
    *(spec[0] for spec in ELEMENT_KEYS.values()),
)


class RobotDescriptionError(ValueError):
    """A robot description that cannot be loaded; the message names the file and element."""

    def __init__(self, source: str, element: str, problem: str):
        self.source, self.element, self.problem = source, element, problem
        super().__init__(f"{source}: {element}: {problem}")


@dataclass(frozen=True)
class Element:
    """One declared closure, spring, actuator, contact or 5-bar paw, not yet validated.

    `attrs` holds the raw values (strings from URDF attributes, YAML scalars from a side file);
    `where` says where it was declared, for error messages."""

    kind: str
    attrs: dict[str, Any]
    where: str


@dataclass
class RobotDescription:
    """A robot file's non-kinematic content plus where its kinematic tree is."""

    source: str  # the file named in errors (the side file when there is one)
    tree_format: str  # "urdf" | "mjcf"
    tree_path: Path | None  # the URDF / MJCF file (None: URDF text given directly)
    tree_text: str
    base_type: str = "fixed"
    base_type_where: str = "base"
    base_type_declared: bool = False  # the description says the base type (else: default)
    base_frame: str | None = None  # None: the first link with mass from the root
    base_frame_where: str = "base.frame"
    elements: list[Element] = field(default_factory=list)
    nominal_posture: dict[str, Any] = field(default_factory=dict)
    nominal_where: str = "nominal_posture"
    package_dirs: list[Path] = field(default_factory=list)
    side_file: Path | None = None

    def of_kind(self, kind: str) -> list[Element]:
        return [e for e in self.elements if e.kind == kind]


def xml_where(el) -> str:
    """`<tag name='..'> (line N)` of an lxml element, for error messages."""
    name = el.get("name") or el.get("joint")
    tag = f"<{el.tag} name={name!r}>" if name else f"<{el.tag}>"
    return f"{tag} (line {el.sourceline})"


def from_urdf_elements(description: RobotDescription, root) -> RobotDescription:
    """Add the custom elements of a URDF's <robot> (lxml root) to `description`."""
    base = root.find("trajopt_base")
    if base is not None:
        description.base_type = base.get("type", "fixed")
        description.base_type_where = xml_where(base)
        description.base_type_declared = base.get("type") is not None
        description.base_frame = base.get("frame") or description.base_frame
        description.base_frame_where = xml_where(base)
    for kind, (_key, tag, _allowed) in ELEMENT_KEYS.items():
        for el in root.findall(tag):
            description.elements.append(Element(kind, dict(el.attrib), xml_where(el)))
    for el in root.findall("paw"):  # a contact at the paw of a 5-bar leg (closed-form metadata)
        description.elements.append(Element("paw", dict(el.attrib), xml_where(el)))
    for el in root.findall("nominal_posture"):
        joint = el.get("joint")
        if joint is None or el.get("position_rad") is None:
            raise RobotDescriptionError(
                description.source, xml_where(el), "needs attributes 'joint' and 'position_rad'"
            )
        description.nominal_posture[joint] = el.get("position_rad")
    return description


def _short(value: Any, limit: int = 60) -> str:
    """repr of a value for a one-line message, cut to `limit` characters."""
    text = repr(value).replace("\n", " ")
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _mapping(src: str, key: str, value: Any) -> dict:
    if not isinstance(value, dict):
        raise RobotDescriptionError(
            src, key, f"must be a mapping, got {type(value).__name__} {_short(value)}"
        )
    return value


def read_side_file(path: str | Path) -> RobotDescription:
    """Parse a YAML side file into a `RobotDescription` (the tree file is read, not loaded)."""
    import yaml

    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise RobotDescriptionError(
            src, "file", "no such file" if not path.exists() else "not a file"
        )
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise RobotDescriptionError(src, "file", "not UTF-8 text") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" (line {mark.line + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise RobotDescriptionError(src, f"YAML{line}", f"malformed: {problem}") from None
    data = _mapping(src, "top level", data)
    unknown = sorted(set(data) - set(SIDE_FILE_KEYS))
    if unknown:
        raise RobotDescriptionError(
            src,
            unknown[0],
            f"unknown key, value {_short(data[unknown[0]])} (allowed: {', '.join(SIDE_FILE_KEYS)})",
        )
    forms = [k for k in ("urdf", "mjcf") if k in data]
    if len(forms) != 1:
        raise RobotDescriptionError(src, "urdf", "name exactly one of 'urdf' or 'mjcf' (a file)")
    key = forms[0]
    if not isinstance(data[key], str):
        raise RobotDescriptionError(src, key, f"must be a file name, got {data[key]!r}")
    tree = (path.parent / data[key]).resolve()
    if not tree.is_file():
        raise RobotDescriptionError(src, key, f"{data[key]!r}: no such file ({tree.name})")
    try:
        text = tree.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise RobotDescriptionError(src, key, f"{data[key]!r} is not UTF-8 text") from None
    desc = RobotDescription(
        source=src, tree_format=key, tree_path=tree, tree_text=text, side_file=path.resolve()
    )
    dirs = data.get("package_dirs", [])
    if isinstance(dirs, str) or not isinstance(dirs, list):
        raise RobotDescriptionError(src, "package_dirs", f"must be a list of folders, got {dirs!r}")
    desc.package_dirs = [(path.parent / str(d)).resolve() for d in dirs]
    desc.elements = side_elements(src, data)
    apply_base_and_posture(desc, src, data)
    return desc


def side_elements(src: str, data: dict, where_prefix: str = "") -> list[Element]:
    """The closures, springs, actuators and contacts of a side-file mapping (keys checked)."""
    elements = []
    for kind, (list_key, _tag, allowed) in ELEMENT_KEYS.items():
        items = data.get(list_key, [])
        if not isinstance(items, list):
            raise RobotDescriptionError(
                src, where_prefix + list_key, f"must be a list, got {items!r}"
            )
        for i, item in enumerate(items):
            where = f"{where_prefix}{list_key}[{i}]"
            item = _mapping(src, where, item)
            extra = sorted(set(item) - set(allowed))
            if extra:
                raise RobotDescriptionError(
                    src,
                    f"{where}.{extra[0]}",
                    f"unknown key, value {_short(item[extra[0]])} (allowed: {', '.join(allowed)})",
                )
            elements.append(Element(kind, dict(item), where))
    return elements


def apply_base_and_posture(
    desc: RobotDescription, src: str, data: dict, where_prefix: str = ""
) -> None:
    """Set `desc`'s base (type, frame) and nominal posture from a side-file mapping."""
    if "base" in data:
        base = _mapping(src, where_prefix + "base", data["base"])
        extra = sorted(set(base) - {"type", "frame"})
        if extra:
            raise RobotDescriptionError(
                src,
                f"{where_prefix}base.{extra[0]}",
                f"unknown key, value {_short(base[extra[0]])} (allowed: type, frame)",
            )
        if "type" in base:
            desc.base_type = base["type"]
            desc.base_type_where = where_prefix + "base.type"
            desc.base_type_declared = True
        if base.get("frame") is not None:
            desc.base_frame = base["frame"]
            desc.base_frame_where = where_prefix + "base.frame"
    if "nominal_posture" in data:
        where = where_prefix + "nominal_posture"
        desc.nominal_posture.update(_mapping(src, where, data["nominal_posture"]))
        desc.nominal_where = where


def merge_elements(base: list[Element], over: list[Element]) -> list[Element]:
    """`base` elements with `over`'s merged in: an element of the same kind and key (the
    joint of an actuator, the frame of a contact, else the name) takes over's values over
    base's; others append."""
    by = {"actuator": "joint", "contact": "frame"}

    def key(el: Element):
        return (el.kind, el.attrs.get(by.get(el.kind, "name")))

    out = list(base)
    index = {key(el): i for i, el in enumerate(out) if key(el)[1] is not None}
    for el in over:
        k = key(el)
        if k[1] is not None and k in index:
            old = out[index[k]]
            out[index[k]] = Element(el.kind, {**old.attrs, **el.attrs}, el.where)
        else:
            out.append(el)
    return out
