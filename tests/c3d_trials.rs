//! The C3D reader on real Vicon trials (`../shared/data/c3d`, see its
//! README): Plug-in Gait angles against Nexus's own CSV export of the same
//! trial, and on a CGM2.1 walk the gait events that the ankle joint centre's
//! height gives against the force plates' contacts.

use std::path::PathBuf;

use nalgebra::Vector3;
use skelfuse::mocap::c3d::{read_c3d, C3dTrial, ForcePlate};
use skelfuse::session::{shared_data_dir, skip_without_shared};

fn c3d_file(test: &str, name: &str) -> Option<PathBuf> {
    let path = shared_data_dir().map(|d| d.join("data/c3d").join(name));
    match path {
        Some(p) if p.is_file() => Some(p),
        _ => {
            skip_without_shared(&format!(
                "{test}: ../shared/data/c3d/{name} not found (set SKELFUSE_SHARED)"
            ));
            None
        }
    }
}

/// Half a unit of the last printed digit: the most a correctly rounded
/// print can differ from the value it prints.
fn printed_half_unit(text: &str) -> f64 {
    let (mantissa, exponent) = match text.find(['E', 'e']) {
        Some(i) => (&text[..i], text[i + 1..].parse::<i32>().unwrap()),
        None => (text, 0),
    };
    let decimals = mantissa.find('.').map_or(0, |i| mantissa.len() - i - 1) as i32;
    0.5 * 10f64.powi(exponent - decimals)
}

#[test]
fn plug_in_gait_angles_equal_the_nexus_csv() {
    let test = "plug_in_gait_angles_equal_the_nexus_csv";
    let (Some(c3d), Some(csv)) = (
        c3d_file(test, "Movement_trial.c3d"),
        c3d_file(test, "Movement_trial.csv"),
    ) else {
        return;
    };
    let trial = read_c3d(&c3d).unwrap();
    assert_eq!(trial.point_rate_hz, 120.0);
    assert_eq!(trial.frames(), 323);
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // Nexus "Model Outputs": title, rate, "Subject:Output" names over
    // their first column, component names, units, then one row per frame.
    assert!(lines[0].starts_with("Model Outputs"));
    assert_eq!(lines[1].split(',').next(), Some("120"));
    let names: Vec<&str> = lines[2].split(',').collect();
    let rows: Vec<Vec<&str>> = lines[5..]
        .iter()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), trial.frames());
    let angles = ["LKneeAngles", "RKneeAngles", "LElbowAngles", "RElbowAngles"];
    for label in angles {
        assert!(trial.angle_labels.iter().any(|l| l == label), "{label}");
        let col = names
            .iter()
            .position(|n| n.split(':').nth(1) == Some(label))
            .unwrap_or_else(|| panic!("{label} not in the CSV"));
        assert_eq!(lines[4].split(',').nth(col), Some("deg"));
        let ours = trial.point(label).unwrap();
        let (mut worst, mut worst_ratio) = (0.0f64, 0.0f64);
        for row in &rows {
            let frame: usize = row[0].parse().unwrap();
            let v = ours[frame - trial.first_frame];
            for k in 0..3 {
                let cell = row[col + k];
                let printed: f64 = cell.parse().unwrap();
                // The C3D holds f32: its own rounding comes on top of the
                // print's.
                let tol = printed_half_unit(cell) + printed.abs() * f64::from(f32::EPSILON);
                let diff = (v[k] - printed).abs();
                assert!(
                    diff <= tol,
                    "{label} frame {frame} axis {k}: C3D {} vs CSV {cell}",
                    v[k]
                );
                worst = worst.max(diff);
                worst_ratio = worst_ratio.max(diff / tol);
            }
        }
        eprintln!(
            "{label}: {} frames, max |C3D − CSV| {worst:.2e}° ({:.0}% of the print's precision)",
            rows.len(),
            100.0 * worst_ratio
        );
    }
}

/// A contact on a plate: first and last analog sample above the threshold.
#[derive(Debug)]
struct Contact {
    plate: usize,
    on: usize,
    off: usize,
    /// The contact runs into the start or end of the recording, so that
    /// edge is not an event.
    starts_in: bool,
    ends_in: bool,
}

const CONTACT_N: f64 = 20.0;

fn contacts(plates: &[ForcePlate]) -> Vec<Contact> {
    let mut out = Vec::new();
    for (plate, fp) in plates.iter().enumerate() {
        let n = fp.load_n.len();
        let mut i = 0;
        while i < n {
            if fp.load_n[i] <= CONTACT_N {
                i += 1;
                continue;
            }
            let on = i;
            while i < n && fp.load_n[i] > CONTACT_N {
                i += 1;
            }
            // Spikes shorter than 20 ms are noise, not a footstep.
            if (i - on) as f64 / fp.rate_hz >= 0.02 {
                out.push(Contact {
                    plate,
                    on,
                    off: i - 1,
                    starts_in: on == 0,
                    ends_in: i == n,
                });
            }
        }
    }
    out
}

