"""Check one run's logs with the real tools: the PyPI `mcap` reader with `mcap-ros2-support`
(decodes every message of every channel) and the `rerun` command line of `rerun-sdk`
(converts the MCAP semantically, verifies and prints the .rrd files).

usage: check_logs.py EXPECT.json RERUN_EXECUTABLE

EXPECT.json: {"mcap": path, "rrd": path or null, "posture": [rad], "joints": [names],
"links": [names], "free_gears": [names], "fixed_gears": [names], "meshes": [names],
"motors": [names], "backlash_free": bool}. Prints one line per check; exits 1 on the first
failure.
"""

import json
import subprocess
import sys
import tempfile
from collections import Counter

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def fail(msg):
    print(f"FAIL: {msg}")
    sys.exit(1)


def check(cond, msg):
    if not cond:
        fail(msg)
    print(f"ok: {msg}")


def main():
    expect = json.load(open(sys.argv[1]))
    rerun = sys.argv[2]

    # 1. Every message of every channel decodes as its ROS 2 type.
    counts = Counter()
    first = {}
    last = {}
    tf_children = []
    flank_values = []
    with open(expect["mcap"], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        check(summary is not None and summary.statistics is not None, "MCAP has a summary")
        check(len(summary.chunk_indexes) > 0, "MCAP has chunk indexes")
        check(
            all(c.compression == "zstd" for c in summary.chunk_indexes),
            "every chunk is zstd-compressed",
        )
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            t = channel.topic
            counts[t] += 1
            first.setdefault((t, tuple(getattr(decoded, "name", []))), (message.log_time, decoded))
            last[t] = decoded
            if t == "/tf":
                tf_children.append({x.child_frame_id for x in decoded.transforms})
            if t == "/meshes/flank":
                flank_values.extend(decoded.position)
    total = sum(counts.values())
    check(total == summary.statistics.message_count, f"decoded all {total} messages")
    for topic in [
        "/robot_description", "/tf_static", "/tf", "/joint_states", "/joint_torque_command",
        "/motors/command", "/motors/applied", "/meshes/state", "/meshes/flank", "/verdicts",
    ]:
        check(counts[topic] > 0, f"{topic}: {counts[topic]} messages")

    urdf = last["/robot_description"].data
    check("<robot" in urdf and all(f'link name="{g}"' in urdf for g in expect["free_gears"]),
          "/robot_description is the URDF with every gear link")
    static_children = {x.child_frame_id for x in last["/tf_static"].transforms}
    check(static_children == set(expect["fixed_gears"]), "/tf_static holds every fixed gear")
    moving = set(expect["links"][1:]) | set(expect["free_gears"])
    check(all(c == moving for c in tf_children),
          f"every /tf message holds every moving link and gear ({len(moving)} frames)")
    joints = tuple(expect["joints"])
    t0, js = first[("/joint_states", joints)]
    check(t0 == 0, "the first joint state is at t = 0")
    check(all(abs(a - b) < 1e-9 for a, b in zip(js.position, expect["posture"])),
          f"joint positions at t = 0 are the design posture {expect['posture']}")
    check(len(js.effort) == len(joints), "joint states carry the resultant joint torque")
    gear_joints = tuple(f"{g}_joint" for g in expect["free_gears"])
    check(("/joint_states", gear_joints) in first, "gear joints are in /joint_states")
    check(tuple(last["/meshes/state"].name) == tuple(expect["meshes"]), "mesh names")
    check(tuple(last["/motors/applied"].name) == tuple(expect["motors"]), "motor names")
    if expect["backlash_free"]:
        check(len(flank_values) > 0 and all(v != 0.0 for v in flank_values),
              f"no mesh in its backlash band in {len(flank_values)} logged mesh states")
    verdicts = json.loads(last["/verdicts"].data)
    check(isinstance(verdicts, list) and all("name" in v for v in verdicts),
          f"/verdicts holds {len(verdicts)} verdicts")

    # 2. The rerun CLI turns the MCAP into semantic entities, not raw message blobs.
    with tempfile.TemporaryDirectory() as d:
        converted = f"{d}/converted.rrd"
        subprocess.run([rerun, "mcap", "convert", expect["mcap"], "-o", converted],
                       check=True, capture_output=True)
        subprocess.run([rerun, "rrd", "verify", converted], check=True, capture_output=True)
        out = subprocess.run([rerun, "rrd", "print", "-v", converted], check=True,
                             capture_output=True, text=True).stdout
        check("/tf@Transform3D:child_frame" in out, "converted /tf is Transform3D")
        check("/tf_static@Transform3D:child_frame" in out, "converted /tf_static is Transform3D")
        for topic in ["/joint_states", "/motors/applied", "/meshes/state"]:
            check(f"{topic}/effort@Scalars:scalars" in out, f"converted {topic} effort is Scalars")
        data = subprocess.run([rerun, "rrd", "print", "-vvv", converted], check=True,
                              capture_output=True, text=True).stdout
        missing = [g for g in expect["free_gears"] if f"[{g}]" not in data]
        check(not missing, f"converted Transform3D child frames name every free gear {missing}")

    # 3. rbr's own recording verifies and holds the expected entities.
    if expect["rrd"]:
        subprocess.run([rerun, "rrd", "verify", expect["rrd"]], check=True, capture_output=True)
        print("ok: rerun rrd verify passes on the recording")
        out = subprocess.run([rerun, "rrd", "print", "-v", expect["rrd"]], check=True,
                             capture_output=True, text=True).stdout
        for g in expect["free_gears"] + expect["fixed_gears"]:
            if f"/{g}/wheels@Cylinders3D" not in out:
                fail(f"recording lacks the wheels of gear {g}")
        print("ok: every gear is drawn (Cylinders3D)")
        for m in expect["meshes"]:
            if f"/plots/mesh_force/{m}@Scalars" not in out:
                fail(f"recording lacks the force series of mesh {m}")
        print("ok: every mesh force is a Scalars series")
        for k in expect["motors"]:
            if f"/plots/motor_applied/{k}@Scalars" not in out:
                fail(f"recording lacks motor {k}")
        print("ok: every motor torque is a Scalars series")
        check("/verdicts@TextDocument" in out, "the verdicts are a TextDocument")
        check(f"/{expect['links'][-1]}@Transform3D" in out, "the last link has a transform")


if __name__ == "__main__":
    main()
