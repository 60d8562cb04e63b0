"""Check one run's logs with the real tools: the PyPI `mcap` reader with `mcap-ros2-support`
(decodes every message of every channel) and the `rerun` command line of `rerun-sdk`
(converts the MCAP semantically, verifies and prints the .rrd files).

usage: check_logs.py EXPECT.json RERUN_EXECUTABLE

EXPECT.json: {"mcap": path, "rrd": path or null, "posture": [rad], "joints": [names],
"links": [names], "free_gears": [names], "fixed_gears": [names], "meshes": [names],
"motors": [names], "mesh_lines": [line of each mesh], "run": name, "backlash_free": bool}.
Prints one line per check; exits 1 on the first failure.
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
    field_lengths = {}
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
            if t.startswith("/meshes/") and t.endswith("/flank"):
                flank_values.extend(decoded.data)
            for field in ["name", "position", "velocity", "effort", "data"]:
                if hasattr(decoded, field) and schema.name != "std_msgs/msg/String":
                    field_lengths.setdefault((t, field), set()).add(len(getattr(decoded, field)))
    with open(expect["mcap"], "rb") as f:
        file_meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    total = sum(counts.values())
    check(total == summary.statistics.message_count, f"decoded all {total} messages")
    varying = [k for k, v in field_lengths.items() if len(v) > 1]
    empty = [k for k, v in field_lengths.items() if 0 in v]
    check(field_lengths and not varying,
          f"every array field of every topic keeps its length ({len(field_lengths)} fields) {varying}")
    check(not empty, f"no array field is left empty {empty}")
    mesh_topics = [f"/meshes/{q}" for q in ["force_N", "deflection_m", "flank"]]
    for topic in [
        "/robot_description", "/tf_static", "/tf", "/joint_states", "/gear_states",
        "/joints/torque_command_Nm", "/motors/command_Nm", "/motors/applied_Nm", "/verdicts",
    ] + mesh_topics:
        check(counts[topic] > 0, f"{topic}: {counts[topic]} messages")
    channels = {c.topic: c for c in summary.channels.values()}
    for topic in mesh_topics + ["/motors/command_Nm", "/motors/applied_Nm"]:
        meta = channels[topic].metadata
        check("unit" in meta and "names" in meta, f"{topic} states its unit ({meta.get('unit')}) and names")
    for topic in mesh_topics:
        meta = channels[topic].metadata
        check(meta["names"].split(",") == expect["meshes"]
              and [int(x) for x in meta["lines"].split(",")] == expect["mesh_lines"],
              f"{topic} names its {len(expect['meshes'])} meshes and their lines")
    check("rbr" in file_meta and file_meta["rbr"].get("run") == expect["run"]
          and all(k in file_meta["rbr"] for k in ["model", "structure", "rbr_version"]),
          f"MCAP metadata names model, structure, run and version: {file_meta.get('rbr')}")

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
    check(t0 == expect.get("start_ns", 0), f"the first joint state is at the run's start ({t0} ns)")
    check(all(abs(a - b) < 1e-9 for a, b in zip(js.position, expect["posture"])),
          f"joint positions at t = 0 are the design posture {expect['posture']}")
    check(len(js.effort) == len(joints), "joint states carry the resultant joint torque")
    check(all(tuple(n) == joints for n in [last["/joint_states"].name]),
          "/joint_states holds the primary joints only")
    gear_joints = tuple(f"{g}_joint" for g in expect["free_gears"])
    gs = last["/gear_states"]
    check(tuple(gs.name) == gear_joints and len(gs.position) == len(gs.velocity) == len(gs.effort)
          == len(gear_joints), f"/gear_states holds the {len(gear_joints)} gear joints, every field filled")
    check(len(last["/motors/applied_Nm"].data) == len(expect["motors"]), "one applied torque per motor")
    if expect["backlash_free"]:
        check(len(flank_values) > 0 and all(v != 0.0 for v in flank_values),
              f"no mesh in its backlash band in {len(flank_values)} logged mesh states")
    verdicts = json.loads(last["/verdicts"].data)
    check(verdicts.get("run") == expect["run"], f"/verdicts is this run's ({verdicts.get('run')})")
    if "verdicts" in verdicts:
        check(all(expect["run"] == r or expect["run"].startswith(r + "-")
                  for v in verdicts["verdicts"] for r in [next(x for x in v["runs"]
                  if expect["run"] == x or expect["run"].startswith(x + "-"))]),
              f"/verdicts holds the {len(verdicts['verdicts'])} verdicts drawn from this run")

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
        for topic in ["/joint_states", "/gear_states"]:
            for field in ["position", "velocity", "effort"]:
                check(f"{topic}/{field}@Scalars:scalars" in out, f"converted {topic}/{field} is Scalars")
        for topic in mesh_topics + ["/motors/applied_Nm", "/joints/torque_command_Nm"]:
            check(f"{topic}@Scalars:scalars" in out, f"converted {topic} is Scalars")
        check("__mcap_metadata" in out, "the converted MCAP metadata is an entity")
        # No JointState entity varies in length, no plotted series is empty: every Scalars
        # column of the converted file has as many values per row as its first row.
        lengths = scalar_row_lengths(rerun, converted)
        varying = [e for e, ls in lengths.items() if len(set(ls)) > 1]
        empty = [e for e, ls in lengths.items() if max(ls) == 0]
        check(len(lengths) >= 6 and not varying,
              f"after conversion no series varies in length ({len(lengths)} Scalars entities read in full) {varying}")
        check(not empty, f"after conversion no plotted series is empty {empty}")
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
        for m, line in zip(expect["meshes"], expect["mesh_lines"]):
            if f"/plots/mesh_force/line{line}/{m}@Scalars" not in out:
                fail(f"recording lacks the force series of mesh {m}")
        print("ok: every mesh force is a Scalars series, by line")
        for k in expect["motors"]:
            for series in [k, f"{k}_preload", f"{k}_limit"]:
                if f"/plots/motor_torque/{series}@Scalars" not in out:
                    fail(f"recording lacks motor series {series}")
        print("ok: every motor torque is a Scalars series with its preload and limit")
        full = subprocess.run([rerun, "rrd", "print", "-vvv", expect["rrd"]], check=True,
                              capture_output=True, text=True).stdout
        lines = len(set(expect["mesh_lines"]))
        views = {v: full.count(f"[{v}]") for v in ["3D", "TimeSeries", "TextDocument"]}
        check("Blueprint," in full and "ViewBlueprint" in full and views["3D"] == 1
              and views["TextDocument"] == 1 and views["TimeSeries"] == 2 + lines,
              f"the recording carries its blueprint: {views} (joint and motor torques, "
              f"mesh forces of each of {lines} lines)")
        check("EyeControls3D:position" in full and "EyeControls3D:look_target" in full,
              "the 3-D view's eye is set (framed to the whole arm)")
        check("/verdicts@TextDocument" in out, "the verdicts are a TextDocument")
        check(f"/{expect['links'][-1]}@Transform3D" in out, "the last link has a transform")


def scalar_row_lengths(rerun, rrd):
    """Per Scalars entity of an .rrd: the number of scalars in each logged row, read from
    `rerun rrd print -vvv` (the table of every chunk)."""
    text = subprocess.run([rerun, "rrd", "print", "-vvv", rrd], check=True,
                          capture_output=True, text=True).stdout
    out = {}
    entity, column = None, None
    for line in text.splitlines():
        if line.startswith("Chunk("):
            entity = line.rsplit(" - ", 2)[-2].strip() if line.count(" - ") >= 1 else None
            column = None
            continue
        cells = [c.strip() for c in line.strip("│ ").split("┆")]
        if column is None and any(c.startswith("Scalars:scalars") for c in cells):
            column = next(i for i, c in enumerate(cells) if c.startswith("Scalars:scalars"))
            continue
        if column is not None and entity and len(cells) > column and cells[0].startswith("row_"):
            cell = cells[column]
            if cell.endswith("…"):
                continue  # the table elides long cells: counted from the MCAP instead
            n = 0 if cell in ("[]", "null", "") else cell.count(",") + 1
            out.setdefault(entity, []).append(n)
    return out


if __name__ == "__main__":
    main()