/// Speed (mm/s) of a trajectory by central differences.
fn speed(p: &[Vector3<f64>], rate_hz: f64) -> Vec<f64> {
    (0..p.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(p.len() - 1));
            (p[b] - p[a]).norm() * rate_hz / (b - a) as f64
        })
        .collect()
}

/// An ankle stays this slow (mm/s) while its foot is on the ground.
const STILL_MM_S: f64 = 200.0;

/// The vertical axis: the stance positions of both ankles over the whole
/// walk spread least along it (the floor), while the trial moves forward
/// along the axis of largest spread. Also the sign that points up.
fn vertical_axis(trial: &C3dTrial, ankles: &[&[Vector3<f64>]]) -> (usize, f64) {
    let mut still: Vec<Vector3<f64>> = Vec::new();
    let mut moving: Vec<Vector3<f64>> = Vec::new();
    for p in ankles {
        for (q, s) in p.iter().zip(speed(p, trial.point_rate_hz)) {
            if s < STILL_MM_S {
                still.push(*q);
            } else {
                moving.push(*q);
            }
        }
    }
    let spread = |axis: usize| {
        let (lo, hi) = still
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
                (lo.min(q[axis]), hi.max(q[axis]))
            });
        hi - lo
    };
    let spreads = [spread(0), spread(1), spread(2)];
    let vertical = (0..3)
        .min_by(|&a, &b| spreads[a].total_cmp(&spreads[b]))
        .unwrap();
    let forward = (0..3)
        .max_by(|&a, &b| spreads[a].total_cmp(&spreads[b]))
        .unwrap();
    assert!(
        spreads[vertical] < 50.0 && spreads[forward] > 1000.0,
        "no clear floor / walking direction: stance spreads {spreads:?} mm"
    );
    let mean = |v: &[Vector3<f64>]| v.iter().map(|q| q[vertical]).sum::<f64>() / v.len() as f64;
    let up = if mean(&moving) > mean(&still) {
        1.0
    } else {
        -1.0
    };
    (vertical, up)
}

/// An ankle's stance by its height alone: the frames around a still
/// stretch's lowest point within 10 mm of it. `ic` is None when the stance
/// was already under way at the first frame, `fo` when it lasts to the end.
#[derive(Debug)]
struct AnkleStance {
    ic: Option<usize>,
    fo: Option<usize>,
    lowest: usize,
}

const WITHIN_MM: f64 = 10.0;

fn ankle_stances(p: &[Vector3<f64>], rate_hz: f64, axis: usize, up: f64) -> Vec<AnkleStance> {
    let h: Vec<f64> = p.iter().map(|q| q[axis] * up).collect();
    let still: Vec<bool> = speed(p, rate_hz).iter().map(|&s| s < STILL_MM_S).collect();
    let mut out: Vec<AnkleStance> = Vec::new();
    let mut i = 0;
    while i < h.len() {
        if !still[i] {
            i += 1;
            continue;
        }
        let start = i;
        while i < h.len() && still[i] {
            i += 1;
        }
        // A still stretch shorter than 50 ms is the foot turning at the top
        // of a swing or a marker glitch, not a stance.
        if (i - start) as f64 / rate_hz < 0.05 {
            continue;
        }
        let lowest = (start..i).min_by(|&a, &b| h[a].total_cmp(&h[b])).unwrap();
        if out.last().is_some_and(|s| s.lowest >= start) {
            continue;
        }
        let limit = h[lowest] + WITHIN_MM;
        let mut first = lowest;
        while first > 0 && h[first - 1] <= limit {
            first -= 1;
        }
        let mut last = lowest;
        while last + 1 < h.len() && h[last + 1] <= limit {
            last += 1;
        }
        out.push(AnkleStance {
            ic: (first > 0).then_some(first),
            fo: (last + 1 < h.len()).then_some(last),
            lowest,
        });
        i = i.max(last + 1);
    }
    out
}

