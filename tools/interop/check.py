#!/usr/bin/env python3
"""Opens skelfuse's exports with the readers the gait and animation tools use
and checks them against skelfuse's own CSV outputs.

Usage: check.py [--model RAJAGOPAL.osim] OUT_DIR [OUT_DIR ...]

Each OUT_DIR is a `skelfuse fuse ... --c3d --bvh --opensim` output folder
(with report.json, so a session with a reference; its session folder, as
report.json names it, is read for the sensors' segments). Readers:

- ezc3d and the `c3d` package: fused.c3d (frame count, rate, labels, units,
  the SKELFUSE frame parameters, every point and angle against skeleton.csv
  and angles.csv, the analog channels when present);
- kineticstoolkit (`ktk.read_c3d`, through ezc3d): fused.c3d (labels,
  units, frame count, the time vector against skeleton.csv's times, every
  point and angle as above, the events against events.csv, the analogs);
- OpenSim (the PyPI `opensim` package): fused.trc through TRCFileAdapter,
  fused_angles.mot through Storage (what the GUI's Load Motion and the
  AnalyzeTool use), fused_orientations.sto through TimeSeriesTableQuaternion
  (what OpenSense reads), and with --model the MOT's signs on the model;
- bvhio: fused.bvh (frame count, frame time, joints, positions);
- Blender (`blender` on PATH; its own BVH importer, run through
  blender_check.py, one Blender run per file): fused.bvh (frame range,
  scene rate, armature, world-space joint positions, its z-up world against
  the C3D's lab frame).

The lab frame: the feet at the stand within 2 cm of the floor in the C3D
(z) and the TRC (y). Prints what each reader said; exits 1 on a failure.
A reader that does not import (OpenSim, kineticstoolkit) or is not
installed (Blender) is said skipped.
"""

import argparse
import csv
import json
import math
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

FAILURES = []
JOINTS = [
    "head", "neck", "torso",
    "right_shoulder", "right_elbow", "right_hand",
    "left_shoulder", "left_elbow", "left_hand",
    "right_hip", "right_knee", "right_foot",
    "left_hip", "left_knee", "left_foot",
]
ANGLE_POINTS = {
    "RKneeAngles": ["right_knee_flexion_deg", "right_knee_gs_abduction_deg", "right_knee_gs_rotation_deg"],
    "LKneeAngles": ["left_knee_flexion_deg", "left_knee_gs_abduction_deg", "left_knee_gs_rotation_deg"],
    "RElbowAngles": ["right_elbow_flexion_deg", "right_elbow_isb_abduction_deg", "right_elbow_isb_rotation_deg"],
    "LElbowAngles": ["left_elbow_flexion_deg", "left_elbow_isb_abduction_deg", "left_elbow_isb_rotation_deg"],
}
# OpenSim coordinate -> angles.csv column (Rajagopal 2015: flexion positive).
COORDINATES = {
    "knee_angle_r": "right_knee_flexion_deg",
    "knee_angle_l": "left_knee_flexion_deg",
    "elbow_flex_r": "right_elbow_flexion_deg",
    "elbow_flex_l": "left_elbow_flexion_deg",
}
# skelfuse's skeleton (JOINT_TREE): joint -> parent. Its leaves are the
# BVH's End Sites, which Blender makes its parent bone's tail.
PARENT = {
    "neck": "torso", "head": "neck",
    "right_shoulder": "neck", "right_elbow": "right_shoulder", "right_hand": "right_elbow",
    "left_shoulder": "neck", "left_elbow": "left_shoulder", "left_hand": "left_elbow",
    "right_hip": "torso", "right_knee": "right_hip", "right_foot": "right_knee",
    "left_hip": "torso", "left_knee": "left_hip", "left_foot": "left_knee",
}
LEAVES = [j for j in JOINTS if j not in PARENT.values()]
# Blender's BVH import with its default axes (Forward -Z, Up Y): the file's
# (x, y, z) is Blender's (x, -z, y), y up turned into z up.
BLENDER_AXES = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
# The C3D event labels of events.csv's kinds (Nexus's); other kinds keep
# their name, and a C3D EVENT group holds events.csv's first 255.
C3D_EVENT_LABELS = {"initial_contact": "Foot Strike", "toe_off": "Foot Off"}
C3D_MAX_EVENTS = 255
# EVENT:TIMES are float32: half an ulp is 3.1e-5 s below 512 s.
EVENT_TIME_TOLERANCE_S = 5e-5
FLOOR_TOLERANCE_MM = 20.0
MIDPOINT_TOLERANCE_MM = 1.0


