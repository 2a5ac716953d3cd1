#!/usr/bin/env bash
# The viewer page in a real browser: fuses the shared kick session, serves
# it with `skelfuse view` (with and without the Kinect skeleton), a made-up
# 60-minute fuse output, and the raw session with `skelfuse view --live`,
# and runs tools/browser/check.mjs against them and against the fused
# report.html opened from disk, in headless Chromium (WebGL by SwiftShader,
# no GPU).
#
#   bash tools/browser/run.sh [--screenshots DIR]
#
# With --screenshots DIR (e.g. docs/images) it also writes viewer.png and
# viewer_live.png there; every screenshot goes to SKELFUSE_BROWSER_SHOTS
# (default: a new temp folder, kept; its name is printed).
#
# Installs what it needs: Debian's chromium when /usr/bin/chromium is
# missing, and playwright-core from npm into a cache outside the checkout
# (SKELFUSE_BROWSER_CACHE, default ~/.cache/skelfuse-browser). Needs
# ../shared (the shared sessions): without it, says so and exits 0.
set -euo pipefail
cd "$(dirname "$0")/../.."

screenshots=""
while [ $# -gt 0 ]; do
    case "$1" in
        --screenshots) screenshots="$(mkdir -p "$2" && cd "$2" && pwd)"; shift 2 ;;
        *) echo "usage: $0 [--screenshots DIR]" >&2; exit 2 ;;
    esac
done

shared=../shared/data
if [ ! -d "$shared/sessions" ]; then
    echo "browser: ../shared not found: skipped" >&2
    exit 0
fi
session="$shared/sessions/kick_cmu11_01"
cache="${SKELFUSE_BROWSER_CACHE:-$HOME/.cache/skelfuse-browser}"
# The version checked against; a new release is a deliberate bump here.
playwright=playwright-core@1.66.1

if [ ! -x /usr/bin/chromium ]; then
    echo "browser: installing chromium (Debian)"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
if [ "$(cd "$cache" 2>/dev/null && node -p 'require("playwright-core/package.json").version' 2>/dev/null)" != "${playwright#*@}" ]; then
    echo "browser: installing $playwright into $cache"
    mkdir -p "$cache"
    [ -f "$cache/package.json" ] || echo '{"private": true}' > "$cache/package.json"
    # playwright-core downloads no browser: it drives /usr/bin/chromium.
    (cd "$cache" && npm install --silent --no-audit --no-fund --no-save "$playwright")
fi
export SKELFUSE_BROWSER_CACHE="$cache"

cargo build --release --quiet
bin="${CARGO_TARGET_DIR:-target}/release/skelfuse"
work="$(mktemp -d)"
pids=()
cleanup() {
    for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
    rm -rf "$work"
}
trap cleanup EXIT
export SKELFUSE_BROWSER_SHOTS="${SKELFUSE_BROWSER_SHOTS:-$(mktemp -d -t skelfuse-browser-shots.XXXXXX)}"

"$bin" fuse "$session" --out "$work/kick" --events >/dev/null
# One output with the camera's skeleton (fuse writes kinect_skeleton.csv)
# and one without, as an older fuse output is.
cp -r "$work/kick" "$work/kick_no_kinect"
rm -f "$work/kick_no_kinect/kinect_skeleton.csv"

node tools/browser/long_session.mjs "$work/long" 60

# Starts `skelfuse view ARGS` on a free port; sets $url to the address it
# prints.
serve() {
    local log="$work/view${#pids[@]}.log"
    : >"$log"
    "$bin" view "$@" --port 0 >"$log" 2>&1 &
    pids+=("$!")
    local pid=$!
    for _ in $(seq 1 600); do
        url="$(sed -n 's/^viewer: \(http:[^ ]*\).*/\1/p' "$log")"
        [ -n "$url" ] && return 0
        if ! kill -0 "$pid" 2>/dev/null; then
            echo "browser: skelfuse view $* ended:" >&2
            cat "$log" >&2
            exit 1
        fi
        sleep 0.1
    done
    echo "browser: skelfuse view $* printed no address in 60 s" >&2
    exit 1
}
serve "$work/kick"; replay="$url"
serve "$work/kick_no_kinect"; replay_no_kinect="$url"
serve "$work/long"; long="$url"
serve "$session" --live; live="$url"

node tools/browser/check.mjs --replay "$replay" --replay-no-kinect "$replay_no_kinect" --long "$long" --live "$live" \
    --report "$work/kick/report.html" \
    ${screenshots:+--screenshots "$screenshots"}
echo "browser: run.sh took ${SECONDS} s"