#[test]
fn ankle_height_events_against_the_force_plates() {
    let Some(path) = c3d_file(
        "ankle_height_events_against_the_force_plates",
        "cgm21_walk.c3d",
    ) else {
        return;
    };
    let trial = read_c3d(&path).unwrap();
    assert_eq!(trial.point_rate_hz, 100.0);
    assert_eq!(trial.frames(), 221);
    assert_eq!(trial.force_plates.len(), 4);
    let plates = &trial.force_plates;
    for fp in plates {
        assert_eq!(fp.rate_hz, 2000.0);
        assert_eq!(fp.load_n.len(), 221 * 20);
    }
    let feet = [("left", "LAJC"), ("right", "RAJC")];
    let ajc: Vec<&[Vector3<f64>]> = feet.iter().map(|(_, l)| trial.point(l).unwrap()).collect();
    let (axis, up) = vertical_axis(&trial, &ajc);
    eprintln!("vertical axis {} (up {up:+})", ["x", "y", "z"][axis]);
    let stances: Vec<Vec<AnkleStance>> = ajc
        .iter()
        .map(|p| ankle_stances(p, trial.point_rate_hz, axis, up))
        .collect();
    for ((side, _), s) in feet.iter().zip(&stances) {
        eprintln!("{side} ankle stances (frames): {s:?}");
    }

    let ms = |t_s: f64| t_s * 1000.0;
    let contacts = contacts(plates);
    // (plate number, foot, ankle − force IC in ms, ankle − force FO in ms)
    let mut found: Vec<(usize, &str, Option<f64>, Option<f64>)> = Vec::new();
    for c in &contacts {
        let fp = &plates[c.plate];
        let (on_s, off_s) = (c.on as f64 / fp.rate_hz, c.off as f64 / fp.rate_hz);
        // The foot on the plate: the ankle that is still over the plate's
        // outline for most of the contact's frames.
        let frames = (on_s * trial.point_rate_hz).ceil() as usize
            ..=((off_s * trial.point_rate_hz).floor() as usize).min(trial.frames() - 1);
        let over: Vec<usize> = ajc
            .iter()
            .map(|p| {
                let sp = speed(p, trial.point_rate_hz);
                frames
                    .clone()
                    .filter(|&f| sp[f] < STILL_MM_S && fp.contains_xy(&p[f], 0.0))
                    .count()
            })
            .collect();
        let foot = if over[0] >= over[1] { 0 } else { 1 };
        eprintln!(
            "plate {}: contact {:.1}–{:.1} ms{}{}; ankle still over it: left {} right {} frames → {}",
            c.plate + 1,
            ms(on_s),
            ms(off_s),
            if c.starts_in {
                " (starts before the recording)"
            } else {
                ""
            },
            if c.ends_in { " (runs to the end)" } else { "" },
            over[0],
            over[1],
            feet[foot].0
        );
        assert_eq!(
            over[1 - foot],
            0,
            "plate {}: both ankles still over it",
            c.plate + 1
        );
        let stance = stances[foot]
            .iter()
            .find(|s| frames.contains(&s.lowest))
            .unwrap_or_else(|| panic!("plate {}: no ankle stance in the contact", c.plate + 1));
        let t = |f: usize| f as f64 / trial.point_rate_hz;
        let ic = match (c.starts_in, stance.ic) {
            (false, Some(ic)) => Some(ms(t(ic) - on_s)),
            _ => None,
        };
        let fo = match (c.ends_in, stance.fo) {
            (false, Some(fo)) => Some(ms(t(fo) - off_s)),
            _ => None,
        };
        eprintln!(
            "  IC: force {:.1} ms, ankle {:?} ms, ankle − force {ic:+.1?} ms; \
             FO: force {:.1} ms, ankle {:?} ms, ankle − force {fo:+.1?} ms",
            ms(on_s),
            stance.ic.map(|f| ms(t(f))),
            ms(off_s),
            stance.fo.map(|f| ms(t(f))),
        );
        found.push((c.plate + 1, feet[foot].0, ic, fo));
    }

    // Measured (100 Hz points, 2000 Hz plates, Fz > 20 N, ±10 mm of the
    // stance's lowest ankle height):
    //   plate 4, right: IC ankle 80 ms vs force 141 ms (−61 ms),
    //                   FO ankle 620 ms vs force 843 ms (−223 ms)
    //   plate 2, left:  IC 660 vs 704 ms (−44 ms), FO 1190 vs 1371 ms (−181 ms)
    //   plate 1, right: IC 1190 vs 1227 ms (−37 ms); the contact runs to the
    //                   end of the recording, and the left heel lands on the
    //                   same plate (left ankle IC 1770 ms, load 820 → 980 N
    //                   at 1840 ms) as the right heel rises (1780 ms), so
    //                   it has no foot-off of its own
    //   plate 3: no contact.
    // So on this trial the ankle-height IC is not within 30 ms of the force
    // IC: it comes 37–61 ms early on every contact. The ankle is within
    // 10 mm of its stance height already in terminal swing, while the foot
    // still moves forward at ~1.5 m/s. Part of the spread may be the
    // plates: the right heel marker (RHEE) is 10–16 mm behind the near edge
    // of plates 4 and 1 at landing, so the right heel may strike just off
    // them and their force IC come late; the left heel lands 5 mm inside
    // plate 2, the cleanest contact (−44 ms).
    // The ankle's foot-off (heel-off) comes 181–223 ms before the force's
    // (toe-off): the forefoot stays loaded long after the ankle rises.
    let summary: Vec<(usize, &str, bool, bool)> = found
        .iter()
        .map(|&(p, f, ic, fo)| (p, f, ic.is_some(), fo.is_some()))
        .collect();
    assert_eq!(
        summary,
        [
            (1, "right", true, false),
            (2, "left", true, true),
            (4, "right", true, true)
        ],
        "contacts (plate, foot, has IC, has FO)"
    );
    for &(plate, foot, ic, fo) in &found {
        if let Some(d) = ic {
            assert!(
                (-75.0..=-25.0).contains(&d),
                "plate {plate} {foot}: ankle IC {d:+.1} ms from the force IC, measured −37 to −61"
            );
        }
        if let Some(d) = fo {
            assert!(
                (-260.0..=-150.0).contains(&d),
                "plate {plate} {foot}: ankle FO {d:+.1} ms from the force FO, measured −181 to −223"
            );
        }
    }
}