def check(ok, what):
    print(("  ok   " if ok else "  FAIL ") + what)
    if not ok:
        FAILURES.append(what)


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    data = np.array([[float(v) if v != "" else np.nan for v in r] for r in rows[1:]])
    return header, data


def parse_frame(text):
    """R (camera -> file) and o (m) from skelfuse's frame description."""
    m = re.search(r"R rows \[([^\]]+)\] \[([^\]]+)\] \[([^\]]+)\], o \[([^\]]+)\] m", text)
    if not m:
        raise ValueError(f"no frame description in {text!r}")
    rows = [[float(v) for v in m.group(i).split()] for i in (1, 2, 3)]
    return np.array(rows), np.array([float(v) for v in m.group(4).split()])


def filled_runs(path):
    runs = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            runs.setdefault(r["name"], []).append((int(r["first"]), int(r["last"])))
    return runs


class Outputs:
    """skelfuse's own CSV outputs of one run: the values to compare with."""

    def __init__(self, out):
        self.out = out
        header, data = read_csv(out / "skeleton.csv")
        self.time = data[:, 0]
        self.joints = data[:, 1:].reshape(len(data), 15, 3)  # m, camera frame
        assert [h[:-2] for h in header[1::3]] == JOINTS, header
        ah, ad = read_csv(out / "angles.csv")
        self.angles = {name: ad[:, i] for i, name in enumerate(ah)}
        qh, qd = read_csv(out / "orientations.csv")
        self.quats = {qh[i][: -len("_qw")]: qd[:, i : i + 4] for i in range(1, len(qh), 4)}
        self.report = json.loads((out / "report.json").read_text())
        self.rate = 1.0 / np.median(np.diff(self.time))
        exports = next(n for n in self.report["notes"] if n["heading"] == "Exports")
        stand = re.search(r"stand ([0-9.]+)\.\.([0-9.]+) s", exports["lines"][0])
        self.stand = (float(stand.group(1)), float(stand.group(2))) if stand else None
        self.lab = stand is not None
        self.stand_rows = (
            (self.time >= self.stand[0]) & (self.time <= self.stand[1]) if self.stand else None
        )
        # The BVH frames that are skeleton.csv's pose: every joint known and
        # nothing carried over from the frame before (fused_bvh_filled.csv).
        self.bvh_exact = ~np.isnan(self.joints).any(axis=(1, 2))
        for runs in filled_runs(out / "fused_bvh_filled.csv").values():
            for a, b in runs:
                self.bvh_exact[a : b + 1] = False

    def in_frame(self, R, o, scale):
        return np.einsum("ij,fkj->fki", R, self.joints - o) * scale


def compare(what, got, expected, tol):
    """Equal where both are known, unknown (NaN) where expected is."""
    known = ~np.isnan(expected)
    same_gaps = np.array_equal(np.isnan(got), ~known)
    worst = float(np.nanmax(np.abs(got[known] - expected[known]))) if known.any() else 0.0
    check(same_gaps and worst <= tol, f"{what}: worst {worst:.2e} (tolerance {tol:.0e}), gaps {'same' if same_gaps else 'DIFFER'} ({int((~known).sum())} values unknown)")


def check_report(o):
    r = o.report
    check(r.get("schema_version") == 2, f"report.json schema_version {r.get('schema_version')}")
    check(bool(r.get("skelfuse_version")) and bool(r.get("input")), f"report.json skelfuse {r.get('skelfuse_version')}, input {r.get('input')}")
    v = r["velocities"][0]["scores"][0] if r.get("velocities") else {}
    check("rmse_dps" in v and "rmse_deg" not in v, "report.json velocity scores named *_dps")


