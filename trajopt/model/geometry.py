"""Visual geometry of a URDF, drawn even when its meshes are missing.

CAD exports name their meshes by `package://` URIs that resolve only on the author's machine.
Meshes resolve through the description's `package_dirs` (a folder holding the package, or the
package itself) and `ROS_PACKAGE_PATH`, then relative to the URDF. A mesh that does not
resolve is replaced, with one warning for the file, by a primitive: the link's collision
primitive where it has one, else the box whose inertia about its principal axes equals the
link's (an equivalent box), so a robot without its meshes can still be described, simulated
and replayed.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from trajopt.model.description import RobotDescription

PRIMITIVES = ("box", "cylinder", "sphere")


def search_dirs(desc: RobotDescription) -> list[Path]:
    """Folders where `package://` URIs are looked up, in order."""
    dirs = list(desc.package_dirs)
    dirs += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    if desc.tree_path is not None:
        dirs.append(desc.tree_path.parent)
    return dirs


def resolve_mesh(uri: str, desc: RobotDescription) -> Path | None:
    """The file a mesh URI names, or None when it cannot be found."""
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        package, _, inner = rest.partition("/")
        for d in search_dirs(desc):
            for candidate in (d / package / inner, d / inner, d / rest):
                if candidate.is_file():
                    return candidate.resolve()
        return None
    if uri.startswith("file://"):
        uri = uri[len("file://") :]
    path = Path(uri)
    if not path.is_absolute() and desc.tree_path is not None:
        path = desc.tree_path.parent / path
    return path.resolve() if path.is_file() else None


def equivalent_box(link) -> etree._Element | None:
    """A <visual> box with the link's mass and inertia (None for a link without inertia)."""
    inertial = link.find("inertial")
    if inertial is None or inertial.find("inertia") is None:
        return None
    mass = float(inertial.find("mass").get("value"))
    iel = inertial.find("inertia")
    g = {k: float(iel.get(k, 0.0)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    inertia = np.array(
        [
            [g["ixx"], g["ixy"], g["ixz"]],
            [g["ixy"], g["iyy"], g["iyz"]],
            [g["ixz"], g["iyz"], g["izz"]],
        ]
    )
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] *= -1.0
    total = moments.sum()
    # Box inertia: I_x = m (y^2 + z^2) / 12, so x^2 = 6 (I_y + I_z - I_x) / m.
    size = np.sqrt(np.maximum(6.0 * (total - 2.0 * moments) / mass, 1e-8))
    origin = inertial.find("origin")
    xyz = np.fromstring(origin.get("xyz", "0 0 0"), sep=" ") if origin is not None else np.zeros(3)
    rpy = np.fromstring(origin.get("rpy", "0 0 0"), sep=" ") if origin is not None else np.zeros(3)
    rotation = pin.rpy.rpyToMatrix(*rpy) @ axes
    visual = etree.Element("visual")
    etree.SubElement(
        visual,
        "origin",
        xyz=" ".join(repr(float(x)) for x in xyz),
        rpy=" ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(rotation)),
    )
    etree.SubElement(
        etree.SubElement(visual, "geometry"), "box", size=" ".join(repr(float(s)) for s in size)
    )
    return visual


def _primitive_for(link) -> list:
    """Replacement visuals of a link whose mesh is missing."""
    out = []
    for col in link.findall("collision"):
        geom = col.find("geometry")
        if geom is not None and len(geom) and geom[0].tag in PRIMITIVES:
            vis = copy.deepcopy(col)
            vis.tag = "visual"
            out.append(vis)
    if out:
        return out
    box = equivalent_box(link)
    return [box] if box is not None else []


def build_visuals(model: pin.Model, root, desc: RobotDescription, warnings: list[str]):
    """The visual GeometryModel of a URDF root (meshes resolved, missing ones replaced)."""
    missing: list[str] = []
    for link in root.findall("link"):
        replace = False
        for vis in link.findall("visual"):
            mesh = vis.find("geometry/mesh")
            if mesh is None:
                continue
            found = resolve_mesh(mesh.get("filename", ""), desc)
            if found is None:
                missing.append(mesh.get("filename", ""))
                link.remove(vis)
                replace = True
            else:
                mesh.set("filename", str(found))
        if replace:
            for vis in _primitive_for(link):
                link.append(vis)
    if missing:
        warnings.append(
            f"{desc.source}: {len(missing)} mesh file(s) not found (first: {missing[0]!r}; "
            "searched package_dirs, ROS_PACKAGE_PATH and the URDF's folder): drawn as the links' "
            "collision primitives or inertia-equivalent boxes"
        )
    text = etree.tostring(root, encoding="unicode")
    try:
        return pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL)
    except (RuntimeError, ValueError) as exc:
        warnings.append(f"{desc.source}: visual geometry not built ({exc}): the robot is not drawn")
        return None
