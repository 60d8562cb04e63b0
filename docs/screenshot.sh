#!/usr/bin/env bash
# Remakes docs/replay.png: the default verification's `reversal` run replayed in the Rerun
# viewer, in the layout its .rrd carries. Run from anywhere: `bash docs/screenshot.sh`.
#
# Needs:
# - rbr: RBR (default `cargo run --release --`, or e.g. RBR=target/release/rbr);
# - the Rerun viewer 0.36.3, the `rerun` command of PyPI rerun-sdk==0.36.3: RERUN (default
#   `rerun` on PATH; .ci/run installs it as /var/cache/rbr/venv/bin/rerun);
# - a Vulkan driver for the headless viewer; Mesa's software one will do (Debian/Ubuntu:
#   apt-get install mesa-vulkan-drivers);
# - optional, to make the PNG small: ImageMagick (CONVERT, default `convert`; halves the
#   viewer's 2x pixels) and pngquant (PNGQUANT, default `pngquant`). Without them the PNG
#   is kept as the viewer wrote it.
# Settings: SIZE (window size in logical points, default 1280x800).
set -euo pipefail
cd "$(dirname "$0")/.."

RBR="${RBR:-cargo run --release --}"
RERUN="${RERUN:-rerun}"
CONVERT="${CONVERT:-convert}"
PNGQUANT="${PNGQUANT:-pngquant}"
SIZE="${SIZE:-1280x800}"
rrd=logs/chen-yao-3dof/reversal.rrd
out=docs/replay.png

command -v "$RERUN" >/dev/null || {
  echo "screenshot.sh: no Rerun viewer '$RERUN'; pip install rerun-sdk==0.36.3, or set RERUN" >&2
  exit 2
}
version="$("$RERUN" --version | cut -d' ' -f2)"
[ "$version" = 0.36.3 ] || echo "screenshot.sh: warning: rerun $version, the recording is made for 0.36.3" >&2

# The default verification with logs (exit 1: a verdict fails; 3: a required verdict is not
# applicable; the logs are written either way, and the screenshot shows what they hold).
rc=0
$RBR verify || rc=$?
[ "$rc" -eq 0 ] || [ "$rc" -eq 1 ] || [ "$rc" -eq 3 ] || exit "$rc"
[ -f "$rrd" ] || { echo "screenshot.sh: $rrd was not written (rbr built without the rerun feature?)" >&2; exit 1; }

# The viewer without a window (--headless) opens the recording in the layout it carries and,
# a few frames after starting, saves a screenshot and quits (--screenshot-to); a local
# recording of this size is loaded by then. It renders at 2 pixels per point. Meanwhile it
# listens for SDK connections; `--port auto` keeps it off a port in use. RUST_LOG=error keeps
# its start-up notices (software rasterizer, ports) out of the picture.
"$RERUN" analytics disable >/dev/null 2>&1 || true
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
RUST_LOG=error "$RERUN" "$rrd" --headless --hide-welcome-screen --port auto \
  --window-size "$SIZE" --screenshot-to "$tmp/shot.png" >"$tmp/viewer.log" 2>&1 || {
  cat "$tmp/viewer.log" >&2
  echo "screenshot.sh: the viewer failed (a Vulkan driver? mesa-vulkan-drivers)" >&2
  exit 1
}
[ -s "$tmp/shot.png" ] || { cat "$tmp/viewer.log" >&2; echo "screenshot.sh: no screenshot" >&2; exit 1; }

# Smaller: one pixel per logical point, then a 256-colour palette.
png="$tmp/shot.png"
if command -v "$CONVERT" >/dev/null; then
  "$CONVERT" "$png" -resize "$SIZE" "$tmp/small.png" && png="$tmp/small.png"
fi
if command -v "$PNGQUANT" >/dev/null; then
  "$PNGQUANT" --force --quality 60-95 --output "$tmp/quant.png" -- "$png" && png="$tmp/quant.png"
fi
cp "$png" "$out"
echo "wrote $out ($(wc -c <"$out") bytes)"
