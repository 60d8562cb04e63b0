"""A second engine for rbr's mesh forces: MuJoCo reads an emitted mechanism and replays a
logged run.

usage: check_mujoco.py MECHANISM.urdf RUN.mcap [--stiffness-scale S] [--horizons N]
       [--horizon-ms T] [--json]

The URDF's links, joints and inertias become an MJCF body tree (no geometry, no contacts,
semi-implicit Euler). Each `rbr:mesh` becomes a fixed tendon whose length is the mesh's
displacement along its line of action, `r_b (alpha_b - ratio alpha_a)`, each gear's
rotation relative to the mesh's carrier taken from this script's own kinematics of the URDF
at the run's first logged posture (own joint plus the projections on the gear's axis of the
joints from the root to its bearing, less those from the root to the carrier). The tendon carries rbr's contact law at geometric
stiffness: per flank a spring and a dashpot that never pull,
`max(0, c (delta - b/2) + d r) + min(0, c (delta + b/2) + d r)`, damping `2 zeta sqrt(c m)`
with m the two gears' axial inertias reduced to the line of action, applied explicitly at a
twentieth of the period of the stiffest two-gear mesh oscillator (about a fourteenth of the
coupled stiffest mode's). `--stiffness-scale` scales every mesh's stiffness, its damping
ratio kept (a negative control). The run's step, plant and faults are read from its
`/verdicts` message: an ideal plant without faults is required.

The run's motor torques (`/motors/applied_Nm`, every controller update: `--log-every 1`) are
replayed over `N` horizons of `T` ms spread evenly over the run after its first tenth, each
started from rbr's logged state (its rates advanced half of rbr's step, to the logged
instant). At every update inside a horizon MuJoCo's mean force over rbr's step centred on
that instant (the impulse rbr's leapfrog step carries) is compared with the force rbr
logged for the step.

Prints one line per horizon and a summary; with --json, the figures as one JSON object:
`worst_force_error` (largest difference over each mesh's peak), the same
`worst_force_error_after_start` leaving out each horizon's first update (where MuJoCo still
has rbr's state), `smallest_force_error` (per-mesh smallest force after each horizon's first
update, largest relative difference), `contact_losses` (MuJoCo's and rbr's counts, both at
rbr's updates), `offset_residual_m` (largest disagreement of the script's tendon kinematics
with rbr's logged deflections).
"""

import argparse
import json
import math
import sys
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

RBR = "{urn:rbr:gear-train:1}"


def rpy_matrix(rpy):
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def quat_of(m):
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(m, dtype=float).flatten())
    return q


def fmt(values):
    return " ".join(repr(float(x)) for x in values)


def floats(text, default="0 0 0"):
    return [float(x) for x in (text or default).split()]


def origin(el):
    o = el.find("origin") if el is not None else None
    if o is None:
        return np.zeros(3), np.eye(3)
    return np.array(floats(o.get("xyz"))), rpy_matrix(floats(o.get("rpy")))


