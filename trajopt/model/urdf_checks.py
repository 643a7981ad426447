"""Checks of a URDF tree before Pinocchio sees it, and repairs of CAD rounding.

Pinocchio accepts some broken files silently (a link with two parents loses a joint), so the
tree is validated here with errors that name the file, element and line. Inertias exported
from CAD often miss the triangle inequality or positive definiteness by a rounding; a miss
below a relative tolerance is repaired to the nearest valid inertia (the principal moments
moved the least, in the Euclidean sense, onto the valid set; the principal axes kept) with a
warning naming the link, anything larger still fails.
"""

from __future__ import annotations

import numpy as np
from lxml import etree

from trajopt.model.description import RobotDescriptionError, xml_where

INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def parse_xml(src: str, text: str, root_tag: str):
    """The lxml root of an XML text whose root must be `root_tag`; errors name file and line."""
    try:
        root = etree.fromstring(text.encode())
    except etree.XMLSyntaxError as exc:
        raise RobotDescriptionError(
            src, f"XML (line {exc.lineno})", f"malformed: {exc.msg}"
        ) from None
    if root.tag != root_tag:
        raise RobotDescriptionError(src, f"<{root.tag}>", f"the root element must be <{root_tag}>")
    return root


def parse_urdf(src: str, text: str):
    """The lxml root of a URDF text; errors name the file and line."""
    return parse_xml(src, text, "robot")


def _float(src: str, el, attr: str) -> float:
    raw = el.get(attr)
    if raw is None:
        raise RobotDescriptionError(src, xml_where(el), f"missing attribute {attr!r}")
    try:
        value = float(raw)
    except ValueError:
        raise RobotDescriptionError(
            src, xml_where(el), f"attribute {attr}={raw!r} is not a number"
        ) from None
    if not np.isfinite(value):
        raise RobotDescriptionError(src, xml_where(el), f"attribute {attr}={raw!r} is not finite")
    return value


def nearest_valid_moments(moments: np.ndarray, floor: float) -> np.ndarray:
    """Principal moments (ascending) moved least onto {m_i >= floor, a + b >= c}.

    The triangle inequality's only binding row for sorted moments is a + b >= c; its
    Euclidean projection moves the three moments by (d, d, -d) / 3."""
    m = np.maximum(np.sort(moments), floor)
    miss = m[2] - m[0] - m[1]
    if miss > 0.0:
        m = m + np.array([1.0, 1.0, -1.0]) * miss / 3.0
    return m


def inertia_miss(moments: np.ndarray) -> tuple[str, float]:
    """(what fails, relative miss) of sorted principal moments; ("", 0) when valid."""
    a, b, c = np.sort(moments)
    scale = max(abs(c), 1e-300)
    if a <= 0.0:
        return "is not positive definite", -a / scale if c > 0 else np.inf
    if a + b < c * (1.0 - 1e-12):
        return "violates the triangle inequality", (c - a - b) / scale
    return "", 0.0


def _check_inertia(src: str, link, warnings: list[str], tolerance: float) -> None:
    inertial = link.find("inertial")
    if inertial is None:
        return
    mass_el = inertial.find("mass")
    if mass_el is None:
        raise RobotDescriptionError(src, xml_where(link), "<inertial> without <mass>")
    mass = _float(src, mass_el, "value")
    if mass <= 0.0:
        raise RobotDescriptionError(src, xml_where(link), f"mass must be positive, got {mass} kg")
    iel = inertial.find("inertia")
    if iel is None:
        raise RobotDescriptionError(src, xml_where(link), "<inertial> without <inertia>")
    v = {k: _float(src, iel, k) for k in INERTIA_KEYS}
    inertia = np.array(
        [
            [v["ixx"], v["ixy"], v["ixz"]],
            [v["ixy"], v["iyy"], v["iyz"]],
            [v["ixz"], v["iyz"], v["izz"]],
        ]
    )
    moments, axes = np.linalg.eigh(inertia)
    what, miss = inertia_miss(moments)
    if not what:
        return
    if not miss <= tolerance:
        raise RobotDescriptionError(
            src,
            xml_where(link),
            f"inertia {what} (principal moments {moments[0]:.4g}, {moments[1]:.4g}, "
            f"{moments[2]:.4g}; relative miss {miss:.3g}, repaired only below {tolerance:g})",
        )
    fixed = nearest_valid_moments(moments, 1e-9 * max(moments[2], 1e-12))
    repaired = axes @ np.diag(fixed) @ axes.T
    for (i, j), key in zip(
        ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)), INERTIA_KEYS, strict=True
    ):
        iel.set(key, repr(float(repaired[i, j])))
    warnings.append(
        f"{src}: {xml_where(link)}: inertia {what} by {100 * miss:.2g} % (CAD rounding?): "
        f"repaired to the nearest valid inertia, principal moments "
        f"({', '.join(f'{m:.4g}' for m in moments)}) -> ({', '.join(f'{m:.4g}' for m in fixed)})"
    )


def check_tree(src: str, root, warnings: list[str], repair_tolerance: float = 0.05) -> str:
    """Validate the links and joints of a URDF root (repairing near-miss inertias in place);
    returns the URDF text Pinocchio should read."""
    links = {el.get("name"): el for el in root.findall("link")}
    if not links:
        raise RobotDescriptionError(src, "<robot>", "has no <link>")
    parent_of: dict[str, str] = {}
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            raise RobotDescriptionError(src, xml_where(joint), "a joint needs <parent> and <child>")
        for role, el in (("parent", parent), ("child", child)):
            if el.get("link") not in links:
                raise RobotDescriptionError(
                    src,
                    xml_where(joint),
                    f"{role} link {el.get('link')!r} is not a <link> of the robot",
                )
        c = child.get("link")
        if c in parent_of:
            raise RobotDescriptionError(
                src,
                xml_where(joint),
                f"link {c!r} already has parent joint {parent_of[c]!r}: a closed loop must not be a "
                "URDF joint (Pinocchio would silently drop one); declare it as a loop closure "
                "(<loop_closure frame1=.. frame2=.. type='point'/> or a side file's closures:)",
            )
        parent_of[c] = joint.get("name")
    for link in links.values():
        _check_inertia(src, link, warnings, repair_tolerance)
    return etree.tostring(root, encoding="unicode")


def body_link(root) -> str:
    """The default base frame: from the root link down the first child chain, the first
    link with mass (virtual base links such as `world` or a rail's carriage have none)."""
    children: dict[str, list[str]] = {}
    parented = set()
    for joint in root.findall("joint"):
        p, c = joint.find("parent").get("link"), joint.find("child").get("link")
        children.setdefault(p, []).append(c)
        parented.add(c)
    masses = {}
    for link in root.findall("link"):
        m = link.find("inertial/mass")
        masses[link.get("name")] = float(m.get("value")) if m is not None else 0.0
    name = next(n for n in (link.get("name") for link in root.findall("link")) if n not in parented)
    while masses.get(name, 0.0) <= 0.0 and children.get(name):
        name = children[name][0]
    return name
