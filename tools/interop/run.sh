#!/usr/bin/env bash
# Opens skelfuse's exports with the real readers (ezc3d, c3d,
# kineticstoolkit, OpenSim, bvhio, Blender): both shared sessions and a
# simulated 5-minute session (more than 65 535 frames at 256 Hz), through
# tools/interop/check.py (Blender through tools/interop/blender_check.py),
# then OpenSense IMU inverse kinematics on the walk (tools/opensense).
#
# The Python packages live in a venv cached outside the checkout
# (SKELFUSE_INTEROP_CACHE, default ~/.cache/skelfuse-interop); the first run
# installs them. Blender is Debian's package (3.4.1 on bookworm), installed
# with apt-get when `blender` is missing and this runs as root. A reader that
# cannot be installed is said so, and its checks are skipped. Needs
# ../shared (the shared sessions, the CMU clip and the Rajagopal model):
# without it, says so and exits 0. Honours CARGO_TARGET_DIR.
set -euo pipefail
cd "$(dirname "$0")/../.."

shared=../shared/data
if [ ! -d "$shared/sessions" ]; then
    echo "interop: ../shared not found: skipped" >&2
    exit 0
fi
cache="${SKELFUSE_INTEROP_CACHE:-$HOME/.cache/skelfuse-interop}"
venv="$cache/venv"
# The versions checked against; a new release is a deliberate bump here.
packages=(numpy ezc3d==1.7.2 c3d==0.6.0 bvhio==1.5.4)
opensim=opensim==4.6
ktk=kineticstoolkit==0.17.0
mkdir -p "$cache"
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import ezc3d, c3d, bvhio" 2>/dev/null; then
    echo "interop: installing ${packages[*]} $opensim $ktk into $venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q "${packages[@]}"
fi
if ! "$venv/bin/python" -c "import opensim" 2>/dev/null; then
    # OpenSim's wheels exist for some platforms only: without it the
    # OpenSim checks say they were skipped.
    "$venv/bin/pip" install -q "$opensim" || echo "interop: $opensim does not install here: the OpenSim checks will be skipped" >&2
fi

# By version, not by import: importing kineticstoolkit asks its website for
# warnings (check.py imports it without that).
if ! "$venv/bin/python" -c "import importlib.metadata as m, sys; sys.exit(m.version('kineticstoolkit') != '${ktk#*==}')" 2>/dev/null; then
    "$venv/bin/pip" install -q "$ktk" || echo "interop: $ktk does not install here: the kineticstoolkit checks will be skipped" >&2
fi
if ! command -v blender >/dev/null; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        echo "interop: installing Debian's blender"
        started=$SECONDS
        # The package lists of a new machine may be empty or old.
        if { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends blender; } > "$cache/apt.log" 2>&1; then
            echo "interop: blender $(dpkg-query -W -f '${Version}' blender) installed in $((SECONDS - started)) s"
        else
            echo "interop: blender does not install here (see $cache/apt.log): the Blender checks will be skipped" >&2
        fi
    else
        echo "interop: no blender, and apt-get needs root: the Blender checks will be skipped" >&2
    fi
fi

cargo build --release --quiet
bin="${CARGO_TARGET_DIR:-target}/release/skelfuse"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
exports=(--c3d --bvh --opensim)
"$bin" fuse "$shared/sessions/walk_cmu131_01" --out "$work/walk" --events "${exports[@]}" --c3d-imu
"$bin" fuse "$shared/sessions/kick_cmu11_01" --out "$work/kick" --events --kick "${exports[@]}"
"$bin" simulate --motion "$shared/mocap/cmu/131_01.bvh" --out "$work/sim5" --duration 300 --seed 0 >/dev/null
"$bin" fuse "$work/sim5" --out "$work/sim5_out" "${exports[@]}"
# OpenSim's model-loading chatter goes to stderr; the checks print on stdout.
"$venv/bin/python" tools/interop/check.py --model "$shared/opensim/Rajagopal2015_opensense.osim" \
    "$work/walk" "$work/kick" "$work/sim5_out" 2> "$work/readers.log" || {
    status=$?
    grep -v -e '^\[info\]' -e "^\[warning\] Couldn't find file" "$work/readers.log" >&2 || true
    exit $status
}
# OpenSense IMU inverse kinematics (OpenSim's IMUPlacer and
# IMUInverseKinematicsTool) on the walk's orientations, against its MOT.
if "$venv/bin/python" -c "import opensim" 2>/dev/null; then
    echo "OpenSense IK on $work/walk"
    "$venv/bin/python" tools/opensense/run_opensense.py "$work/walk" \
        --model "$shared/opensim/Rajagopal2015_opensense.osim" --seconds 4 --check 2> "$work/opensense.log" || {
        status=$?
        grep -v -e '^\[info\]' -e "^\[warning\] Couldn't find file" "$work/opensense.log" >&2 || true
        exit $status
    }
else
    echo "interop: no opensim module: the OpenSense IK check is skipped" >&2
fi
