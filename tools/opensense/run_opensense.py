"""OpenSense IMU inverse kinematics on a skelfuse result.

Usage: python run_opensense.py FUSED_DIR --model Rajagopal2015_opensense.osim
       [--seconds S] [--work DIR] [--check]

FUSED_DIR is what `skelfuse fuse SESSION --out FUSED_DIR --opensim` wrote (it
needs fused_orientations.sto, fused_angles.mot and report.json, which gives
the stand and the motion). The script runs OpenSim's own tools with the setup
files beside it:

1. the stand's rows of fused_orientations.sto (report.json's stand_s) become
   the calibration file, and IMUPlacer (imu_placer_setup.xml) places each
   sensor on its body of the model, the model standing in its default pose;
2. IMUInverseKinematicsTool (imu_ik_setup.xml) solves the model's coordinates
   over the first S seconds of the motion (report.json's motion_s);
3. the model's knee and elbow coordinates are compared with skelfuse's own in
   fused_angles.mot (same names, same signs): RMSE and Pearson correlation per
   coordinate. With --check, exits 1 when one correlates below 0.95, differs
   by more than 5° RMSE once the mean offset is removed, or has an offset
   more than 3° from minus skelfuse's angle at the stand (see below).

The two come from the same sensor orientations through different models of
the joints: OpenSim's knee has coupled translations, and its IMU placer takes
the stand as the model's default pose (knees and elbows straight), where
skelfuse keeps the stand's measured angles (elbows about 10° bent in a
neutral stand). So they correlate closely, with a constant offset of about
the stand's angle.
"""

import argparse
import json
import math
import pathlib
import shutil
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent
COORDINATES = ["knee_angle_r", "knee_angle_l", "elbow_flex_r", "elbow_flex_l"]
MIN_CORRELATION = 0.95
MAX_CENTRED_RMSE_DEG = 5.0
MAX_UNEXPLAINED_OFFSET_DEG = 3.0
ARM_COORDINATES = ["arm_flex", "arm_add", "arm_rot", "elbow_flex", "pro_sup"]


def column(table, label):
    """A TimeSeriesTable column as a list (NaN kept)."""
    values = table.getDependentColumn(label)
    return [values[i] for i in range(values.size())]


def interpolate(times, values, at):
    out, k = [], 0
    for t in at:
        while k + 1 < len(times) and times[k + 1] < t:
            k += 1
        if k + 1 >= len(times) or t < times[0]:
            out.append(math.nan)
            continue
        t0, t1 = times[k], times[k + 1]
        w = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
        out.append(values[k] + w * (values[k + 1] - values[k]))
    return out


def agreement(a, b):
    """(pairs, RMSE, mean offset a - b, RMSE once it is removed, Pearson C)."""
    pairs = [(x, y) for x, y in zip(a, b) if math.isfinite(x) and math.isfinite(y)]
    n = len(pairs)
    if n < 3:
        return n, math.nan, math.nan, math.nan, math.nan
    rmse = math.sqrt(sum((x - y) ** 2 for x, y in pairs) / n)
    offset = sum(x - y for x, y in pairs) / n
    centred = math.sqrt(sum((x - y - offset) ** 2 for x, y in pairs) / n)
    mx = sum(x for x, _ in pairs) / n
    my = sum(y for _, y in pairs) / n
    sxy = sum((x - mx) * (y - my) for x, y in pairs)
    sxx = sum((x - mx) ** 2 for x, _ in pairs)
    syy = sum((y - my) ** 2 for _, y in pairs)
    c = sxy / math.sqrt(sxx * syy) if sxx > 0 and syy > 0 else math.nan
    return n, rmse, offset, centred, c