def feet_at_floor(what, feet_up_mm):
    """The floor is the feet's midpoint at the stand: that at 0 (within
    MIDPOINT_TOLERANCE_MM), and each foot's mean height within
    FLOOR_TOLERANCE_MM of it (the fused legs' lengths decide how far apart
    the two feet stand)."""
    right, left = np.nanmean(feet_up_mm, axis=0)
    mid = 0.5 * (right + left)
    check(abs(mid) <= MIDPOINT_TOLERANCE_MM and max(abs(right), abs(left)) <= FLOOR_TOLERANCE_MM,
          f"{what}: the feet at the stand {mid:+.2f} mm from the floor, right {right:+.1f} mm, left {left:+.1f} mm (each within {FLOOR_TOLERANCE_MM:.0f} mm)")


def c3d_frame(skelfuse):
    """FRAME, R (camera -> file) and the origin (m) from the SKELFUSE group's
    values (parameter name -> value) as ezc3d reads them."""
    # ezc3d gives a 3x3 parameter first-index-first: ROTATION[j][i] = R[i][j].
    R = np.asarray(skelfuse["ROTATION"]).T
    return skelfuse["FRAME"][0], R, np.asarray(skelfuse["ORIGIN"]) / 1000.0


def check_c3d_labels(who, labels):
    check(labels == JOINTS + list(ANGLE_POINTS), f"{who}: point labels {len(labels)} ({labels[0]} .. {labels[-1]})")


def check_c3d_points(who, o, R, origin, joints, angle_points):
    """joints (frames, 15, 3) in mm and angle_points (label -> (frames, 3))
    in degrees, as a reader gave them, against skeleton.csv in the file's
    frame and angles.csv; the feet on the floor in the lab frame."""
    expected = o.in_frame(R, origin, 1000.0)
    # skeleton.csv's 1 µm rounding, float32 millimetres and the float32 R.
    compare(f"{who}: joints vs skeleton.csv (mm)", joints, expected, 5e-3)
    for label, columns in ANGLE_POINTS.items():
        want = np.stack([o.angles[c] for c in columns], axis=1)
        want[np.isnan(want).any(axis=1)] = np.nan
        compare(f"{who}: {label} vs angles.csv (deg)", angle_points[label], want, 1e-4)
    if o.lab:
        feet = joints[o.stand_rows][:, [JOINTS.index("right_foot"), JOINTS.index("left_foot")], 2]
        feet_at_floor(f"{who}: C3D z", feet)


def check_ezc3d(o):
    import ezc3d

    c = ezc3d.c3d(str(o.out / "fused.c3d"))
    p = c["parameters"]
    pts = c["data"]["points"]
    n = len(o.time)
    check(pts.shape[2] == n, f"ezc3d: {pts.shape[2]} frames (skeleton.csv {n})")
    rate = p["POINT"]["RATE"]["value"][0]
    check(abs(rate - o.rate) < 1e-3, f"ezc3d: POINT:RATE {rate} Hz")
    check_c3d_labels("ezc3d", p["POINT"]["LABELS"]["value"])
    check(p["POINT"]["UNITS"]["value"] == ["mm"], f"ezc3d: POINT:UNITS {p['POINT']['UNITS']['value']}")
    frame, R, origin = c3d_frame({k: v["value"] for k, v in p["SKELFUSE"].items() if k != "__METADATA__"})
    check(frame == ("lab" if o.lab else "camera") and abs(np.linalg.det(R) - 1) < 1e-5, f"ezc3d: SKELFUSE:FRAME {frame}, det R {np.linalg.det(R):.6f}")
    joints = np.transpose(pts[:3, :15, :], (2, 1, 0))
    angle_points = {label: pts[:3, 15 + k, :].T for k, label in enumerate(ANGLE_POINTS)}
    check_c3d_points("ezc3d", o, R, origin, joints, angle_points)
    used = p["ANALOG"]["USED"]["value"][0]
    arate = p["ANALOG"]["RATE"]["value"][0]
    if used == 0:
        check(arate == 0, f"ezc3d: no analog channels, ANALOG:RATE {arate}")
    else:
        alabels = p["ANALOG"]["LABELS"]["value"]
        units = p["ANALOG"]["UNITS"]["value"]
        analogs = c["data"]["analogs"]
        check(abs(arate - rate) < 1e-3 and analogs.shape[2] == n, f"ezc3d: {used} analog channels at {arate} Hz, {analogs.shape[2]} samples")
        check(alabels[0].endswith("_ACC_X") and units[0] == "m/s^2" and units[3] == "rad/s", f"ezc3d: analog labels {alabels[:4]}..., units {units[:4]}...")
        # A sensor at rest feels ~9.81 m/s² along some axis.
        acc = analogs[0, :3, :]
        g = np.nanmedian(np.linalg.norm(acc, axis=0))
        check(8.5 < g < 11.0, f"ezc3d: {alabels[0][:-6]} specific force median |a| {g:.2f} m/s²")
    return R, origin, used