class Mechanism:
    """The URDF's tree and the rbr extension."""

    def __init__(self, path):
        root = ET.parse(path).getroot()
        self.links = {l.get("name"): l for l in root.findall("link")}
        self.joints = root.findall("joint")
        self.child_joint = {j.find("child").get("link"): j for j in self.joints}
        children = {j.find("child").get("link") for j in self.joints}
        roots = [n for n in self.links if n not in children]
        if len(roots) != 1:
            raise SystemExit(f"{path}: expected one root link, found {roots}")
        self.root = roots[0]
        self.gears = {g.get("link"): g for g in root.findall(f"{RBR}gear")}
        self.meshes = root.findall(f"{RBR}mesh")
        self.motors = root.findall(f"{RBR}motor")

    def moving(self, joint):
        kind = joint.get("type")
        if kind not in ("revolute", "continuous", "fixed"):
            raise SystemExit(f"joint `{joint.get('name')}`: type {kind} is not handled")
        return kind != "fixed"

    def mjcf(self, dt, gravity):
        """The MJCF text of the tree."""
        out = [
            '<mujoco model="rbr-replay">',
            '  <compiler angle="radian" autolimits="false"/>',
            f'  <option timestep="{dt!r}" integrator="Euler" gravity="{gravity[0]} {gravity[1]} {gravity[2]}">',
            '    <flag contact="disable" constraint="disable"/>',
            "  </option>",
            "  <worldbody>",
        ]
        kids = {}
        for j in self.joints:
            kids.setdefault(j.find("parent").get("link"), []).append(j)

        def body(joint, indent):
            child = joint.find("child").get("link")
            pos, rot = origin(joint)
            pad = " " * indent
            out.append(
                f'{pad}<body name="{child}" pos="{fmt(pos)}" quat="{fmt(quat_of(rot))}">'
            )
            inertial = self.links[child].find("inertial")
            if inertial is not None:
                mass = float(inertial.find("mass").get("value"))
                ipos, irot = origin(inertial)
                i = inertial.find("inertia")
                tensor = np.array(
                    [
                        [float(i.get("ixx")), float(i.get("ixy")), float(i.get("ixz"))],
                        [float(i.get("ixy")), float(i.get("iyy")), float(i.get("iyz"))],
                        [float(i.get("ixz")), float(i.get("iyz")), float(i.get("izz"))],
                    ]
                )
                full = irot @ tensor @ irot.T
                if mass > 0:
                    out.append(
                        f'{pad}  <inertial pos="{fmt(ipos)}" mass="{mass!r}" fullinertia="{fmt([full[0, 0], full[1, 1], full[2, 2], full[0, 1], full[0, 2], full[1, 2]])}"/>'
                    )
            if self.moving(joint):
                axis = floats(joint.find("axis").get("xyz") if joint.find("axis") is not None else "1 0 0")
                dyn = joint.find("dynamics")
                damping = float(dyn.get("damping", "0")) if dyn is not None else 0.0
                out.append(
                    f'{pad}  <joint name="{joint.get("name")}" type="hinge" axis="{fmt(axis)}" damping="{damping!r}"/>'
                )
            for k in kids.get(child, []):
                body(k, indent + 2)
            out.append(f"{pad}</body>")

        for j in kids.get(self.root, []):
            body(j, 4)
        out += ["  </worldbody>", "</mujoco>"]
        return "\n".join(out)


def decode(path):
    """Per topic, the list of (time s, decoded message)."""
    topics = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(
            topics=["/joint_states", "/gear_states", "/motors/applied_Nm", "/meshes/force_N", "/meshes/deflection_m", "/verdicts"]
        ):
            topics.setdefault(channel.topic, []).append((message.log_time * 1e-9, decoded))
    return topics


