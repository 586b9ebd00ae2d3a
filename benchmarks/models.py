"""The peers' models of the benchmark arms: one URDF each (fingers fixed, absolute mesh paths,
the spheres as fixed links), Pinocchio and MuJoCo models built from it.

mink reads MJCF: :func:`mjcf_from_urdf` converts the URDF with MuJoCo's own importer
(collision meshes only, every body kept so that the tool frame exists), and
:func:`tip_check` compares the tip pose MuJoCo computes with Pinocchio's at random
configurations. PlaCo and Pink read the same URDF. Only numpy and the standard library are
needed to write the URDF, so the PlaCo process (another Pinocchio) can use it too.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

OBSTACLE_LINK = "obstacle{}"
"""Name of the fixed link holding the ``i``-th sphere (its collision geometry)."""


def robot_urdf_text(text: str, robots_dir: Path | None, spheres=(), free_joints=()) -> str:
    """The URDF ``text`` as the peers load it.

    Args:
        text: A URDF document.
        robots_dir: example-robot-data's ``robots`` folder: ``package://example-robot-data/robots/``
            mesh paths become absolute paths under it (MuJoCo and PlaCo resolve no packages).
        spheres: ``((x, y, z), radius)`` obstacles [m], added as fixed links on the root link.
        free_joints: Names of the joints that move; every other non-fixed joint (a Panda's
            fingers) becomes fixed, as fps-qp locks it.
    """
    root = ET.fromstring(text)
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if robots_dir is not None and name.startswith("package://example-robot-data/robots/"):
            mesh.set("filename", str(robots_dir / name.removeprefix("package://example-robot-data/robots/")))
    free = set(free_joints)
    for joint in root.findall("joint"):
        if free and joint.get("type") != "fixed" and joint.get("name") not in free:
            joint.set("type", "fixed")
            for tag in ("limit", "axis", "dynamics", "mimic", "safety_controller"):
                for child in joint.findall(tag):
                    joint.remove(child)
    for tr in root.findall("transmission"):   # refer to joints that may now be fixed
        root.remove(tr)
    children = {j.find("child").get("link") for j in root.findall("joint")}
    base = next(link.get("name") for link in root.findall("link") if link.get("name") not in children)
    for i, (center, radius) in enumerate(spheres):
        name = OBSTACLE_LINK.format(i)
        link = ET.SubElement(root, "link", name=name)
        col = ET.SubElement(link, "collision")
        ET.SubElement(col, "origin", xyz=" ".join(repr(float(c)) for c in center), rpy="0 0 0")
        ET.SubElement(ET.SubElement(col, "geometry"), "sphere", radius=repr(float(radius)))
        joint = ET.SubElement(root, "joint", name=f"{name}_joint", type="fixed")
        ET.SubElement(joint, "parent", link=base)
        ET.SubElement(joint, "child", link=name)
    return ET.tostring(root, encoding="unicode")


def mjcf_from_urdf(urdf_text: str) -> str:
    """MJCF of a URDF by MuJoCo's importer: collision geometry, no visuals, every body kept
    (``fusestatic="false"``: the tool frame stays a body), a floor mass for massless links."""
    import mujoco

    root = ET.fromstring(urdf_text)
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(ext, "compiler", strippath="false", fusestatic="false", discardvisual="true",
                  boundmass="1e-4", boundinertia="1e-8", balanceinertia="true")
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "model.xml"
        mujoco.mj_saveLastXML(str(path), model)
        return path.read_text()


def tip_check(pin_model, frame: str, mj_model, body: str, samples: int = 200, seed: int = 0) -> dict:
    """Largest difference of the tip pose between Pinocchio and MuJoCo at random in-limit
    configurations: position [m] and rotation angle [rad]."""
    import mujoco
    import pinocchio as pin

    rng = np.random.default_rng(seed)
    data = pin_model.createData()
    fid = pin_model.getFrameId(frame)
    mj_data = mujoco.MjData(mj_model)
    bid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_BODY, body)
    lo = np.maximum(pin_model.lowerPositionLimit, -np.pi)
    hi = np.minimum(pin_model.upperPositionLimit, np.pi)
    dp = dr = 0.0
    for _ in range(samples):
        q = rng.uniform(lo, hi)
        pin.framesForwardKinematics(pin_model, data, q)
        mj_data.qpos[:] = q
        mujoco.mj_kinematics(mj_model, mj_data)
        p = mj_data.xpos[bid]
        R = mj_data.xmat[bid].reshape(3, 3)
        dp = max(dp, float(np.linalg.norm(p - data.oMf[fid].translation)))
        dr = max(dr, float(np.linalg.norm(pin.log3(data.oMf[fid].rotation.T @ R))))
    return {"samples": samples, "max_position_m": dp, "max_rotation_rad": dr}