def check_c3d_package(o, expected):
    import warnings

    import c3d

    with open(o.out / "fused.c3d", "rb") as f, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = c3d.Reader(f)
        n = len(o.time)
        check(r.frame_count == n, f"c3d: frame_count {r.frame_count} (first {r.first_frame}, last {r.last_frame})")
        check(abs(r.point_rate - o.rate) < 1e-3, f"c3d: point_rate {r.point_rate}")
        check_c3d_labels("c3d", [l.strip() for l in r.point_labels])
        got = np.full((n, 15, 3), np.nan)
        frames = 0
        for k, (_, points, _) in enumerate(r.read_frames(copy=False)):
            if k < n:
                valid = points[:15, 3] >= 0
                got[k, valid] = points[:15, :3][valid]
            frames += 1
        check(frames == n, f"c3d: read {frames} frames")
        compare("c3d: joints vs skeleton.csv (mm; residual -1 as a gap)", got, expected, 5e-3)


def c3d_events(o):
    """The events fused.c3d holds, as (seconds from its first frame,
    "Context:Label"), from events.csv and the session's sensor segments."""
    path = o.out / "events.csv"
    if not path.exists():
        return []
    import tomllib

    session = tomllib.loads((Path(o.report["input"]) / "session.toml").read_text())
    side = {name: s["segment"].split("_")[0] for name, s in session["imu"]["sensors"].items()}
    events = []
    with open(path, newline="") as f:
        for r in list(csv.DictReader(f))[:C3D_MAX_EVENTS]:
            label = C3D_EVENT_LABELS.get(r["kind"])
            context = side[r["sensor"]].capitalize() if label and side[r["sensor"]] in ("left", "right") else "General"
            events.append((float(r["time_s"]) - o.time[0], f"{context}:{label or r['kind']}"))
    return events


