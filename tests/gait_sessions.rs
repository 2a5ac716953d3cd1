//! Gait events (`skelfuse::events::session_gait`: foot contacts from the
//! shank sensor's ankle height, `events::contacts`) on the shared walking
//! and kicking sessions, against foot contacts taken from the simulator's
//! true skeleton.
//!
//! Truth contacts: the foot joint's height (y up) falls to within
//! `LOW_MARGIN_M` of its stance's lowest height after a swing above
//! `HIGH_MARGIN_M` over the local floor (the lowest height within
//! ±`FLOOR_WINDOW_S`); the two margins are a hysteresis, so the noise of a
//! foot at rest does not make contacts. Foot-off is the stance's last
//! sample within `LOW_MARGIN_M` of that lowest height.
//!
//! Refinement (why): the first version counted every rise above the local
//! floor as a swing. In CMU 131_01 the resting ankle's height changes by up
//! to 7 cm between stances (heel raised, turning on the spot), so a 2-4 cm
//! rise from a raised heel counted as a step, and its "contact" lay in the
//! middle of a stance. A swing is now a rise of `HIGH_MARGIN_M` above both
//! stances it joins, the lowest height of each; a smaller one leaves the
//! foot on the floor and joins the two stances into one (the contact of
//! the first part, the foot-off of the last).

mod truth_support;
use truth_support::shared_session;

use skelfuse::events::contacts::ContactSettings;
use skelfuse::events::gait::{GaitEvent, GaitKind};
use skelfuse::pipeline::gait::{session_gait, LegGait};
use skelfuse::pipeline::{fuse, FuseOptions};
use skelfuse::session::{read_session, shared_data_dir, skip_without_shared};
use std::path::{Path, PathBuf};

const LOW_MARGIN_M: f64 = 0.01;
const HIGH_MARGIN_M: f64 = 0.05;
const FLOOR_WINDOW_S: f64 = 1.5;
/// How close every detected initial contact must be to the truth's, s.
const IC_TOLERANCE_S: f64 = 0.020;
/// A detection further than this from every truth contact is a false one.
const MATCH_S: f64 = 0.1;

/// The truth skeleton's time column and the named columns.
fn truth_columns(dir: &Path, names: &[&str]) -> (Vec<f64>, Vec<Vec<f64>>) {
    truth_support::truth_columns(dir, "truth_skeleton.csv", names)
}

fn motion_phase(dir: &Path) -> (f64, f64) {
    let path = dir.with_extension("truth").join("truth.json");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("truth.json")).expect("json");
    let m = &json["phases_session_s"]["motion"];
    (m[0].as_f64().expect("start"), m[1].as_f64().expect("end"))
}

/// (contact starts, foot-offs) of one foot within `phase` (see the module
/// notes).
fn truth_contacts(time: &[f64], height: &[f64], phase: (f64, f64)) -> (Vec<f64>, Vec<f64>) {
    let inside: Vec<usize> = (0..time.len())
        .filter(|&i| time[i] >= phase.0 && time[i] <= phase.1)
        .collect();
    let floor = |i: usize| {
        inside
            .iter()
            .filter(|&&j| (time[j] - time[i]).abs() <= FLOOR_WINDOW_S)
            .map(|&j| height[j])
            .fold(f64::INFINITY, f64::min)
    };
    let low: Vec<bool> = inside
        .iter()
        .map(|&i| height[i] - floor(i) <= HIGH_MARGIN_M)
        .collect();
    // Low stretches (start, end exclusive) in `inside` positions.
    let mut stretches: Vec<(usize, usize)> = Vec::new();
    let mut k = 0;
    while k < inside.len() {
        if !low[k] {
            k += 1;
            continue;
        }
        let start = k;
        while k < inside.len() && low[k] {
            k += 1;
        }
        stretches.push((start, k));
    }
    let h = |k: usize| height[inside[k]];
    let bottom = |(a, b): (usize, usize)| (a..b).map(h).fold(f64::INFINITY, f64::min);
    // Stances: runs of stretches joined by rises of less than HIGH_MARGIN_M
    // above either neighbour.
    let mut stances: Vec<Vec<(usize, usize)>> = Vec::new();
    for s in stretches {
        if let Some(last) = stances.last_mut() {
            let prev = *last.last().expect("a stance has a stretch");
            let peak = (prev.1..s.0).map(h).fold(f64::NEG_INFINITY, f64::max);
            if peak - bottom(prev) < HIGH_MARGIN_M || peak - bottom(s) < HIGH_MARGIN_M {
                last.push(s);
                continue;
            }
        }
        stances.push(vec![s]);
    }
    let (mut contacts, mut offs) = (Vec::new(), Vec::new());
    for stance in &stances {
        let (first, last) = (stance[0], stance[stance.len() - 1]);
        // Only stances with a swing on both sides: the phase's edges cut
        // the others.
        if first.0 == 0 || last.1 == inside.len() {
            continue;
        }
        let b = bottom(first);
        if let Some(k) = (first.0..first.1).find(|&k| h(k) <= b + LOW_MARGIN_M) {
            contacts.push(time[inside[k]]);
        }
        let b = bottom(last);
        if let Some(k) = (last.0..last.1).rev().find(|&k| h(k) <= b + LOW_MARGIN_M) {
            offs.push(time[inside[k]]);
        }
    }
    (contacts, offs)
}

