"""An MJCF file rewritten for Pinocchio's MJCF parser, which misreads some valid files.

Pinocchio 4.1 reads only the first body under `<worldbody>` (siblings are dropped), makes one
composite joint of a body with several joints, refuses a body with neither inertia nor geoms,
and makes two frames of one name when a site is named like a body or joint. The copy Pinocchio
reads (MuJoCo never sees it) therefore has several top bodies wrapped in one static body, a
body with several joints split into a chain of bodies with one joint each (same kinematics and
inertia), such sites renamed `NAME__site`, and its file references made absolute.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from lxml import etree

from trajopt.model.description import RobotDescriptionError, xml_where

WRAPPER_BODY = "trajopt_world"


def floats(raw: str | None, default: list[float]) -> list[float]:
    return [float(x) for x in raw.split()] if raw else list(default)


def joints_of(body) -> list:
    """The joint elements of an MJCF body."""
    return [el for el in body if el.tag in ("joint", "freejoint")]


def is_free(el) -> bool:
    return el.tag == "freejoint" or el.get("type") == "free"


def prepare_for_pinocchio(src: str, root, folder: Path) -> dict[str, str]:
    """Rewrite `root` (in place) for Pinocchio; returns the renamed sites {original: new}."""
    absolute_paths(root, folder)
    wrap_top_bodies(root)
    split_multi_joint_bodies(src, root)
    return rename_colliding_sites(root)


def _massless(body) -> None:
    """An explicit zero inertia: Pinocchio refuses a body with neither inertia nor geoms."""
    etree.SubElement(body, "inertial", pos="0 0 0", mass="0", diaginertia="0 0 0")


def wrap_top_bodies(root) -> None:
    world = root.find("worldbody")
    tops = world.findall("body")
    if len(tops) <= 1:
        return
    wrapper = etree.Element("body", name=WRAPPER_BODY)
    _massless(wrapper)
    world.insert(list(world).index(tops[0]), wrapper)
    for body in tops:
        wrapper.append(body)


def split_multi_joint_bodies(src: str, root) -> None:
    """A body with n > 1 joints -> n nested bodies with one joint each; the innermost keeps the
    body's name and content, the outer ones (named BODY__JOINT) are massless."""
    for body in list(root.iter("body")):
        joints = joints_of(body)
        if len(joints) <= 1:
            continue
        if any(is_free(j) for j in joints):
            raise RobotDescriptionError(
                src, xml_where(body), "a free joint must be a body's only joint"
            )
        if any(np.linalg.norm(floats(j.get("pos"), [0.0, 0.0, 0.0])) > 0.0 for j in joints):
            raise RobotDescriptionError(
                src, xml_where(body), "several joints in one body with a joint pos: not supported"
            )
        name = body.get("name")
        outer = etree.Element("body", name=f"{name}__{joints[0].get('name')}")
        for attr in ("pos", "quat", "euler", "axisangle", "xyaxes", "zaxis", "childclass"):
            if body.get(attr) is not None:
                outer.set(attr, body.get(attr))
                del body.attrib[attr]
        body.getparent().replace(body, outer)
        outer.append(joints[0])
        _massless(outer)
        chain = outer
        for j in joints[1:-1]:
            chain = etree.SubElement(chain, "body", name=f"{name}__{j.get('name')}")
            chain.append(j)
            _massless(chain)
        chain.append(body)
        body.insert(0, joints[-1])


def rename_colliding_sites(root) -> dict[str, str]:
    """Sites named like a body or joint get a `__site` suffix in Pinocchio's copy (it would
    make two frames of one name); returns {original: new} and rewrites the references."""
    taken = {el.get("name") for el in root.iter("body", "joint", "freejoint")}
    renamed = {}
    for site in root.iter("site"):
        if site.get("name") in taken:
            renamed[site.get("name")] = f"{site.get('name')}__site"
            site.set("name", renamed[site.get("name")])
    for el in root.iter():
        for attr in ("site", "site1", "site2"):
            if el.get(attr) in renamed and el.tag != "site":
                el.set(attr, renamed[el.get(attr)])
        if el.tag == "site" and el.getparent().tag == "spatial" and el.get("site") in renamed:
            el.set("site", renamed[el.get("site")])
    return renamed


def absolute_paths(root, folder: Path) -> None:
    """Make the file references relative to the MJCF's folder absolute (the file Pinocchio
    reads is a rewritten copy elsewhere)."""
    compiler = root.find("compiler")
    if compiler is None:
        compiler = etree.Element("compiler")
        root.insert(0, compiler)
    for attr in ("meshdir", "texturedir"):
        base = compiler.get(attr) or compiler.get("assetdir") or ""
        compiler.set(attr, str((folder / base).resolve()))
    for el in root.iter("include"):
        if el.get("file") and not Path(el.get("file")).is_absolute():
            el.set("file", str((folder / el.get("file")).resolve()))
