// Writes OUT/kinect_skeleton.csv, the camera's skeleton on the session
// clock, for a fuse output that has none (a fuse from before it wrote one):
// the joints of SESSION/kinect.csv row by row, at the session-clock times
// of OUT/kinect_angles.csv (fuse writes one row per camera frame, in
// order), in the joint order of OUT/skeleton.csv.
//
//   node kinect_fixture.mjs SESSION OUT
import { readFileSync, writeFileSync } from "node:fs";
import { join } from "node:path";

const [session, out] = process.argv.slice(2);
if (!session || !out) {
  console.error("usage: node kinect_fixture.mjs SESSION OUT");
  process.exit(2);
}
const lines = (path) => readFileSync(path, "utf8").split(/\r?\n/).filter((l) => l.length);
const camera = lines(join(session, "kinect.csv"));
const times = lines(join(out, "kinect_angles.csv")).slice(1).map((l) => l.split(",")[0]);
const header = lines(join(out, "skeleton.csv"))[0].split(",");
if (times.length !== camera.length - 1) {
  console.error(`kinect_fixture: ${camera.length - 1} camera rows but ${times.length} in kinect_angles.csv`);
  process.exit(1);
}
const cameraHeader = camera[0].split(",");
const columns = header.slice(1).map((name) => {
  const i = cameraHeader.indexOf(name);
  if (i < 0) {
    console.error(`kinect_fixture: kinect.csv has no column ${name}`);
    process.exit(1);
  }
  return i;
});
const rows = [header.join(",")];
camera.slice(1).forEach((line, k) => {
  const fields = line.split(",");
  rows.push([times[k], ...columns.map((i) => fields[i] ?? "")].join(","));
});
writeFileSync(join(out, "kinect_skeleton.csv"), rows.join("\n") + "\n");
