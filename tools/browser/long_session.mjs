// Writes a 60-minute fuse output (skeleton.csv, angles.csv at 50 Hz) into
// OUT: a subject stepping on the spot, for the viewer's check that an hour
// still loads.
//
//   node long_session.mjs OUT [MINUTES]
import { createWriteStream, mkdirSync } from "node:fs";
import { join } from "node:path";
import { once } from "node:events";

const [out, minutes = "60"] = process.argv.slice(2);
if (!out) {
  console.error("usage: node long_session.mjs OUT [MINUTES]");
  process.exit(2);
}
mkdirSync(out, { recursive: true });
// Joints in kinect.csv order, standing 2.5 m from the camera.
const joints = {
  head: [0, 0.75, 2.5], neck: [0, 0.6, 2.5], torso: [0, 0.35, 2.5],
  right_shoulder: [0.17, 0.6, 2.5], right_elbow: [0.2, 0.3, 2.5], right_hand: [0.22, 0.05, 2.45],
  left_shoulder: [-0.17, 0.6, 2.5], left_elbow: [-0.2, 0.3, 2.5], left_hand: [-0.22, 0.05, 2.45],
  right_hip: [0.09, 0.05, 2.5], right_knee: [0.1, -0.38, 2.5], right_foot: [0.1, -0.8, 2.5],
  left_hip: [-0.09, 0.05, 2.5], left_knee: [-0.1, -0.38, 2.5], left_foot: [-0.1, -0.8, 2.5],
};
const flexions = ["right_knee", "left_knee", "right_elbow", "left_elbow"].map((j) => `${j}_flexion_deg`);
const skeleton = createWriteStream(join(out, "skeleton.csv"));
const angles = createWriteStream(join(out, "angles.csv"));
skeleton.write(["time_s", ...Object.keys(joints).flatMap((j) => ["x", "y", "z"].map((a) => `${j}_${a}`))].join(",") + "\n");
angles.write(["time_s", ...flexions, ...flexions.map((c) => c.replace("_deg", "_velocity_dps"))].join(",") + "\n");
const frames = Math.round(Number(minutes) * 60 * 50);
let rowsS = [], rowsA = [];
for (let k = 0; k < frames; k++) {
  const t = k / 50, phase = Math.PI * t, s = Math.sin(phase), c = Math.cos(phase);
  const row = [t];
  for (const [name, [x, y, z]] of Object.entries(joints)) {
    const step = /knee|foot/.test(name) ? 0.1 * s * (name.startsWith("right") ? 1 : -1) : 0;
    row.push(x.toFixed(6), y.toFixed(6), (z + step).toFixed(6));
  }
  rowsS.push(row.join(","));
  const a = [30 + 30 * s, 30 - 30 * s, 20 + 10 * s, 20 - 10 * s];
  const v = [30 * Math.PI * c, -30 * Math.PI * c, 10 * Math.PI * c, -10 * Math.PI * c];
  rowsA.push([t, ...a.map((x) => x.toFixed(4)), ...v.map((x) => x.toFixed(4))].join(","));
  if (rowsS.length === 5000 || k === frames - 1) {
    if (!skeleton.write(rowsS.join("\n") + "\n")) await once(skeleton, "drain");
    if (!angles.write(rowsA.join("\n") + "\n")) await once(angles, "drain");
    rowsS = []; rowsA = [];
  }
}
skeleton.end(); angles.end();
await Promise.all([once(skeleton, "finish"), once(angles, "finish")]);
