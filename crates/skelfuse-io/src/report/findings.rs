//! The pipeline's findings ([`Finding`]) in words: the notes of report.md
//! and report.json, a section per step in the order the steps ran.

use skelfuse_core::calibration::reference::ReferencePose;
use skelfuse_core::pipeline::findings::{
    BoneFinding, CameraOnly, CameraTie, DriftCorrection, Finding, FittedBone, GyroBias,
    HeadingBreak, HingeFinding, HingeHeadingFinding, MotionStart, MountingPriorFinding,
    PlankSource, PlankTie, ReanchorBasis, Reanchored, SensorHoles, StandAngle, TorsoPath,
};
use skelfuse_core::pipeline::FuseOutput;
use skelfuse_core::session::{Session, StandPose};
use skelfuse_core::skeleton::Joint;
use skelfuse_core::sync::motion::{MotionClocks, MotionDrift, MAX_DRIFT_STD_ERROR};
use skelfuse_core::sync::{ClockMap, SyncResult};

/// At most this many set-aside readings (or bridged holes) are listed per
/// sensor; the rest are counted.
const LISTED: usize = 10;

/// Each finding as a heading and its lines, in order.
pub fn finding_notes(
    findings: &[Finding],
    session: &Session,
    output: &FuseOutput,
) -> Vec<(String, Vec<String>)> {
    findings
        .iter()
        .filter_map(|f| {
            let (heading, lines) = match f {
                Finding::Synchronisation => ("Synchronisation", sync_lines(&output.sync)),
                Finding::MotionClocks => (
                    "Clocks over the whole recording",
                    motion_lines(output.sync.motion.as_ref()?, &output.sync.clock),
                ),
                Finding::SetAside => ("Impossible readings set aside", set_aside_lines(session)),
                Finding::HolesBridged(sensors) => ("Short holes bridged", holes_lines(sensors)),
                Finding::Plank(plank) => ("Plank frame", plank_lines(plank)),
                Finding::CameraTie(tie) => {
                    ("Sensors tied to the camera (no plank)", tie_lines(tie))
                }
                Finding::Reference => ("Reference skeleton", reference_lines(&output.reference)),
                Finding::CameraOnly(entries) => (
                    "Segments without a working sensor",
                    entries.iter().map(camera_only_line).collect(),
                ),
                Finding::DropoutRecovery(stretches) => (
                    "Recovery after radio drop-outs",
                    stretches.iter().map(reanchored_line).collect(),
                ),
                Finding::DriftCorrection(sensors) => (
                    "Drift correction from the camera",
                    sensors.iter().map(drift_line).collect(),
                ),
                Finding::Hinges(hinges) => (
                    "Hinge axes and sensor mounting",
                    hinges.iter().flat_map(hinge_lines).collect(),
                ),
                Finding::HingeHeadings(joints) => (
                    "One heading per knee and elbow",
                    joints.iter().map(hinge_heading_line).collect(),
                ),
                Finding::BoneCalibration(bones) => (
                    "Bone calibration",
                    bones.iter().flat_map(bone_lines).collect(),
                ),
                Finding::StandPrior { pose, angles } => {
                    let (heading, prior) = match pose {
                        StandPose::Neutral => ("Neutral-stand prior", "neutral-stand prior"),
                        StandPose::NPose => ("N-pose prior", "n-pose prior"),
                    };
                    (
                        heading,
                        angles.iter().map(|a| stand_line(a, prior)).collect(),
                    )
                }
                Finding::TorsoPath(path) => ("Torso path", vec![torso_line(path)]),
            };
            Some((heading.to_string(), lines))
        })
        .collect()
}

/// What the scored motion follows, in words.
pub fn motion_start_words(start: MotionStart) -> &'static str {
    match start {
        MotionStart::AfterLastLanding => "the motion after the last jump landing",
        MotionStart::AfterStand => "the motion after the stand (no jumps)",
        MotionStart::WholeRecording => "the whole recording (no jumps, no stand given)",
    }
}