def check_kineticstoolkit(o, analog_channels):
    # Its import asks the project's website whether this version has a
    # warning; no such host is reachable from CI, and the question would
    # wait on the network. Without requests_cache the import skips it.
    sys.modules.setdefault("requests_cache", None)
    try:
        import kineticstoolkit as ktk
    except ImportError as e:
        print(f"  skip kineticstoolkit: the package does not import ({e})")
        return
    # convert_point_unit=False, as ktk's documentation advises for a file
    # with angle points (True would scale the degrees by 0.001 too).
    d = ktk.read_c3d(str(o.out / "fused.c3d"), convert_point_unit=False, include_event_context=True)
    who = "kineticstoolkit"
    points = d["Points"]
    n = len(o.time)
    labels = list(points.data)
    check_c3d_labels(who, labels)
    units = sorted({points.info[l]["Unit"] for l in labels})
    check(len(points.time) == n and units == ["mm"], f"{who}: {len(points.time)} frames (skeleton.csv {n}), units {units}")
    # C3D's clock: frame 1 at 0 s, so skeleton.csv's times less the first.
    rate = 1.0 / np.median(np.diff(points.time))
    worst = float(np.abs(points.time - (o.time - o.time[0])).max()) if len(points.time) == n else math.inf
    check(abs(rate - o.rate) < 1e-3 and worst < 1e-6, f"{who}: time {points.time[0]:.6f}..{points.time[-1]:.6f} s, {rate:.6f} Hz; vs skeleton.csv's times less {o.time[0]:.6f} s, worst {worst:.1e} s")
    frame, R, origin = c3d_frame(d["C3DParameters"]["SKELFUSE"])
    check(frame == ("lab" if o.lab else "camera"), f"{who}: C3DParameters SKELFUSE:FRAME {frame}")
    joints = np.stack([points.data[j][:, :3] for j in JOINTS], axis=1)
    angle_points = {label: points.data[label][:, :3] for label in ANGLE_POINTS}
    check_c3d_points(who, o, R, origin, joints, angle_points)

    # In the file's order, which is events.csv's (by time).
    want = c3d_events(o)
    got = [(float(e.time), e.name) for e in points.events]
    names_equal = [w[1] for w in want] == [g[1] for g in got]
    worst = max((abs(w[0] - g[0]) for w, g in zip(want, got)), default=0.0)
    kinds = sorted({g[1] for g in got})
    check(len(got) == len(want) and names_equal and worst <= EVENT_TIME_TOLERANCE_S,
          f"{who}: {len(got)} events (events.csv: {len(want)}), names {'same' if names_equal else 'DIFFER'} ({', '.join(kinds) or 'none'}), times worst {worst:.1e} s (tolerance {EVENT_TIME_TOLERANCE_S:.0e})")
    analogs = d.get("Analogs")
    if analog_channels == 0:
        check(analogs is None, f"{who}: no Analogs (ANALOG:USED 0)")
    else:
        same_time = analogs is not None and np.array_equal(analogs.time, points.time)
        count = len(analogs.data) if analogs is not None else 0
        check(count == analog_channels and same_time, f"{who}: Analogs {count} channels (ANALOG:USED {analog_channels}), time vector {'equal to' if same_time else 'NOT'} the points'")


def check_opensim(o, model):
    try:
        import opensim as osim
    except ImportError as e:
        print(f"  skip OpenSim: the opensim package does not import ({e})")
        return
    # The model's missing geometry files are no concern here.
    osim.Logger.setLevelString("error")
    n = len(o.time)
    # TRC through TRCFileAdapter, as OpenSim's IK and scaling read it.
    t = osim.TimeSeriesTableVec3(str(o.out / "fused.trc"))
    header = t.getTableMetaDataAsString("header")
    R, origin = parse_frame(header)
    check(t.getNumRows() == n and t.getNumColumns() == 15, f"OpenSim TRCFileAdapter: {t.getNumRows()} rows, {t.getNumColumns()} markers")
    meta = {k: t.getTableMetaDataAsString(k) for k in ("Units", "DataRate")}
    check(meta["Units"] == "mm" and abs(float(meta["DataRate"]) - o.rate) < 1e-3, f"OpenSim TRC: Units {meta['Units']}, DataRate {meta['DataRate']}")
    check(list(t.getColumnLabels()) == JOINTS, "OpenSim TRC: marker names = skeleton.csv's joints")
    got = to_numpy(t.flatten(), (n, 15, 3))
    compare("OpenSim TRC: markers vs skeleton.csv (mm)", got, o.in_frame(R, origin, 1000.0), 3e-3)
    if o.lab:
        feet = got[o.stand_rows][:, [JOINTS.index("right_foot"), JOINTS.index("left_foot")], 1]
        feet_at_floor("OpenSim TRC y", feet)

    # MOT through Storage.
    s = osim.Storage(str(o.out / "fused_angles.mot"))
    labels = [s.getColumnLabels().get(i) for i in range(s.getColumnLabels().getSize())]
    times = osim.ArrayDouble()
    s.getTimeColumn(times)
    mot_t = np.array([times.get(i) for i in range(times.getSize())])
    filled = filled_runs(o.out / "fused_angles_filled.csv")
    first = int(np.argmin(np.abs(o.time - mot_t[0])))
    expected_rows = len(mot_t)
    check(labels == ["time"] + list(COORDINATES), f"OpenSim Storage: columns {labels[1:]}")
    all_known = ~np.isnan(np.stack([o.angles[c] for c in COORDINATES.values()])).any(axis=0)
    known_rows = np.flatnonzero(all_known)
    want_rows = known_rows[-1] - known_rows[0] + 1
    check(s.getSize() == want_rows == expected_rows, f"OpenSim Storage: read {s.getSize()} rows of the MOT's {expected_rows} (angles.csv: {n} rows, {want_rows} from the first to the last with every coordinate known)")
    for name, column in COORDINATES.items():
        col = osim.ArrayDouble()
        s.getDataColumn(name, col)
        got = np.array([col.get(i) for i in range(col.getSize())])
        want = o.angles[column][first : first + len(got)].copy()
        for a, b in filled.get(name, []):
            want[a : b + 1] = np.nan
            got[a : b + 1] = np.nan
        compare(f"OpenSim Storage: {name} vs {column} (deg)", got, want, 2e-6)
    if model:
        check_signs(osim, model, o, s)

    # STO through TimeSeriesTableQuaternion, as OpenSense reads it.
    q = osim.TimeSeriesTableQuaternion(str(o.out / "fused_orientations.sto"))
    names = list(q.getColumnLabels())
    check(q.getNumRows() == n, f"OpenSim TimeSeriesTableQuaternion: {q.getNumRows()} rows, columns {names}")
    check("torso_imu" in names and "pelvis_imu" not in names, "OpenSim STO: no pelvis_imu: OpenSense's IMU placer needs base_imu_label=torso_imu")
    flat = to_numpy(q.flatten(), (n, len(names), 4))
    R_sto, _ = parse_frame(q.getTableMetaDataAsString("skelfuse_frame"))
    qr = matrix_quaternion(R_sto)
    sensor_of = {"torso_imu": "T", "humerus_r_imu": "RA", "humerus_l_imu": "LA", "radius_r_imu": "RF", "radius_l_imu": "LF", "femur_r_imu": "RT", "femur_l_imu": "LT", "tibia_r_imu": "RS", "tibia_l_imu": "LS"}
    worst = 0.0
    for k, name in enumerate(names):
        cam = o.quats[sensor_of[name]]
        want = quat_mul(qr, cam)
        got = flat[:, k, :]
        known = ~np.isnan(want).any(axis=1)
        d = np.minimum(np.abs(got[known] - want[known]).max(axis=1), np.abs(got[known] + want[known]).max(axis=1))
        worst = max(worst, float(d.max()))
    check(worst < 1e-6, f"OpenSim STO: orientations vs orientations.csv turned into the file's frame, worst {worst:.1e}")