/// For each truth time, the signed error of the nearest detected event.
fn errors(events: &[GaitEvent], kind: GaitKind, truth: &[f64]) -> Vec<f64> {
    truth
        .iter()
        .map(|&t| {
            events
                .iter()
                .filter(|e| e.kind == kind)
                .map(|e| e.time_s - t)
                .min_by(|a, b| a.abs().total_cmp(&b.abs()))
                .unwrap_or(f64::INFINITY)
        })
        .collect()
}

/// The detected events of `kind` further than `MATCH_S` from every truth
/// time, within the truth's span (the phase's edges have no truth).
fn false_events(events: &[GaitEvent], kind: GaitKind, truth: &[f64]) -> Vec<f64> {
    let (Some(first), Some(last)) = (truth.first(), truth.last()) else {
        return Vec::new();
    };
    events
        .iter()
        .filter(|e| e.kind == kind && e.time_s > first - MATCH_S && e.time_s < last + MATCH_S)
        .map(|e| e.time_s)
        .filter(|t| truth.iter().all(|x| (x - t).abs() > MATCH_S))
        .collect()
}

/// Median and largest absolute error, fraction within `IC_TOLERANCE_S`.
struct Figures {
    median: f64,
    max: f64,
    within: usize,
    count: usize,
}

fn figures(label: &str, errors: &[f64]) -> Figures {
    let mut abs: Vec<f64> = errors.iter().map(|e| e.abs()).collect();
    abs.sort_by(f64::total_cmp);
    let f = Figures {
        median: abs.get(abs.len() / 2).copied().unwrap_or(f64::NAN),
        max: abs.last().copied().unwrap_or(f64::NAN),
        within: abs.iter().filter(|e| **e <= IC_TOLERANCE_S).count(),
        count: abs.len(),
    };
    eprintln!(
        "{label}: errors ms {:.0?}",
        errors.iter().map(|e| e * 1e3).collect::<Vec<_>>()
    );
    eprintln!(
        "{label}: {} truth events, |error| median {:.1} ms, max {:.1} ms, within 20 ms {}/{}",
        f.count,
        f.median * 1e3,
        f.max * 1e3,
        f.within,
        f.count
    );
    f
}

/// Each leg's gait from the fused session, with the truth contacts.
struct Leg {
    gait: LegGait,
    contacts: Vec<f64>,
    offs: Vec<f64>,
}

fn legs(dir: &Path) -> Vec<Leg> {
    let session = read_session(dir).expect("session");
    let output = fuse(&session, &FuseOptions::default(), &mut |_| {}).expect("fuse");
    let phase = motion_phase(dir);
    let (truth_t, feet) = truth_columns(dir, &["right_foot_y", "left_foot_y"]);
    let gait = session_gait(&session, &output, &ContactSettings::default());
    assert_eq!(gait.len(), 2, "both shanks have a sensor");
    gait.into_iter()
        .zip(&feet)
        .map(|(gait, foot)| {
            let (contacts, offs) = truth_contacts(&truth_t, foot, phase);
            eprintln!("{}: truth IC {contacts:.2?}", gait.leg);
            eprintln!("{}: truth foot-off {offs:.2?}", gait.leg);
            eprintln!(
                "{}: detected {:.2?}",
                gait.leg,
                gait.events
                    .iter()
                    .map(|e| (e.time_s, e.kind.as_str()))
                    .collect::<Vec<_>>()
            );
            Leg {
                gait,
                contacts,
                offs,
            }
        })
        .collect()
}

