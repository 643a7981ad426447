"""Write what a loaded robot says beyond its kinematic tree as side-file data.

The inverse of :func:`trajopt.model.description.read_side_file`: the base, closures,
actuators, contacts, springs and nominal posture of a `RobotModel`, as a mapping with the side
file's keys (a YAML side file next to a plain URDF, or JSON embedded in an MJCF export), and a
URDF's text without trajopt's custom elements.
"""

from __future__ import annotations

from pathlib import Path

from lxml import etree

from trajopt.model.description import ELEMENT_KEYS
from trajopt.model.robot import RobotModel

CUSTOM_TAGS = ("trajopt_base", "paw", "nominal_posture") + tuple(
    spec[1] for spec in ELEMENT_KEYS.values()
)


def description_data(robot: RobotModel) -> dict:
    """Side-file mapping of `robot` (without the `urdf`/`mjcf` key); floats exact."""
    closures = []
    for c in robot.closures:
        item = {"name": c.name, "frame1": c.frame1, "frame2": c.frame2, "type": c.type}
        if c.plane_frame is not None:
            item["plane_frame"] = c.plane_frame
        closures.append(item)
    actuators = []
    for a in robot.actuators:
        item = {
            "name": a.name,
            "joint": a.joint,
            "peak_torque_nm": a.peak_torque_nm,
            "gear_ratio": a.gear_ratio,
            "rotor_inertia_kg_m2": a.rotor_inertia_kg_m2,
            "full_torque_speed_rad_s": a.full_torque_speed_rad_s,
            "no_load_speed_rad_s": a.no_load_speed_rad_s,
        }
        for key in ("torque_constant_nm_per_a", "phase_resistance_ohm"):
            if getattr(a, key) is not None:
                item[key] = getattr(a, key)
        actuators.append(item)
    return {
        "base": {"type": robot.base_type, "frame": robot.base_frame},
        "closures": closures,
        "actuators": actuators,
        "contacts": [
            {"name": c.name, "frame": c.frame, "radius_m": c.radius_m} for c in robot.contacts
        ],
        "springs": [
            {
                "name": s.name,
                "frame1": s.frame1,
                "frame2": s.frame2,
                "stiffness_n_per_m": s.stiffness_n_per_m,
                "natural_length_m": s.natural_length_m,
                "damping_ns_per_m": s.damping_ns_per_m,
                "tension_only": s.tension_only,
            }
            for s in robot.springs
        ],
        "nominal_posture": {k: float(v) for k, v in robot.nominal_posture.items()},
    }


def plain_urdf(text: str) -> str:
    """`text` (a URDF) without trajopt's custom elements: what a CAD exporter writes."""
    root = etree.fromstring(text.encode())
    for el in [el for el in root if el.tag in CUSTOM_TAGS]:
        root.remove(el)
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="utf-8").decode()


def write_side_file(
    robot: RobotModel, urdf_text: str, directory: str | Path, stem: str
) -> tuple[Path, Path]:
    """Write `stem.urdf` (plain) and `stem.yaml` (its side file) into `directory`."""
    import yaml

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    urdf, side = directory / f"{stem}.urdf", directory / f"{stem}.yaml"
    urdf.write_text(plain_urdf(urdf_text))
    data = {"urdf": urdf.name, **description_data(robot)}
    side.write_text(yaml.safe_dump(data, sort_keys=False, width=100))
    return urdf, side