/// One line per device: its map, its residuals, what it noticed.
fn sync_lines(sync: &SyncResult) -> Vec<String> {
    let mut lines = vec![format!(
        "{} jump landings on the clock sensor {} at {} s",
        sync.landings_session_s.len(),
        sync.clock,
        sync.landings_session_s
            .iter()
            .map(|t| format!("{t:.3}"))
            .collect::<Vec<_>>()
            .join(", ")
    )];
    let found = sync.landings_session_s.len();
    if found < sync.jumps_announced {
        lines.push(format!(
            "the manifest announces {} jumps; the clock sensor shows {found}: the others are matched to these, a jump missed or not made is left out",
            sync.jumps_announced
        ));
    }
    let describe = |name: &str, map: &ClockMap, rms_s: f64| {
        format!(
            "{name}: session = {:.6} s + {:.9} × own (drift {:.1} ppm), RMS residual {:.2} ms",
            map.offset_s,
            map.rate,
            map.drift_ppm(),
            rms_s * 1e3
        )
    };
    for s in &sync.sensors {
        lines.push(describe(
            &format!("sensor {}", s.name),
            &s.map,
            s.fit.rms_residual_s,
        ));
    }
    if let Some(k) = &sync.kinect {
        lines.push(describe("Kinect", &k.map, k.fit.rms_residual_s));
    }
    for a in &sync.hinge_alignments {
        let l = &a.line;
        let drift = format!("{:+.1} ± {:.1} ppm", l.slope * 1e6, l.slope_std_error * 1e6);
        let drift = match a.slope_taken {
            true => format!("its drift against it, {drift}, too"),
            false => format!("drift {drift} not taken (too uncertain)"),
        };
        lines.push(format!(
            "sensor {} onto {} through their hinge (gyros compared, {} windows): it ran {:+.2} ± {:.2} ms late at {:.1} s, taken off; {drift}; the map above is the moved one",
            a.sensor,
            a.parent,
            l.used,
            l.lag_at_anchor_s * 1e3,
            l.lag_std_error_s * 1e3,
            l.anchor_s
        ));
    }
    lines.extend(
        sync.warnings()
            .into_iter()
            .map(|(device, w)| format!("{device}: {w}")),
    );
    lines
}

/// One line per device: the drift the motion showed, its standard error,
/// the windows behind it, and whether the map took it.
fn motion_lines(motion: &MotionClocks, clock: &str) -> Vec<String> {
    let s = &motion.settings;
    let anchor = match motion.offsets_fitted {
        true => "offsets and drifts fitted about the middle of the recording",
        false => "anchored at the jumps",
    };
    let (and, hinges) = match motion.hinge_rates.is_empty() {
        true => ("and ", ""),
        false => (
            "",
            ", and each shank's and forearm's gyro against its parent segment's through the hinge",
        ),
    };
    let mut lines = vec![format!(
        "each sensor's bone speed (gyro) against the camera's view of the bone, {and}its accelerometer norm against the clock sensor's and its parent segment's{hinges}, in {:.0} s windows every {:.0} s; {anchor} at {:.3} s",
        s.window_s, s.step_s, motion.anchor_s
    )];
    if motion.offsets_fitted {
        lines.push("no jumps: the offsets rest on the motion alone, and carry the few milliseconds by which one body part's signal leads another's".to_owned());
    }
    if !motion.camera_pinned {
        lines.push(format!(
            "the evidence does not pin the camera's drift against the clock sensor (standard error over {:.0} ppm or too few windows): no rate was changed",
            MAX_DRIFT_STD_ERROR * 1e6
        ));
    }
    let describe = |label: &str, d: &MotionDrift| {
        let evidence = d.line.map_or_else(
            || format!("{} windows against the camera", d.windows),
            |l| {
                format!(
                    "{} of {} windows against the camera over {:.0} s, residual {:.1} ms",
                    l.used,
                    d.windows,
                    l.span_s,
                    l.rms_residual_s * 1e3
                )
            },
        );
        let offset = match motion.offsets_fitted {
            true => format!(
                ", offset {:+.1} ± {:.1} ms",
                -d.offset_error_s * 1e3,
                d.offset_std_error_s * 1e3
            ),
            false => String::new(),
        };
        let verdict = match (d.applied, d.slope_std_error.is_finite()) {
            (true, _) => "applied".to_owned(),
            (false, true) if d.slope_std_error > MAX_DRIFT_STD_ERROR => format!(
                "not applied: the evidence is thin (standard error over {:.0} ppm)",
                MAX_DRIFT_STD_ERROR * 1e6
            ),
            (false, true) => "not applied: the jumps pin it better".to_owned(),
            (false, false) => "not observable".to_owned(),
        };
        format!(
            "{label}: drift {:+.2} ± {:.2} ppm{offset} ({evidence}): {verdict}",
            -d.slope * 1e6,
            d.slope_std_error * 1e6,
        )
    };
    for d in &motion.sensors {
        lines.push(match d.name == clock {
            true => format!("sensor {}: the session clock", d.name),
            false => describe(&format!("sensor {}", d.name), d),
        });
    }
    let name = |k: usize| motion.sensors.get(k).map_or("?", |d| d.name.as_str());
    for pair in &motion.hinge_rates {
        let (sensor, parent) = (name(pair.sensor), name(pair.reference));
        lines.push(match pair.line {
            Some(l) => format!(
                "gyros through the hinge, {sensor} against {parent}: {} windows over {:.0} s, {:+.1} ms at the anchor, residual {:.1} ms",
                l.used,
                l.span_s,
                l.lag_at_anchor_s * 1e3,
                l.rms_residual_s * 1e3
            ),
            None => format!("gyros through the hinge, {sensor} against {parent}: too few windows"),
        });
    }
    lines.push(describe("Kinect", &motion.kinect));
    lines
}