#[test]
fn walking_session_contacts_match_the_truth() {
    let Some(dir) = shared_session("walk_cmu131_01") else {
        return;
    };
    let (mut all_ic, mut all_false) = (Vec::new(), 0);
    for leg in legs(&dir) {
        let name = leg.gait.leg;
        let ic = errors(&leg.gait.events, GaitKind::InitialContact, &leg.contacts);
        let to = errors(&leg.gait.events, GaitKind::ToeOff, &leg.offs);
        let f = figures(&format!("{name} IC"), &ic);
        figures(&format!("{name} TO"), &to);
        let false_ic = false_events(&leg.gait.events, GaitKind::InitialContact, &leg.contacts);
        eprintln!("{name}: false ICs {false_ic:.2?}");
        eprintln!("{name}: {:?}", leg.gait.summary);
        // Each leg: most contacts found within the target, none far off.
        assert!(f.count >= 5, "{name}: only {} truth contacts", f.count);
        assert!(
            f.median <= 0.015,
            "{name}: median IC error {:.1} ms",
            f.median * 1e3
        );
        assert!(
            f.within * 100 >= 70 * f.count,
            "{name}: {}/{} ICs within 20 ms",
            f.within,
            f.count
        );
        assert!(f.max <= 0.05, "{name}: IC off by {:.1} ms", f.max * 1e3);
        all_false += false_ic.len();
        all_ic.extend(ic);
    }
    // Measured (VQF the default filter): 20 of 21 within 20 ms, median
    // 8 ms, the other 24 ms (a slow landing, where a 1 cm margin is 20-100
    // ms of descent); with Madgwick it was 17 of 21. The simulated draws of
    // the same clip reach 80 % (see below), so this asserts 80 %.
    let f = figures("both IC", &all_ic);
    assert!(
        f.within * 100 >= 80 * f.count,
        "{}/{} ICs within 20 ms",
        f.within,
        f.count
    );
    assert!(all_false <= 1, "{all_false} false ICs");
}

/// The true ankle's own vertical acceleration, from the truth skeleton's
/// foot heights: a 9-sample moving average (the heights are rounded to
/// 10 µm, which differentiated twice at 250 Hz is ±0.6 m/s² of noise, more
/// than the rest threshold) and a central second difference.
fn true_vertical_acceleration(time: &[f64], height: &[f64]) -> Vec<f64> {
    const HALF: usize = 4;
    let n = time.len().min(height.len());
    let smooth: Vec<f64> = (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(HALF), (i + HALF + 1).min(n));
            height[a..b].iter().sum::<f64>() / (b - a) as f64
        })
        .collect();
    (0..n)
        .map(|i| {
            if i <= HALF || i + HALF >= n {
                return 0.0;
            }
            let (back, ahead) = (time[i] - time[i - 1], time[i + 1] - time[i]);
            2.0 * ((smooth[i + 1] - smooth[i]) / ahead - (smooth[i] - smooth[i - 1]) / back)
                / (ahead + back)
        })
        .collect()
}

/// What is left of the IC and TO errors is the definition's, not the
/// sensors': the same detector fed the true ankle's acceleration (no sensor
/// noise, orientation error or lever guess) misses the same contacts by as
/// much. The slow stances of CMU 131_01 (the ankle creeping up 1-2 cm over
/// half a second before it lifts, still settling 5 mm up to 90 ms after it lands) are
/// rests to any zero-velocity-bounded integration; only a sensor on the
/// foot would see them.
#[test]
fn walking_session_errors_are_the_definitions_not_the_sensors() {
    use skelfuse::events::contacts::foot_contacts;
    let Some(dir) = shared_session("walk_cmu131_01") else {
        return;
    };
    let phase = motion_phase(&dir);
    let (truth_t, feet) = truth_columns(&dir, &["right_foot_y", "left_foot_y"]);
    let mut imu_ic = Vec::new();
    let mut ceiling_ic = Vec::new();
    let (mut imu_to_within, mut ceiling_to_within) = (0, 0);
    for (leg, foot) in legs(&dir).into_iter().zip(&feet) {
        let acc = true_vertical_acceleration(&truth_t, foot);
        let perfect: Vec<GaitEvent> = foot_contacts(&truth_t, &acc, &ContactSettings::default())
            .into_iter()
            .filter(|e| e.time_s >= phase.0 && e.time_s <= phase.1)
            .collect();
        let name = leg.gait.leg;
        imu_ic.extend(errors(
            &leg.gait.events,
            GaitKind::InitialContact,
            &leg.contacts,
        ));
        ceiling_ic.extend(errors(&perfect, GaitKind::InitialContact, &leg.contacts));
        let within = |events: &[GaitEvent]| {
            let e = errors(events, GaitKind::ToeOff, &leg.offs);
            figures(&format!("{name} TO"), &e).within
        };
        imu_to_within += within(&leg.gait.events);
        ceiling_to_within += within(&perfect);
    }
    let imu = figures("sensors IC", &imu_ic);
    let ceiling = figures("true acceleration IC", &ceiling_ic);
    eprintln!("TO within 20 ms: sensors {imu_to_within}, true acceleration {ceiling_to_within}");
    // Measured: IC 20/21 vs 19/21 within 20 ms, max 24.4 vs 24.8 ms; TO
    // 13/21 both.
    assert_eq!(imu.count, ceiling.count);
    assert!(
        imu.within + 1 >= ceiling.within,
        "{} vs {}",
        imu.within,
        ceiling.within
    );
    assert!(
        imu.max <= ceiling.max + 0.010,
        "{} vs {}",
        imu.max,
        ceiling.max
    );
    assert!(imu_to_within + 1 >= ceiling_to_within);
}