def run(fused, model, seconds, work):
    import opensim as osim

    # OpenSim logs every solved frame; only its errors are wanted here.
    osim.Logger.setLevelString("error")
    report = json.loads((fused / "report.json").read_text())
    if "stand_s" not in report or "motion_s" not in report:
        sys.exit(f"{fused / 'report.json'}: no stand_s / motion_s (fuse a session with a reference.csv)")
    stand, motion = report["stand_s"], report["motion_s"]
    orientations = fused / "fused_orientations.sto"
    # OpenSense's tutorial model tracks the legs and locks the arms; skelfuse
    # has sensors on both arm segments, so they are freed (the wrists, which
    # no sensor follows, stay locked).
    unlocked = osim.Model(str(model))
    for name in ARM_COORDINATES:
        for side in "rl":
            unlocked.getCoordinateSet().get(f"{name}_{side}").set_locked(False)
    unlocked.printToXML(str(work / model.name))

    table = osim.TimeSeriesTableQuaternion(str(orientations))
    table.trim(stand[0], stand[1])
    osim.STOFileAdapterQuaternion.write(table, str(work / "stand_orientations.sto"))

    placer = osim.IMUPlacer(str(HERE / "imu_placer_setup.xml"))
    placer.set_model_file(str(work / model.name))
    placer.set_orientation_file_for_calibration(str(work / "stand_orientations.sto"))
    calibrated = work / ("calibrated_" + model.name)
    placer.set_output_model_file(str(calibrated))
    if not placer.run(False):
        sys.exit("IMUPlacer failed")

    ik = osim.IMUInverseKinematicsTool(str(HERE / "imu_ik_setup.xml"))
    ik.set_model_file(str(calibrated))
    ik.set_orientations_file(str(orientations))
    end = min(motion[1], motion[0] + seconds)
    ik.set_time_range(0, motion[0])
    ik.set_time_range(1, end)
    ik.set_results_directory(str(work))
    ik.set_output_motion_file(str(work / "opensense_ik.mot"))
    ik.run(False)

    solved = osim.TimeSeriesTable(str(work / "opensense_ik.mot"))
    ours = osim.TimeSeriesTable(str(fused / "fused_angles.mot"))
    solved_t = list(solved.getIndependentColumn())
    ours_t = list(ours.getIndependentColumn())
    results = []
    for name in COORDINATES:
        theirs = column(solved, name)
        all_mine = column(ours, name)
        mine = interpolate(ours_t, all_mine, solved_t)
        at_stand = [v for t, v in zip(ours_t, all_mine) if stand[0] <= t <= stand[1] and math.isfinite(v)]
        stand_mean = sum(at_stand) / len(at_stand) if at_stand else math.nan
        results.append((name, stand_mean, *agreement(theirs, mine)))
    return (motion[0], end), len(solved_t), results


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("fused", type=pathlib.Path)
    parser.add_argument("--model", type=pathlib.Path, required=True)
    parser.add_argument("--seconds", type=float, default=10.0, help="how much of the motion IK solves (default 10 s)")
    parser.add_argument("--work", type=pathlib.Path, help="keep the calibrated model and the IK result here")
    parser.add_argument("--check", action="store_true", help="exit 1 when a coordinate disagrees (see above)")
    args = parser.parse_args()
    if args.work:
        args.work.mkdir(parents=True, exist_ok=True)
        work = args.work
    else:
        work = pathlib.Path(tempfile.mkdtemp())
    (start, end), frames, results = run(args.fused, args.model, args.seconds, work)
    failed = False
    for name, stand_mean, n, rmse, offset, centred, c in results:
        # The placer's stand is the model's zero: the offset is minus the
        # angle skelfuse measured at the stand.
        unexplained = offset + stand_mean
        good = (math.isfinite(c) and c >= MIN_CORRELATION and centred <= MAX_CENTRED_RMSE_DEG
                and abs(unexplained) <= MAX_UNEXPLAINED_OFFSET_DEG)
        failed |= not good
        print(f"  {'ok  ' if good else 'FAIL'} OpenSense IK {name} over {start:.2f}..{end:.2f} s ({frames} frames, {n} compared) "
              f"against fused_angles.mot: RMSE {rmse:.2f}°, mean offset {offset:+.2f}° (skelfuse's stand angle {stand_mean:.2f}°, "
              f"{unexplained:+.2f}° unexplained), RMSE after it {centred:.2f}°, C {c:.3f}")
    if not args.work:
        shutil.rmtree(work, ignore_errors=True)
    if args.check and failed:
        sys.exit(1)


if __name__ == "__main__":
    main()
