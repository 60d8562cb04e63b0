"""Independent check of an emitted mechanism with Pinocchio.

Usage: check_pinocchio.py DIR   (DIR holds mechanism.urdf and gear_match.json from `rbr design -o`)

Pinocchio reads DIR/mechanism.urdf (every gear a link; the rbr: elements are skipped by its
URDF parser) and gives the full-tree mass matrix at the design posture, every gear at its
laid-out angle. Each <rbr:mesh> is a rigid rate constraint between its two gears relative
to the carrier, about their own axes:

    (w_b - w_c) . u_b = ratio (w_a - w_c) . u_a

Solving the constraints for the gear rates gives v = T qdot_primary; then
M_tot = T^T M T, the structure matrix A(j,k) = rate of rotor k relative to its stator per
joint rate j, and the capacity sigma_min(M_tot^-1 A). Each is compared with what rbr wrote
in gear_match.json; the largest relative difference must be at most 1e-9. Prints one JSON
line with the differences; exits 1 if one is larger.
"""

import json
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

NS = "{urn:rbr:gear-train:1}"
BOUND = 1e-9


def main(folder: str) -> int:
    urdf = f"{folder}/mechanism.urdf"
    with open(f"{folder}/gear_match.json") as f:
        rbr = json.load(f)
    model = pin.buildModelFromUrdf(urdf)
    data = model.createData()
    root = ET.parse(urdf).getroot()
    design = root.find(f"{NS}design")
    posture = [float(x) for x in design.get("posture").split()]
    gears = [g.get("link") for g in root.findall(f"{NS}gear")]
    meshes = root.findall(f"{NS}mesh")
    motors = root.findall(f"{NS}motor")
    gear_set = set(gears)
    # Primary joints: the URDF joints whose child is not a gear, in file order (base first).
    primary = [
        j.get("name")
        for j in root.findall("joint")
        if j.find("child").get("link") not in gear_set and j.get("type") != "fixed"
    ]
    assert len(primary) == len(posture), (primary, posture)
    q = pin.neutral(model)
    for name, angle in zip(primary, posture):
        jm = model.joints[model.getJointId(name)]
        if jm.nq == 1:
            q[jm.idx_q] = angle
        else:  # continuous: (cos, sin)
            q[jm.idx_q : jm.idx_q + 2] = [np.cos(angle), np.sin(angle)]
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    m_full = pin.crba(model, data, q)
    m_full = np.triu(m_full) + np.triu(m_full, 1).T

    def frame(link):
        return model.getFrameId(link, pin.FrameType.BODY)

    def omega(link):
        # Rows of the angular velocity in world axes (Pinocchio: [linear; angular]).
        return pin.getFrameJacobian(model, data, frame(link), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[3:6]

    def axis(link):
        return data.oMf[frame(link)].rotation[:, 2]

    link_of_index = {}
    for g in root.findall(f"{NS}gear"):
        link_of_index[len(link_of_index)] = g.get("link")
    rows = []
    for m in meshes:
        a, b, c = m.get("gear_a"), m.get("gear_b"), m.get("carrier")
        ratio = float(m.get("ratio"))
        wc = omega(c)
        rows.append(axis(b) @ (omega(b) - wc) - ratio * (axis(a) @ (omega(a) - wc)))
    con = np.array(rows)
    v_primary = [model.joints[model.getJointId(n)].idx_v for n in primary]
    v_gears = [i for i in range(model.nv) if i not in v_primary]
    c_p, c_g = con[:, v_primary], con[:, v_gears]
    assert np.linalg.matrix_rank(c_g) == len(v_gears), "the meshes fix every gear rate"
    t = np.zeros((model.nv, len(primary)))
    t[v_primary, :] = np.eye(len(primary))
    t[v_gears, :] = -np.linalg.lstsq(c_g, c_p, rcond=None)[0]
    m_tot = t.T @ m_full @ t
    rotor_v = {}
    for j in root.findall("joint"):
        child = j.find("child").get("link")
        if child in gear_set and j.get("type") != "fixed":
            rotor_v[child] = model.joints[model.getJointId(j.get("name"))].idx_v
    a = np.array([[t[rotor_v[mo.get("rotor")], jj] for mo in motors] for jj in range(len(primary))])
    capacity = np.linalg.svd(np.linalg.solve(m_tot, a), compute_uv=False).min()

    def rel(x, ref):
        x, ref = np.asarray(x, float), np.asarray(ref, float)
        return float(np.abs(x - ref).max() / np.abs(ref).max())

    out = {
        "total_inertia": rel(m_tot, rbr["total_inertia"]),
        "structure_matrix": rel(a, rbr["train_structure_matrix"]),
        "capacity": rel(capacity, rbr["capacity"]),
        "dof": len(primary),
        "gears": len(gears),
        "meshes": len(meshes),
    }
    print(json.dumps(out))
    worst = max(out["total_inertia"], out["structure_matrix"], out["capacity"])
    return 0 if worst <= BOUND else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