/// The readings past a device's full scale, which the reader made gaps:
/// each by file, line and column.
fn set_aside_lines(session: &Session) -> Vec<String> {
    let mut lines = Vec::new();
    for sensor in session.imus.iter().filter(|s| !s.set_aside.is_empty()) {
        let file = sensor.series.path.display();
        for s in sensor.set_aside.iter().take(LISTED) {
            let (what, unit) = match s.column.starts_with("acc") {
                true => ("accelerometer", "m/s²"),
                false => ("gyroscope", "rad/s"),
            };
            let value = match s.value.abs() < 1e6 {
                true => format!("{}", s.value),
                false => format!("{:e}", s.value),
            };
            lines.push(format!(
                "{file} line {}, column {}: {value} {unit} is past the sensor's full scale: the sample's {what} taken as a gap",
                s.line, s.column,
            ));
        }
        if sensor.set_aside.len() > LISTED {
            lines.push(format!(
                "{file}: {} more readings past the full scale",
                sensor.set_aside.len() - LISTED
            ));
        }
    }
    lines
}

fn holes_lines(sensors: &[SensorHoles]) -> Vec<String> {
    sensors
        .iter()
        .map(|SensorHoles { sensor, holes }| {
            let shown: Vec<String> = holes
                .iter()
                .take(LISTED)
                .map(|h| {
                    format!(
                        "{:.3} s ({:.0} ms, ±{:.1}°)",
                        h.start_s,
                        h.duration_s * 1000.0,
                        h.uncertainty_rad.to_degrees()
                    )
                })
                .collect();
            let more = holes.len().saturating_sub(LISTED);
            let tail = if more > 0 {
                format!(" and {more} more")
            } else {
                String::new()
            };
            format!(
                "{sensor}: {} hole{} bridged by the rate interpolated through it: {}{tail}",
                holes.len(),
                if holes.len() == 1 { "" } else { "s" },
                shown.join(", ")
            )
        })
        .collect()
}

fn plank_lines(plank: &PlankTie) -> Vec<String> {
    let how = match plank.source {
        PlankSource::Manifest => "manifest",
        PlankSource::Detected => "detected",
    };
    let mut lines = vec![
        format!(
            "plank interval {:.3}..{:.3} s ({how}), averaged over its second half",
            plank.interval_s.0, plank.interval_s.1
        ),
        format!(
            "{} sensors tied to the camera by plank_to_kinect",
            plank.sensors
        ),
    ];
    lines.extend(plank.gyro_bias.iter().flat_map(gyro_bias_lines));
    lines
}