def law(delta, rate, c, d, b):
    plus = c * (delta - b / 2) + d * rate
    minus = c * (delta + b / 2) + d * rate
    return np.maximum(plus, 0.0) + np.minimum(minus, 0.0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("urdf")
    ap.add_argument("mcap")
    ap.add_argument("--stiffness-scale", type=float, default=1.0)
    ap.add_argument("--horizons", type=int, default=20)
    ap.add_argument("--horizon-ms", type=float, default=20.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    mech = Mechanism(args.urdf)
    log = decode(args.mcap)
    for t in ("/joint_states", "/gear_states", "/motors/applied_Nm", "/meshes/force_N", "/meshes/deflection_m"):
        if t not in log:
            raise SystemExit(f"{args.mcap}: no {t} messages (log with --log-every 1)")
    # The run's conditions, from its own log: its step, an ideal plant, no faults.
    conditions = json.loads(log["/verdicts"][-1][1].data) if "/verdicts" in log else None
    if conditions is None:
        raise SystemExit(f"{args.mcap}: no /verdicts message (a run rbr finished)")
    plant, faults = conditions["plant"], conditions["faults"]
    if any(plant[k] for k in ("mesh_loss", "bearing_friction", "bearing_viscous", "joint_counts", "motor_counts", "latency", "inertia_error")):
        raise SystemExit(f"{args.mcap}: the run's plant is not ideal ({plant}); replay an ideal-plant run")
    if faults["reversed_line"] is not None or faults["no_preload"] or faults["backlash_scale"] != 1.0 or faults.get("preload_scale", 1.0) != 1.0:
        raise SystemExit(f"{args.mcap}: the run has injected faults ({faults}); replay a run without")
    rbr_dt = float(conditions["dt"])
    times = np.array([t for t, _ in log["/joint_states"]])
    period = float(np.median(np.diff(times)))
    names = list(log["/joint_states"][0][1].name) + list(log["/gear_states"][0][1].name)
    pos = np.array(
        [list(a.position) + list(b.position) for (_, a), (_, b) in zip(log["/joint_states"], log["/gear_states"])]
    )
    vel = np.array(
        [list(a.velocity) + list(b.velocity) for (_, a), (_, b) in zip(log["/joint_states"], log["/gear_states"])]
    )
    motors = np.array([list(m.data) for _, m in log["/motors/applied_Nm"]])
    forces = np.array([list(m.data) for _, m in log["/meshes/force_N"]])
    deflections = np.array([list(m.data) for _, m in log["/meshes/deflection_m"]])

    # Kinematics at the first logged posture: world pose of every link, axis of every joint.
    joint_of = {j.get("name"): j for j in mech.joints}
    angle = {n: pos[0, k] for k, n in enumerate(names)}
    world = {mech.root: (np.zeros(3), np.eye(3))}
    axis_world = {}

    def pose(link):
        if link in world:
            return world[link]
        j = mech.child_joint[link]
        ppos, prot = pose(j.find("parent").get("link"))
        opos, orot = origin(j)
        rot = prot @ orot
        if mech.moving(j):
            a = np.array(floats(j.find("axis").get("xyz")))
            a = a / np.linalg.norm(a)
            axis_world[j.get("name")] = rot @ a
            q = angle.get(j.get("name"), 0.0)
            rot = rot @ rpy_axis(a, q)
        world[link] = (ppos + prot @ opos, rot)
        return world[link]

    def rpy_axis(a, q):
        k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        return np.eye(3) + math.sin(q) * k + (1 - math.cos(q)) * k @ k

    for link in mech.links:
        pose(link)

    def path_joints(link):
        """Moving joints from the root down to `link`."""
        out = []
        while link != mech.root:
            j = mech.child_joint[link]
            if mech.moving(j):
                out.append(j.get("name"))
            link = j.find("parent").get("link")
        return out

    index = {n: k for k, n in enumerate(names)}
    size = len(names)

    def relative(gear, carrier):
        """Coefficients over the coordinates of a gear's rotation about its axis relative to
        the carrier."""
        g = mech.gears[gear]
        bearing = mech.child_joint[gear].find("parent").get("link")
        u = world[gear][1] @ np.array([0.0, 0.0, 1.0])
        coef = np.zeros(size)
        if g.get("fixed") != "true":
            coef[index[mech.child_joint[gear].get("name")]] += 1.0
        # The bearing link's rotation relative to the carrier, about the gear's axis: the
        # joints from the root to the bearing less those from the root to the carrier.
        for jn in path_joints(bearing):
            coef[index[jn]] += float(axis_world[jn] @ u)
        for jn in path_joints(carrier):
            coef[index[jn]] -= float(axis_world[jn] @ u)
        return coef

    def pitch_radius(gear, wheel):
        w = mech.gears[gear].findall(f"{RBR}wheel")[int(wheel)]
        return float(w.get("module")) * float(w.get("teeth")) / 2.0

    count = len(mech.meshes)
    jac = np.zeros((count, size))
    c = np.zeros(count)
    d = np.zeros(count)
    b = np.zeros(count)
    own_freq = np.zeros(count)
    for i, m in enumerate(mech.meshes):
        ga, gb, carrier = m.get("gear_a"), m.get("gear_b"), m.get("carrier")
        ra, rb = pitch_radius(ga, m.get("wheel_a")), pitch_radius(gb, m.get("wheel_b"))
        ratio = float(m.get("ratio"))
        jac[i] = rb * (relative(gb, carrier) - ratio * relative(ga, carrier))
        c[i] = float(m.get("stiffness")) * args.stiffness_scale
        ja = floats(mech.gears[ga].get("inertia"))[2]
        jb = floats(mech.gears[gb].get("inertia"))[2]
        inertia = 1.0 / (ra * ra / ja + rb * rb / jb)
        d[i] = 2.0 * float(m.get("damping_ratio")) * math.sqrt(c[i] * inertia)
        b[i] = float(m.get("backlash"))
        own_freq[i] = math.sqrt(c[i] / inertia)
    offset = pos @ jac.T - deflections
    offset_residual = float(np.abs(offset - offset[0]).max())
    offset = offset[0]

    dt = 2 * math.pi / own_freq.max() / 20.0
    sub = max(1, round(rbr_dt / dt))
    dt = rbr_dt / sub
    steps_per_update = round(period / dt)
    model = mujoco.MjModel.from_xml_string(mech.mjcf(dt, (0.0, 0.0, -9.81)))
    data = mujoco.MjData(model)
    # MuJoCo's coordinates in rbr's order.
    qadr = np.array([model.jnt_qposadr[model.joint(n).id] for n in names])
    dadr = np.array([model.jnt_dofadr[model.joint(n).id] for n in names])
    # A motor's torque pair (rotor +tau u, stator -tau u) is a generalized force on the
    # rotor's own joint alone when the stator is the rotor's parent link and u its joint axis.
    for m in mech.motors:
        j = mech.child_joint[m.get("rotor")]
        axis = floats(j.find("axis").get("xyz"))
        if j.find("parent").get("link") != m.get("stator") or axis != [0.0, 0.0, 1.0]:
            raise SystemExit(f"{args.urdf}: motor `{m.get('name')}`: stator `{m.get('stator')}` is not its rotor's parent link about z; not handled")
    rotor = [index[mech.child_joint[m.get("rotor")].get("name")] for m in mech.motors]

    updates = int(round(args.horizon_ms * 1e-3 / period))
    # Horizons spread over the run after its first tenth (the arm leaves the static preload).
    starts = np.linspace(len(times) // 10, len(times) - updates - 2, args.horizons).astype(int)
    peak = np.abs(forces).max(axis=0)
    worst = 0.0
    worst_later = 0.0
    smallest_mj = np.full(count, np.inf)
    smallest_rbr = np.full(count, np.inf)
    losses_mj = 0
    losses_rbr = 0
    half = sub // 2
    for h, k0 in enumerate(starts):
        mujoco.mj_resetData(model, data)
        data.qpos[qadr] = pos[k0]
        # rbr's rates lag its positions by half its step: advanced to the logged instant.
        data.qvel[dadr] = vel[k0] + (vel[k0 + 1] - vel[k0]) * (rbr_dt / 2.0) / period
        horizon_worst = 0.0
        fine = []
        for k in range(k0, k0 + updates):
            tau = np.zeros(model.nv)
            for m, r in enumerate(rotor):
                tau[dadr[r]] += motors[k, m]
            for s_ in range(steps_per_update):
                q = data.qpos[qadr]
                v = data.qvel[dadr]
                f = law(jac @ q - offset, jac @ v, c, d, b)
                fine.append(f)
                qfrc = tau.copy()
                qfrc[dadr] -= jac.T @ f
                data.qfrc_applied[:] = qfrc
                mujoco.mj_step(model, data)
        fine = np.array(fine)
        loaded_mj = np.abs(forces[k0]) > 0
        for offset_k, k in enumerate(range(k0, k0 + updates)):
            at = offset_k * steps_per_update
            # rbr's step from t_k carries the impulse of [t_k - dt/2, t_k + dt/2] (its
            # leapfrog); the horizon's first update has only the instant.
            mean = fine[at] if at == 0 else fine[at - half : at + half].mean(axis=0)
            err = np.abs(mean - forces[k]) / np.where(peak > 0, peak, 1.0)
            horizon_worst = max(horizon_worst, float(err.max()))
            if offset_k > 0:
                worst_later = max(worst_later, float(err.max()))
            on = np.abs(forces[k]) > 0
            on_mj = np.abs(mean) > 0
            if offset_k > 0:
                losses_rbr += int(np.sum((np.abs(forces[k - 1]) > 0) & ~on))
                losses_mj += int(np.sum(loaded_mj & ~on_mj))
                smallest_rbr = np.where(on, np.minimum(smallest_rbr, np.abs(forces[k])), smallest_rbr)
                smallest_mj = np.where(on_mj, np.minimum(smallest_mj, np.abs(mean)), smallest_mj)
            loaded_mj = on_mj
        worst = max(worst, horizon_worst)
        if not args.json:
            print(f"horizon {h + 1} from t = {times[k0]:.4f} s: worst force error {100 * horizon_worst:.3f} % of the mesh's peak")
    finite = np.isfinite(smallest_rbr) & np.isfinite(smallest_mj)
    smallest_err = float(np.max(np.abs(smallest_mj[finite] - smallest_rbr[finite]) / smallest_rbr[finite])) if finite.any() else 0.0
    result = {
        "meshes": count,
        "dt_s": dt,
        "horizons": args.horizons,
        "horizon_s": updates * period,
        "worst_force_error": worst,
        "worst_force_error_after_start": worst_later,
        "smallest_force_error": smallest_err,
        "contact_losses": {"mujoco": losses_mj, "rbr": losses_rbr},
        "offset_residual_m": offset_residual,
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"MuJoCo {mujoco.__version__} at dt {dt:.3e} s, {count} meshes: worst force error {100 * worst:.3f} % of a mesh's peak; "
            f"per-mesh smallest force {100 * smallest_err:.3f} %; contact losses {losses_mj} (MuJoCo) vs {losses_rbr} (rbr); "
            f"tendon kinematics vs rbr's deflections {offset_residual:.2e} m"
        )


if __name__ == "__main__":
    sys.exit(main())