def to_numpy(table, shape):
    # Each SWIG object held by a name: a temporary's matrix is freed under
    # numpy otherwise (a segfault in SimTKcommon).
    matrix = table.getMatrix()
    return np.array(matrix.to_numpy()).reshape(shape)


def check_signs(osim, model_path, o, storage):
    """A knee and an elbow as the MOT has them, set on the Rajagopal model:
    the bones' angle must move by the MOT's value, the shank behind the
    thigh (flexion), the forearm in front of the upper arm."""
    model = osim.Model(str(model_path))
    # The OpenSense model locks its elbows; they must turn here.
    for name in ("elbow_flex_r", "knee_angle_r"):
        model.getCoordinateSet().get(name).set_locked(False)
    state = model.initSystem()
    bodies = model.getBodySet()

    def axis(body):
        # Each body's long axis is its y; ground frame.
        R = bodies.get(body).getTransformInGround(state).R()
        return np.array([R.get(i, 1) for i in range(3)]), np.array([[R.get(i, j) for j in range(3)] for i in range(3)])

    for coord, prox, dist, column, forward in [
        ("knee_angle_r", "femur_r", "tibia_r", "right_knee_flexion_deg", -1),
        ("elbow_flex_r", "humerus_r", "ulna_r", "right_elbow_flexion_deg", +1),
    ]:
        col = osim.ArrayDouble()
        storage.getDataColumn(coord, col)
        values = np.array([col.get(i) for i in range(col.getSize())])
        target = 60.0 if coord.startswith("knee") else 90.0
        k = int(np.argmin(np.abs(values - target)))
        value = values[k]
        c = model.getCoordinateSet().get(coord)
        c.setValue(state, 0.0)
        model.realizePosition(state)
        a0, _ = axis(dist)
        c.setValue(state, math.radians(value))
        model.realizePosition(state)
        a1, _ = axis(dist)
        _, Rp = axis(prox)
        turned = math.degrees(math.acos(np.clip(a0 @ a1, -1, 1)))
        # In the proximal body's frame: x anterior, y up.
        toward = (Rp.T @ (-a1))[0]
        check(abs(turned - value) < 3.0 and np.sign(toward) == forward,
              f"OpenSim model: {coord} = {value:.1f}° (MOT) turns the {dist} {turned:.1f}° {'behind' if toward < 0 else 'in front of'} the {prox}")