fn tie_lines(tie: &CameraTie) -> Vec<String> {
    let mut lines = vec![format!(
        "no plank step: each sensor's frame tied to the camera from the camera's view of its segment from {:.3} s on (the spec's mounting convention, the vertical shared by all)",
        tie.from_s
    )];
    lines.extend(tie.sensors.iter().map(|s| {
        format!(
            "{} ({}): {} sightings, residual {:.1}° RMS (strap misalignment and camera noise)",
            s.sensor, s.segment, s.sightings, s.residual_deg
        )
    }));
    lines.extend(tie.gyro_bias.iter().flat_map(gyro_bias_lines));
    lines
}

fn gyro_bias_lines(bias: &GyroBias) -> Vec<String> {
    let over = bias
        .over_stand_s
        .map(|(from, to)| format!("gyro biases measured over the stand {from:.3}..{to:.3} s"));
    over.into_iter()
        .chain(bias.sensors.iter().map(|(name, b)| {
            let deg = b.map(f64::to_degrees);
            format!(
                "{name}: gyro bias {:.3} °/s removed ({:.3}, {:.3}, {:.3})",
                deg.norm(),
                deg.x,
                deg.y,
                deg.z
            )
        }))
        .collect()
}

fn reference_lines(reference: &ReferencePose) -> Vec<String> {
    let (start, end) = reference.interval_s;
    let mut lines = vec![format!(
        "median of the Kinect joints over {start:.3}..{end:.3} s (session clock)"
    )];
    lines.extend(
        Joint::ALL
            .iter()
            .map(|j| (j, reference.joints[j.index()]))
            .map(|(j, r)| {
                format!(
                    "{j}: {} frames, spread {:.1} mm",
                    r.frames,
                    r.spread_m * 1000.0
                )
            }),
    );
    lines
}

fn camera_only_line(entry: &CameraOnly) -> String {
    match entry {
        CameraOnly::NoSensor(segments) => format!(
            "{} follow the Kinect alone (its smoothed joints)",
            segments
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ),
        CameraOnly::StopsEarly {
            sensor,
            segment,
            end_s,
            before_last_s,
        } => format!(
            "{sensor} ({segment}): its recording stops at {end_s:.2} s, {before_last_s:.2} s before the last sensor's: the segment follows the Kinect from there"
        ),
        CameraOnly::Gaps {
            sensor,
            segment,
            count,
            longer_than_s,
            total_s,
            longest_s,
        } => format!(
            "{sensor} ({segment}): {} longer than {longer_than_s:.2} s, {total_s:.2} s in all, longest {longest_s:.2} s: the segment follows the Kinect there",
            match count {
                1 => "1 gap".to_string(),
                n => format!("{n} gaps"),
            },
        ),
    }
}

fn reanchored_line(r: &Reanchored) -> String {
    let cause = match r.after {
        HeadingBreak::BridgedHole => "a bridged hole",
        HeadingBreak::DropOut => "a drop-out",
    };
    let (what, by) = match &r.onto {
        ReanchorBasis::Camera => (
            format!("after {cause}: tilt re-run both ways, heading"),
            format!("{} camera sightings", r.sightings),
        ),
        ReanchorBasis::Hinge { partner } => (
            format!("after {cause}: then heading"),
            format!("{} samples of {partner}'s hinge axis", r.sightings),
        ),
    };
    let result = match r.turn_deg {
        Some(turn) => format!("turned by {turn:.1}° from {by}"),
        None => format!("left as it was ({by}: too few or too vertical to tell)"),
    };
    format!(
        "{} ({}): {:.2}–{:.2} s {what} {result}",
        r.sensor,
        r.segment.as_str(),
        r.interval_s.0,
        r.interval_s.1
    )
}

fn drift_line(d: &DriftCorrection) -> String {
    let verdict = match d.applied {
        true => "applied".to_owned(),
        false => format!(
            "within the camera's own spread ({:.0}°), not applied",
            d.min_deg
        ),
    };
    format!(
        "{} ({}): {} camera frames used, {} left out by the gates, correction RMS {:.1}°, largest {:.1}°: {verdict}",
        d.sensor, d.segment, d.used, d.rejected, d.rms_deg, d.max_deg
    )
}

