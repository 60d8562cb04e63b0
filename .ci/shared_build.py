#!/usr/bin/env python3
"""Checks that the README's two commands share one build.

`cargo run --release -- verify` builds rbr's library and binary; `cargo test --release` then
must compile no dependency again, only rbr's own targets. This script builds both ways with
`--message-format=json` (the second build reuses the first when the check holds, so it costs
nothing extra before `cargo test --release`) and compares the dependency artifacts: every
artifact of a non-workspace package in the test build must be one of the release build's
(file names carry cargo's metadata hash, which changes with the features), and none of
them may be compiled by the test build (cargo reports each artifact as fresh or not).

Exit 0 when they are shared, 1 naming each dependency built differently. `--self-test` checks
the comparison itself on a case where it must fail and one where it must pass.
"""
import json
import subprocess
import sys


def artifacts(lines, members):
    """[(package id, target name, kinds, file names, fresh)] of non-member artifacts.

    A package may be built more than once (for a build script on the host and for the
    target, or with other features), so each artifact is kept, not one per package."""
    out = []
    for line in lines:
        line = line.strip()
        if not line.startswith("{"):
            continue
        msg = json.loads(line)
        if msg.get("reason") != "compiler-artifact" or msg["package_id"] in members:
            continue
        out.append((msg["package_id"], msg["target"]["name"], ",".join(msg["target"]["kind"]),
                    tuple(sorted(msg["filenames"])), bool(msg.get("fresh"))))
    return out


def differences(build, test):
    """Dependency artifacts of the test build that it compiled (not fresh) or that the
    release build does not have (other file names: other features or profile)."""
    built = {a[:4] for a in build}
    return [
        f"{pid} ({name}, {kind}): {'compiled again' if not fresh else 'not in the release build'}: {list(files)}"
        for (pid, name, kind, files, fresh) in test
        if not fresh or (pid, name, kind, files) not in built
    ]


def self_test():
    def msg(pid, files, fresh=True, kind="lib"):
        return json.dumps({
            "reason": "compiler-artifact",
            "package_id": pid,
            "target": {"name": pid.split()[0], "kind": [kind]},
            "filenames": files,
            "fresh": fresh,
        })

    build = [msg("serde 1.0", ["libserde-aaaa.rlib"], False),
             msg("serde 1.0", ["libserde-hhhh.rlib"], False),
             msg("rbr 0.1", ["librbr-1.rlib"], False)]
    members = {"rbr 0.1"}
    b = artifacts(build, members)
    cases = {
        "a member compiled again is allowed":
            ([msg("serde 1.0", ["libserde-aaaa.rlib"]), msg("rbr 0.1", ["librbr-2.rlib"], False)], 0),
        "both builds of a package built twice, reused":
            ([msg("serde 1.0", ["libserde-hhhh.rlib"]), msg("serde 1.0", ["libserde-aaaa.rlib"])], 0),
        "other features: other file names":
            ([msg("serde 1.0", ["libserde-bbbb.rlib"])], 1),
        "one of a package's two builds changed":
            ([msg("serde 1.0", ["libserde-aaaa.rlib"]), msg("serde 1.0", ["libserde-cccc.rlib"])], 1),
        "the same files, compiled again":
            ([msg("serde 1.0", ["libserde-aaaa.rlib"], False)], 1),
        "an extra dependency":
            ([msg("tempfile 3", ["libtempfile-dddd.rlib"], False)], 1),
    }
    for what, (test, expected) in cases.items():
        found = len(differences(b, artifacts(test, members)))
        assert found == expected, f"self-test: {what}: {found} differences, expected {expected}"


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