def matrix_quaternion(R):
    w = math.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)])


def quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b.T
    return np.stack([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ], axis=1)


def check_bvh(o, R, origin, every):
    import bvhio

    bvh = bvhio.readAsBvh(str(o.out / "fused.bvh"))
    n = len(o.time)
    check(bvh.FrameCount == n and abs(bvh.FrameTime - 1 / o.rate) < 1e-9, f"bvhio: {bvh.FrameCount} frames, frame time {bvh.FrameTime}")

    def walk(j):
        yield j
        for c in j.Children:
            yield from walk(c)

    # The hierarchy of every `every`-th frame: bvhio builds every frame's
    # keys in Python, minutes for a long file.
    for j in walk(bvh.Root):
        j.Keyframes = j.Keyframes[::every]
    root = bvhio.convertBvhToHierarchy(bvh.Root)
    names = [j.Name for j, _, _ in root.layout()]
    check(set(names) <= set(JOINTS) and names[0] == "torso", f"bvhio: joints {names}")
    expected = o.in_frame(R, origin, 100.0)
    worst = 0.0
    compared = 0
    for i, f in enumerate(range(0, n, every)):
        if not o.bvh_exact[f]:
            continue
        root.loadPose(i)
        for j, _, _ in root.layout():
            p = np.array(j.PositionWorld)
            worst = max(worst, float(np.abs(p - expected[f, JOINTS.index(j.Name)]).max()))
        compared += 1
    check(compared > 0 and worst < 0.01, f"bvhio: joint positions of {compared} frames vs skeleton.csv, worst {worst * 10:.4f} mm")