/// Walking sessions our own simulator makes from the CMU walks in
/// ../shared (other clips and noise draws than the shared session), into a
/// temporary folder: the same truth, so the method is not fitted to one
/// clip.
fn simulated_walk(tmp: &Path, clip: &str, seed: u64) -> Option<PathBuf> {
    let bvh = shared_data_dir()?
        .join("data/mocap/cmu")
        .join(format!("{clip}.bvh"));
    if !bvh.is_file() {
        skip_without_shared(&format!("{} not found", bvh.display()));
        return None;
    }
    let out = tmp.join(format!("walk_{clip}_{seed}"));
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(["simulate", "--motion"])
        .arg(&bvh)
        .arg("--out")
        .arg(&out)
        .args(["--seed", &seed.to_string(), "--preset", "realistic"])
        .output()
        .expect("run skelfuse simulate");
    assert!(
        run.status.success(),
        "simulate: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    Some(out)
}

/// Per leg of each session: the IC and TO errors against the truth, and
/// the false ICs.
fn session_figures(label: &str, dir: &Path) -> (Vec<f64>, Vec<f64>, usize, usize) {
    let (mut ic_all, mut to_all, mut false_all, mut detected) = (Vec::new(), Vec::new(), 0, 0);
    for leg in legs(dir) {
        let name = format!("{label} {}", leg.gait.leg);
        let ic = errors(&leg.gait.events, GaitKind::InitialContact, &leg.contacts);
        let to = errors(&leg.gait.events, GaitKind::ToeOff, &leg.offs);
        figures(&format!("{name} IC"), &ic);
        figures(&format!("{name} TO"), &to);
        let false_ic = false_events(&leg.gait.events, GaitKind::InitialContact, &leg.contacts);
        eprintln!("{name}: false ICs {false_ic:.2?}");
        false_all += false_ic.len();
        detected += leg
            .gait
            .events
            .iter()
            .filter(|e| e.kind == GaitKind::InitialContact)
            .count();
        ic_all.extend(ic);
        to_all.extend(to);
    }
    (ic_all, to_all, false_all, detected)
}

/// Three more noise draws of the shared walk's clip (CMU 131_01): the
/// figures hold beyond the one session.
#[test]
fn simulated_walks_contacts_match_the_truth() {
    if shared_data_dir().is_none() {
        skip_without_shared("../shared not found (set SKELFUSE_SHARED)");
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let (mut all_ic, mut all_to, mut all_false) = (Vec::new(), Vec::new(), 0);
    for seed in [11, 12, 13] {
        let Some(dir) = simulated_walk(tmp.path(), "131_01", seed) else {
            return;
        };
        let (ic, to, false_ic, _) = session_figures(&format!("sim 131_01/{seed}"), &dir);
        all_ic.extend(ic);
        all_to.extend(to);
        all_false += false_ic;
    }
    let f = figures("sim 131_01 IC", &all_ic);
    figures("sim 131_01 TO", &all_to);
    assert!(f.count >= 50, "only {} truth contacts", f.count);
    // Measured: see the walking session's test; the simulated draws miss
    // more (slow landings after long, turning swings).
    assert!(
        f.within * 100 >= 70 * f.count,
        "{}/{} ICs within 20 ms",
        f.within,
        f.count
    );
    assert!(
        f.median <= 0.015,
        "median IC error {:.1} ms",
        f.median * 1e3
    );
    assert!(all_false <= 2, "{all_false} false ICs");
}

/// CMU 131_03 is not a plain walk: high knee lifts (the ankle 50-60 cm up)
/// and stances of 0.1-0.3 s, too short for a rest, on the right leg. The
/// detector finds little there; it must not make junk of it.
#[test]
fn simulated_high_steps_give_no_junk_contacts() {
    if shared_data_dir().is_none() {
        skip_without_shared("../shared not found (set SKELFUSE_SHARED)");
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let Some(dir) = simulated_walk(tmp.path(), "131_03", 12) else {
        return;
    };
    let (_, _, false_ic, detected) = session_figures("sim 131_03/12", &dir);
    assert!(
        false_ic * 2 <= detected,
        "{false_ic} of {detected} ICs are not near a contact"
    );
}

/// The kick (CMU 11_01) has few, irregular steps; the detector must not
/// make junk of it: every IC it reports is near a true contact.
#[test]
fn kicking_session_gives_no_junk_contacts() {
    let Some(dir) = shared_session("kick_cmu11_01") else {
        return;
    };
    let mut legs_with_contacts = 0;
    for leg in legs(&dir) {
        let name = leg.gait.leg;
        let ic = errors(&leg.gait.events, GaitKind::InitialContact, &leg.contacts);
        figures(&format!("kick {name} IC"), &ic);
        let false_ic = false_events(&leg.gait.events, GaitKind::InitialContact, &leg.contacts);
        let detected = leg
            .gait
            .events
            .iter()
            .filter(|e| e.kind == GaitKind::InitialContact)
            .count();
        eprintln!("kick {name}: {detected} ICs, false {false_ic:.2?}");
        eprintln!("kick {name}: {:?}", leg.gait.summary);
        assert!(
            false_ic.len() * 2 <= detected,
            "kick {name}: {} of {detected} ICs are not near a contact",
            false_ic.len()
        );
        // A leg with true contacts but none detected says why.
        eprintln!("kick {name}: note {:?}", leg.gait.note);
        if detected == 0 && !leg.contacts.is_empty() {
            let note = leg.gait.note.as_deref().unwrap_or("");
            assert!(
                note.starts_with("no contact found: "),
                "kick {name}: {note:?}"
            );
        }
        assert_eq!(leg.gait.note.is_some(), detected == 0, "kick {name}");
        legs_with_contacts += usize::from(detected > 0);
    }
    // The truth has contacts on both feet: finding none anywhere is not
    // "no junk", it is no detector.
    assert!(legs_with_contacts >= 1, "no contact found on either leg");
}

/// Truth kicks: the local maxima of the truth skeleton's ankle speed above
/// `KICK_SPEED_M_S` within the motion, per foot column prefix.
const KICK_SPEED_M_S: f64 = 8.0;

fn truth_kicks(dir: &Path, foot: &str) -> Vec<f64> {
    let names = [0, 1, 2].map(|a| format!("{foot}_{}", ["x", "y", "z"][a]));
    let (time, p) = truth_columns(dir, &names.each_ref().map(|s| s.as_str()));
    let phase = motion_phase(dir);
    let speed: Vec<f64> = (0..time.len())
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(time.len() - 1));
            let d: f64 = p.iter().map(|c| (c[b] - c[a]).powi(2)).sum::<f64>().sqrt();
            d / (time[b] - time[a])
        })
        .collect();
    (1..time.len().saturating_sub(1))
        .filter(|&k| time[k] >= phase.0 && time[k] <= phase.1)
        .filter(|&k| {
            speed[k] >= KICK_SPEED_M_S && speed[k] >= speed[k - 1] && speed[k] > speed[k + 1]
        })
        .map(|k| time[k])
        .collect()
}

