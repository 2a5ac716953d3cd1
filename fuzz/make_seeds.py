#!/usr/bin/env python3
"""Writes the seed corpora (fuzz/corpus/<target>/) from small real files:
the test fixtures' excerpts and, for C3D, a real trial of ../shared cut to
three frames. Run from anywhere; the seeds are committed, so this is only
needed to remake them."""

import json
import struct
from pathlib import Path

FUZZ = Path(__file__).resolve().parent
ROOT = FUZZ.parent
FIX = ROOT / "tests" / "fixtures"
SHARED = ROOT.parent / "shared" / "data"
CORPUS = FUZZ / "corpus"


def seed(target, name, data):
    d = CORPUS / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data if isinstance(data, bytes) else data.encode())


def head(path, lines):
    return "".join(Path(path).read_text().splitlines(keepends=True)[:lines])


session = FIX / "session_small"
seed("manifest", "session_small.toml", (session / "session.toml").read_text())
for name in ["kick_cmu11_01", "walk_cmu131_01"]:
    p = SHARED / "sessions" / name / "session.toml"
    if p.is_file():
        seed("manifest", f"{name}.toml", p.read_text())
for f in sorted((session / "imu").iterdir()):
    seed("imu_csv", f.name, f.read_text())
seed("kinect_csv", "kinect.csv", (session / "kinect.csv").read_text())
seed("reference_csv", "reference.csv", (session / "reference.csv").read_text())

bvh = (FIX / "mocap" / "131_01_first20.bvh").read_text().splitlines(keepends=True)
motion = next(i for i, l in enumerate(bvh) if l.startswith("MOTION"))
frames = bvh[motion : motion + 3]
frames[1] = "Frames: 3\n"
seed("bvh", "131_01_first3.bvh", "".join(bvh[: motion] + frames + bvh[motion + 3 : motion + 6]))
seed("asf_amc", "11.asf", (FIX / "mocap" / "11.asf").read_text())
amc = (FIX / "mocap" / "11_01_first20.amc").read_text().splitlines(keepends=True)
third = next(i for i, l in enumerate(amc) if l.strip() == "3")
seed("asf_amc", "11_01_first2.amc", "".join(amc[:third]))

xsens = FIX / "devices" / "xsens" / "MT_012005D6_031-000_00B421AF_first1000.txt"
seed("xsens", "MT_00B421AF_first20.txt", head(xsens, 25))
ximu3 = FIX / "devices" / "ximu3" / "Right Lower Leg 64F61B2A (UDP)"
seed("ximu3_files", "Inertial_first20.csv", head(ximu3 / "Inertial.csv", 21))
seed("ximu3_files", "Quaternion_first20.csv", head(ximu3 / "Quaternion.csv", 21))

# The stream decoder: the ASCII messages of the logger's first rows, and the
# x-IMU3 manual's binary example (1 s, 1 g along z).
rows = [l.split(",") for l in head(ximu3 / "Inertial.csv", 11).splitlines()[1:]]
seed("ximu3_stream", "ascii.txt", "".join("I," + ",".join(r) + "\r\n" for r in rows))
seed(
    "ximu3_stream",
    "binary.bin",
    bytes([0xC9, 0x40, 0x42, 0x0F, 0, 0, 0, 0, 0]) + bytes(20) + bytes([0, 0, 0x80, 0x3F, 0x0A]),
)

# Azure Kinect: the fixture's camera frames as the offline processor writes
# them (mm, x right, y down), the spec's joints on the SDK's names.
SDK = ["PELVIS", "SPINE_NAVEL", "SPINE_CHEST", "NECK", "CLAVICLE_LEFT", "SHOULDER_LEFT",
       "ELBOW_LEFT", "WRIST_LEFT", "HAND_LEFT", "HANDTIP_LEFT", "THUMB_LEFT", "CLAVICLE_RIGHT",
       "SHOULDER_RIGHT", "ELBOW_RIGHT", "WRIST_RIGHT", "HAND_RIGHT", "HANDTIP_RIGHT",
       "THUMB_RIGHT", "HIP_LEFT", "KNEE_LEFT", "ANKLE_LEFT", "FOOT_LEFT", "HIP_RIGHT",
       "KNEE_RIGHT", "ANKLE_RIGHT", "FOOT_RIGHT", "HEAD", "NOSE", "EYE_LEFT", "EAR_LEFT",
       "EYE_RIGHT", "EAR_RIGHT"]
SPEC = {"head": "HEAD", "neck": "NECK", "torso": "SPINE_NAVEL", "r_shoulder": "SHOULDER_RIGHT",
        "r_elbow": "ELBOW_RIGHT", "r_hand": "WRIST_RIGHT", "l_shoulder": "SHOULDER_LEFT",
        "l_elbow": "ELBOW_LEFT", "l_hand": "WRIST_LEFT", "r_hip": "HIP_RIGHT",
        "r_knee": "KNEE_RIGHT", "r_foot": "ANKLE_RIGHT", "l_hip": "HIP_LEFT",
        "l_knee": "KNEE_LEFT", "l_foot": "ANKLE_LEFT"}
kinect = (session / "kinect.csv").read_text().splitlines()
header = kinect[0].split(",")
frames = []
for k, line in enumerate(kinect[1:4]):
    v = line.split(",")
    row = dict(zip(header, v))
    joints = [[0.0, 0.0, 2000.0] for _ in SDK]
    for spec, sdk in SPEC.items():
        try:
            x, y, z = (float(row[f"{spec}_{a}"]) for a in "xyz")
        except (KeyError, ValueError):
            continue
        joints[SDK.index(sdk)] = [-x * 1000, -y * 1000, z * 1000]
    joints[SDK.index("SPINE_CHEST")] = joints[SDK.index("SPINE_NAVEL")]
    frames.append({"timestamp_usec": round(float(v[0]) * 1e6), "frame_id": k, "num_bodies": 1,
                   "bodies": [{"body_id": 1, "joint_positions": joints}]})
seed("azure_json", "three_frames.json",
     json.dumps({"joint_names": SDK, "frames": frames}, separators=(",", ":")))

# The stream protocol: rows of the fixture's files as the bridge sends them.
imu = (session / "imu" / "RS.csv").read_text().splitlines()[1:4]
lines = [f"imu,RS,{r}" for r in imu] + [f"kinect,{r}" for r in kinect[1:3]] + ["mark,calibrate"]
seed("protocol", "stream.txt", "# a recorded stream\n" + "\n".join(lines) + "\n")

# C3D: a real static trial cut to its first three frames (header's last
# frame and the data both), every parameter kept.
c3d = SHARED / "c3d" / "Static_trial.c3d"
if c3d.is_file():
    b = bytearray(c3d.read_bytes())
    word = lambda i: struct.unpack_from("<H", b, 2 * (i - 1))[0]
    points, analog, first, start = word(2), word(3), word(4), word(9)
    scale = struct.unpack_from("<f", b, 12)[0]
    size = 4 if scale < 0 else 2
    frame = (points * 4 + analog) * size
    keep = 3
    struct.pack_into("<H", b, 8, first + keep - 1)
    end = (start - 1) * 512 + keep * frame
    end += -end % 512
    seed("c3d", "Static_trial_first3.c3d", bytes(b[:end]))