def check_blender(o, R, origin, every, c3d_R, c3d_origin):
    """fused.bvh through Blender's own importer (blender_check.py, one
    Blender run): the frame range, the scene rate, the armature, and the
    world-space joints against skeleton.csv turned into the BVH frame (R,
    origin) and through the importer's axes."""
    blender = shutil.which("blender")
    if not blender:
        print("  skip Blender: no blender on PATH")
        return
    start = time.time()
    with tempfile.TemporaryDirectory() as tmp:
        result = Path(tmp) / "blender.json"
        run = subprocess.run(
            [blender, "--background", "--factory-startup", "--python-exit-code", "1",
             "--python", str(Path(__file__).with_name("blender_check.py")), "--",
             str(o.out / "fused.bvh"), str(result), str(every)],
            capture_output=True, text=True, timeout=1200,
        )
        if run.returncode != 0 or not result.exists():
            tail = " | ".join((run.stdout + run.stderr).strip().splitlines()[-4:])
            check(False, f"Blender: exit {run.returncode}: {tail}")
            return
        b = json.loads(result.read_text())
    seconds = time.time() - start
    who = f"Blender {b['blender']}"
    if b["stock_import_error"]:
        print(f"  note {who} (Python {b['python']}): its BVH importer fails as shipped ({b['stock_import_error']}); imported with 'rU' read as 'r', as Python 3.10 reads it")
    n = len(o.time)
    first, last = b["action_frames"]
    keys = b["keyframes_per_curve"]
    check(last - first + 1 == n and keys == [n, n],
          f"{who}: action frames {first}..{last}, {keys[0]}..{keys[1]} keys on each of {b['curves']} curves (skeleton.csv {n} frames); scene frames {b['scene_frames'][0]}..{b['scene_frames'][1]}")
    fps = b["fps"] / b["fps_base"]
    check(abs(fps - o.rate) < 1e-3, f"{who}: scene {b['fps']} fps / fps_base {b['fps_base']} = {fps:.6f} Hz (skeleton.csv {o.rate:.6f} Hz)")
    bones = [j for j in JOINTS if j not in LEAVES]
    want = {j: PARENT.get(j) for j in bones}
    check(b["bones"] == want, f"{who}: {len(b['bones'])} bones {'parented as' if b['bones'] == want else 'NOT as'} skelfuse's joints ({', '.join(b['bones'])})")
    if b["bones"] != want:
        return
    expected = o.in_frame(BLENDER_AXES @ R, origin, 1.0)
    tails = {PARENT[leaf]: leaf for leaf in LEAVES}
    # Blender keeps each bone's pose as 32-bit Euler angles in the bone's
    # own basis: at a frame where one of them sits within GIMBAL_DEG of
    # its middle angle's ±90° (a forearm swinging through it), a float's
    # rounding moves a tail by up to about a millimetre (measured: 1.05 mm
    # at 0.24° from it, every other frame within 0.5 mm). Such frames are
    # held to the looser bound, counted and named.
    GIMBAL_DEG = 1.0
    worst = {False: 0.0, True: 0.0}
    compared = 0
    near = []
    for k, at in b["samples"].items():
        f = int(k)
        if not o.bvh_exact[f]:
            continue
        at_gimbal = any(margin < GIMBAL_DEG for (_, _, margin) in at.values())
        if at_gimbal:
            near.append(f)
        for bone, (head, tail, _) in at.items():
            e = float(np.abs(np.array(head) - expected[f, JOINTS.index(bone)]).max())
            if bone in tails:
                e = max(e, float(np.abs(np.array(tail) - expected[f, JOINTS.index(tails[bone])]).max()))
            worst[at_gimbal] = max(worst[at_gimbal], e)
        compared += 1
    check(compared > 0 and worst[False] < 1e-3 and worst[True] < 5e-3,
          f"{who}: world-space heads of {len(bones)} bones and tails of {len(tails)} (the End Sites: {', '.join(LEAVES)}) at {compared} frames vs skeleton.csv, worst {worst[False] * 1000:.4f} mm (tolerance 1 mm); at the {len(near)} frames where Blender's own pose Euler of a bone is within {GIMBAL_DEG:.0f}° of gimbal lock {worst[True] * 1000:.4f} mm (tolerance 5 mm{': frames ' + ', '.join(map(str, near[:5])) if near else ''}) (import {b['seconds']['import']:.1f} s, Blender run {seconds:.1f} s)")
    if o.lab:
        dR = float(np.abs(BLENDER_AXES @ R - c3d_R).max())
        do = float(np.abs(origin - c3d_origin).max()) * 1000
        check(dR < 1e-5 and do < 1e-3, f"{who}: its z-up world is the C3D's lab frame: R differs by {dR:.1e}, origin by {do:.1e} mm")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", type=Path, help="Rajagopal2015_opensense.osim, for the MOT's signs")
    ap.add_argument("--bvh-every", type=int, default=50, help="compare every N-th BVH frame (bvhio and Blender)")
    ap.add_argument("outs", nargs="+", type=Path)
    args = ap.parse_args()
    for out in args.outs:
        start = time.time()
        print(f"{out}:")
        o = Outputs(out)
        check_report(o)
        R, origin, analog_channels = check_ezc3d(o)
        check_c3d_package(o, o.in_frame(R, origin, 1000.0))
        check_kineticstoolkit(o, analog_channels)
        check_opensim(o, args.model)
        lines = next(n for n in o.report["notes"] if n["heading"] == "Exports")["lines"]
        y_up = next(l for l in lines if l.startswith("fused.bvh and the OpenSim files"))
        bvh_R, bvh_o = parse_frame(y_up)
        check_bvh(o, bvh_R, bvh_o, args.bvh_every)
        check_blender(o, bvh_R, bvh_o, args.bvh_every, R, origin)
        print(f"  ({time.time() - start:.1f} s)")
    if FAILURES:
        print(f"{len(FAILURES)} check(s) failed:")
        for f in FAILURES:
            print(f"  {f}")
        return 1
    print("every check passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
