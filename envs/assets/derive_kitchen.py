"""Derives envs/assets/kitchen.xml from the Franka Kitchen model that gymnasium-robotics ships (Apache 2.0):

    pip download --no-deps gymnasium-robotics==1.4.2 -d /tmp/gr && unzip -q /tmp/gr/*.whl -d /tmp/gr
    python envs/assets/derive_kitchen.py /tmp/gr/gymnasium_robotics/envs/assets/kitchen_franka

The scene keeps the original's bodies, joints, actuators, equalities and every body's compiled inertia
(written out explicitly, so that the dynamics stay the original's) and changes only what touches: MJX pairs
every colliding geom with every other statically: the original's 124 colliding geoms (meshes, boxes,
capsules and cylinders, which MJX cannot collide with boxes) make 7,445 contact slots even with the cylinders
made capsules. Here:

- the hand (two link meshes) and each finger (twelve capsules) collide as boxes fitted around them;
- the hand collides only with the parts a subtask moves (knobs, light switch, slide and hinge doors,
  microwave door, kettle), the kettle also with the stove top it stands on; nothing else collides
  (the arm can pass through the counters, as no subtask needs it to touch them);
- cylinders that collide become capsules of the same radius and length; margins and gaps are zero;
- visual geoms, meshes, textures and lights go: sajax steps the physics and renders nothing.
"""

from __future__ import annotations

import os
import re
import sys

import mujoco
import numpy as np

ROBOT, KETTLE = 1, 2  # contype / conaffinity bits: what the hand touches, what the kettle stands on
HAND = ("panda0_link7", "panda0_leftfinger", "panda0_rightfinger")
MOVED_BY_SUBTASKS = ("knob 1", "knob 2", "knob 3", "knob 4", "lightswitchroot", "slidelink", "hingeleftdoor",
                     "hingerightdoor", "microdoorroot")
STOVE_TOP = "ovenroot"  # its large box is the stove's top surface; the kettle stands on it
HEADER = """<!-- Derived by envs/assets/derive_kitchen.py from gymnasium-robotics 1.4.2's kitchen_franka model
     (Copyright 2020 Google LLC and the Farama Foundation; the Franka model after Vikash Kumar's), licensed under
     the Apache License, Version 2.0: https://www.apache.org/licenses/LICENSE-2.0. Changed: collision geometry,
     explicit inertias, no visuals (see the script's docstring). -->
"""


def _box_around(model: mujoco.MjModel, ids: list[int], frame: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pos, quat, half sizes) in their body's frame of the box around geoms ``ids`` (meshes or capsules of one
    body), aligned with geom ``frame``'s axes (a mesh's principal axes), else with the body's."""
    quat = model.geom_quat[frame] if frame is not None else np.array([1.0, 0.0, 0.0, 0.0])
    to_box = np.zeros(9)
    mujoco.mju_quat2Mat(to_box, quat)
    to_box = to_box.reshape(3, 3).T
    points = []
    for i in ids:
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, model.geom_quat[i])
        if model.geom_type[i] == mujoco.mjtGeom.mjGEOM_MESH:
            mesh = model.geom_dataid[i]
            local = model.mesh_vert[model.mesh_vertadr[mesh]:model.mesh_vertadr[mesh] + model.mesh_vertnum[mesh]]
        else:  # a capsule: the corners of the box around it
            radius, half = model.geom_size[i][:2]
            local = np.array([[x * radius, y * radius, z * (half + radius)] for x in (-1, 1) for y in (-1, 1)
                              for z in (-1, 1)])
        points.append((local @ rotation.reshape(3, 3).T + model.geom_pos[i]) @ to_box.T)
    points = np.concatenate(points)
    low, high = points.min(axis=0), points.max(axis=0)
    return to_box.T @ ((low + high) / 2), quat, (high - low) / 2


def derive(source_dir: str) -> str:
    path = os.path.join(source_dir, "kitchen_assets", "kitchen_env_model.xml")
    spec = mujoco.MjSpec.from_file(path)
    model = spec.compile()
    for body in spec.bodies[1:]:  # every body's compiled inertia, so that no geom change alters the dynamics
        i = body.id  # the compiled index
        body.explicitinertial = True
        body.mass, body.ipos, body.iquat, body.inertia = (model.body_mass[i], model.body_ipos[i], model.body_iquat[i],
                                                          model.body_inertia[i])
    boxes = []  # (body, compiled ids, frame geom, template geom): colliding meshes / capsules to become one box each
    for geom, index in [(g, g.id) for g in spec.geoms]:  # the compiled indices, before deleting shifts them
        body, colliding = geom.parent.name, bool(geom.contype or geom.conaffinity)
        if body in HAND and colliding and geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            boxes.append((geom.parent, [index], index, geom))  # the link's and the hand's mesh: a box each
            continue
        if body in HAND and colliding and geom.type == mujoco.mjtGeom.mjGEOM_CAPSULE:  # a finger's pad: one box
            if boxes and boxes[-1][0].name == body and boxes[-1][2] is None:
                boxes[-1][1].append(index)
            else:
                boxes.append((geom.parent, [index], None, geom))
            continue
        kept = colliding and geom.type != mujoco.mjtGeom.mjGEOM_MESH and (
            body in HAND or body in MOVED_BY_SUBTASKS or body == "kettleroot"
            or (body == STOVE_TOP and geom.type == mujoco.mjtGeom.mjGEOM_BOX))
        if not kept:
            spec.delete(geom)
            continue
        geom.margin, geom.gap, geom.material = 0.0, 0.0, ""
        if geom.type == mujoco.mjtGeom.mjGEOM_CYLINDER:
            geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        if body in HAND:
            geom.contype, geom.conaffinity = ROBOT, 0
        elif body == "kettleroot":
            geom.contype, geom.conaffinity = KETTLE, ROBOT
        elif body == STOVE_TOP:
            geom.contype, geom.conaffinity = 0, KETTLE
        else:
            geom.contype, geom.conaffinity = 0, ROBOT
    for body, ids, frame, template in boxes:
        pos, quat, half = _box_around(model, ids, frame)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, quat=quat, size=half, contype=ROBOT, conaffinity=0,
                      condim=template.condim, friction=template.friction, solref=template.solref,
                      solimp=template.solimp, group=3)
    for geom in [g for g in spec.geoms if g.parent.name in HAND and g.type != mujoco.mjtGeom.mjGEOM_BOX]:
        spec.delete(geom)  # the meshes and capsules the boxes replace
    for item in list(spec.meshes) + list(spec.textures) + list(spec.materials) + list(spec.lights):
        spec.delete(item)
    spec.nconmax, spec.njmax = -1, -1
    spec.compile()
    # the default classes still name the deleted materials
    return HEADER + re.sub(r' material="[^"]*"', "", spec.to_xml())


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "kitchen.xml")
    with open(out, "w") as f:
        f.write(derive(sys.argv[1]))
    print(f"wrote {out}")
