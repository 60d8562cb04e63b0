#!/usr/bin/env python3
"""Checks that the README's two commands share one build.

`cargo run --release -- verify` builds rbr's library and binary; `cargo test --release` then
must compile no dependency again, only rbr's own targets. This script builds both ways with
`--message-format=json` (the second build reuses the first when the check holds, so it costs
nothing extra before `cargo test --release`) and compares the dependency artifacts: every
artifact of a non-workspace package in the test build must be one of the release build's
(file names carry cargo's metadata hash, which changes with the features).

Exit 0 when they are shared, 1 naming each dependency built differently. `--self-test` checks
the comparison itself on a case where it must fail and one where it must pass.
"""
import json
import subprocess
import sys


def artifacts(lines, members):
    """{(package id, target name, kind): sorted file names} of non-member artifacts."""
    out = {}
    for line in lines:
        line = line.strip()
        if not line.startswith("{"):
            continue
        msg = json.loads(line)
        if msg.get("reason") != "compiler-artifact" or msg["package_id"] in members:
            continue
        key = (msg["package_id"], msg["target"]["name"], ",".join(msg["target"]["kind"]))
        out[key] = sorted(msg["filenames"])
    return out


def differences(build, test):
    """Dependency artifacts of the test build that the release build does not have."""
    return [
        f"{pid} ({name}, {kind}): test build {files}, release build {build.get((pid, name, kind))}"
        for (pid, name, kind), files in sorted(test.items())
        if build.get((pid, name, kind)) != files
    ]


def self_test():
    def msg(pid, files):
        return json.dumps({
            "reason": "compiler-artifact",
            "package_id": pid,
            "target": {"name": pid.split()[0], "kind": ["lib"]},
            "filenames": files,
        })

    build = [msg("serde 1.0", ["libserde-aaaa.rlib"]), msg("rbr 0.1", ["librbr-1.rlib"])]
    same = [msg("serde 1.0", ["libserde-aaaa.rlib"]), msg("rbr 0.1", ["librbr-2.rlib"])]
    other = [msg("serde 1.0", ["libserde-bbbb.rlib"])]
    extra = [msg("tempfile 3", ["libtempfile-cccc.rlib"])]
    members = {"rbr 0.1"}
    b = artifacts(build, members)
    assert differences(b, artifacts(same, members)) == [], "a rebuilt member is allowed"
    assert len(differences(b, artifacts(other, members))) == 1, "other features must fail"
    assert len(differences(b, artifacts(extra, members))) == 1, "an extra dependency must fail"


def cargo_json(args):
    run = subprocess.run(["cargo", *args, "--message-format=json"], stdout=subprocess.PIPE,
                         text=True)
    if run.returncode != 0:
        sys.exit(f"shared build: `cargo {' '.join(args)}` failed (exit {run.returncode})")
    return run.stdout.splitlines()


def main():
    self_test()
    if sys.argv[1:] == ["--self-test"]:
        print("shared build: self-test passed")
        return 0
    meta = json.loads(subprocess.run(["cargo", "metadata", "--no-deps", "--format-version=1"],
                                     stdout=subprocess.PIPE, text=True, check=True).stdout)
    members = set(meta["workspace_members"])
    build = artifacts(cargo_json(["build", "--release"]), members)
    test = artifacts(cargo_json(["test", "--release", "--no-run"]), members)
    diff = differences(build, test)
    if diff:
        print(f"shared build: FAILED, {len(diff)} dependency artifacts of `cargo test --release` "
              "differ from `cargo build --release` (a dev-dependency or a test-only feature "
              "changes a shared dependency's features):")
        for d in diff:
            print("  " + d)
        return 1
    print(f"shared build: `cargo test --release` reuses all {len(test)} dependency artifacts "
          f"of `cargo build --release` ({len(build)} built)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