fn hinge_lines(hinge: &HingeFinding) -> Vec<String> {
    let mut lines =
        vec![format!(
        "{}: hinge fit over {} samples, residual {:.3} rad/s, weakest excitation {:.2} rad/s: {}",
        hinge.joint.name,
        hinge.used,
        hinge.residual_rms_rad_s,
        hinge.weakest_rad_s,
        if hinge.trusted { "used" } else { "not trusted, not used" }
    )];
    for s in &hinge.sensors {
        let (name, axis) = (&s.sensor, &s.axis);
        lines.push(match s.mounting {
            Some(m) => format!(
                "  {name}: axis ({:.3}, {:.3}, {:.3}) in the sensor frame; mounting {:.1}° off the nominal (sensor x along the bone, z medial), bone {:.1}° from the axis before projection",
                axis.x, axis.y, axis.z, m.misalignment_deg, m.bone_from_axis_deg
            ),
            None => format!(
                "  {name}: axis ({:.3}, {:.3}, {:.3}) in the sensor frame; no fitted bone, so no mounting",
                axis.x, axis.y, axis.z
            ),
        });
    }
    lines
}

fn hinge_heading_line(h: &HingeHeadingFinding) -> String {
    let (joint, proximal, distal) = (h.joint.name, h.joint.proximal, h.joint.distal);
    let found = &h.heading;
    match (found.mean_deg(), found.range_deg()) {
        (Some(mean), Some((low, high))) => format!(
            "{joint}: the {distal} sensor's heading {mean:+.1}° from the {proximal} sensor's through the hinge axis ({low:+.1}° to {high:+.1}° over {} of {} windows, {} instants); half taken from each",
            found.relative_deg.len(), found.windows, found.instants
        ),
        _ => format!(
            "{joint}: the hinge axis did not show the relative heading ({} instants off the vertical); each sensor kept its own",
            found.instants
        ),
    }
}

fn bone_lines(bone: &BoneFinding) -> Vec<String> {
    let b: &FittedBone = match bone {
        BoneFinding::Fitted(b) => b,
        BoneFinding::StandKept { segment } => {
            return vec![format!(
                "{segment}: too few confident frames, the stand's bone kept"
            )]
        }
    };
    let mut lines = vec![format!(
        "{} ({}): bone {:.1}° off the sensor's x axis (the tilt part of its mounting misalignment), length {:.3} m, camera offset {:.0} mm, {} of {} frames, spread {:.1}°, {:.1}° from the stand's bone",
        b.segment,
        b.sensor,
        b.off_x_deg,
        b.length_m,
        b.camera_offset_m * 1000.0,
        b.used,
        b.offered,
        b.spread_deg,
        b.from_stand_deg
    )];
    if let Some(post) = &b.mounting_prior {
        lines.push(mounting_prior_line(&b.sensor, post));
    }
    if let Some(length) = b.symmetric_length_m {
        lines.push(format!(
            "  {}: length {length:.3} m, the mean with the other side's ({:+.0} mm)",
            b.sensor,
            (length - b.length_m) * 1000.0
        ));
    }
    lines
}

/// What the mounting prior did to one arm bone.
fn mounting_prior_line(sensor: &str, post: &MountingPriorFinding) -> String {
    let plane = if post.on_hinge {
        " about its hinge axis"
    } else {
        ""
    };
    if post.used {
        format!(
            "  {sensor}: mounting prior: the camera's bone {:+.1}° from the sensor's x axis{plane} (camera spread {:.1}° for this length), turned {:.1}° toward x (prior weight {:.2})",
            post.camera_from_nominal_deg,
            post.camera_sd_deg,
            post.camera_from_nominal_deg.abs() * post.prior_weight,
            post.prior_weight
        )
    } else {
        format!(
            "  {sensor}: mounting prior not used: the camera's bone is {:+.1}° from the sensor's x axis{plane}, too far for a sensor mounted along its bone; the camera's fit kept",
            post.camera_from_nominal_deg
        )
    }
}

fn stand_line(s: &StandAngle, prior: &str) -> String {
    format!(
        "{}: stand angle {:.1}° in the skeleton, {:.1}° with the {prior}",
        s.joint.name, s.measured_deg, s.target_deg
    )
}

fn torso_line(path: &TorsoPath) -> String {
    format!(
        "torso joint from sensor {}'s acceleration and the camera (Kalman + RTS): {} camera frames used, {} left out by the gate; gravity on the plank {:.3} m/s²",
        path.sensor, path.used, path.rejected, path.gravity_m_s2
    )
}