/// CMU 11_01 kicks a ball five times (the clip looped): each kick's ball
/// contact (the shank's rate peak) within 20 ms of the truth foot's speed
/// peak, where a kicked ball leaves the foot, and nothing else.
#[test]
fn kicking_session_ball_contacts_match_the_foot_speed_peaks() {
    use skelfuse::events::kicks::KickSettings;
    use skelfuse::pipeline::gait::ball_contact_rows;
    let Some(dir) = shared_session("kick_cmu11_01") else {
        return;
    };
    let session = read_session(&dir).expect("session");
    let output = fuse(&session, &FuseOptions::default(), &mut |_| {}).expect("fuse");
    let rows = ball_contact_rows(&session, &output, &KickSettings::default());
    for (foot, sensor) in [("right_foot", "RS"), ("left_foot", "LS")] {
        let truth = truth_kicks(&dir, foot);
        let found: Vec<f64> = rows
            .iter()
            .filter(|r| r.event.sensor == sensor)
            .map(|r| r.event.time_s)
            .collect();
        eprintln!("{sensor}: truth kicks {truth:.3?}, ball contacts {found:.3?}");
        assert_eq!(found.len(), truth.len(), "{sensor}");
        for (f, t) in found.iter().zip(&truth) {
            assert!((f - t).abs() <= 0.020, "{sensor}: {f:.3} vs {t:.3}");
        }
    }
}
