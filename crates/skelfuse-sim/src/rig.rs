//! From a [`MotionClip`] to the simulator's body model ([`super::body`]):
//! which clip joints are the 15 NiTE joints, which clip rotations carry the
//! eleven bodies, the subject's dimensions, and one [`LocalPose`] per clip
//! frame.
//!
//! # Joint mapping
//!
//! The limbs are found by the joint *at the knee / elbow*, by name
//! (case-insensitive), then by the hierarchy: the hip (shoulder) is the
//! knee's (elbow's) parent and the ankle (wrist) is its first child.
//!
//! | role | CMU BVH (cgspeed) | CMU BVH (131_xx) | CMU ASF |
//! |---|---|---|---|
//! | knee | `LeftLeg` | `LeftKnee` | `lfemur` (bone end) |
//! | hip = parent | `LeftUpLeg` | `LeftHip` | `lhipjoint` |
//! | foot = child (ankle) | `LeftFoot` | `LeftAnkle` | `ltibia` |
//! | elbow | `LeftForeArm` | `LeftElbow` | `lhumerus` |
//! | shoulder = parent | `LeftArm` | `LeftShoulder` | `lclavicle` |
//! | hand = child (wrist) | `LeftHand` | `LeftWrist` | `lradius` |
//! | chest | common ancestor of the shoulders: `Spine1`, `Chest2`, `thorax` |||
//! | pelvis | common ancestor of the hips: `Hips`, `root` |||
//! | neck | where the neck leaves the chest: `Neck`, `lowerneck` (start), end of `thorax` |||
//! | head | middle of the `Head` bone (to its end site / from `upperneck`) |||
//! | torso | half-way (arc length) along the spine from the pelvis to the neck |||
//!
//! BVH joints sit at the start of their bone and rotate it; ASF joints (as
//! `mocap::asf_amc` reads them) sit at the END of their bone and rotate
//! it. Which one a clip follows is found from the data: the rotation that
//! keeps the thigh vector constant is the hip's (start) or the knee's (end).
//!
//! # Body frames
//!
//! A limb's frame is its carrier rotation (the clip joint that rotates the
//! bone) times a constant: x = the bone's mean direction in the carrier
//! frame, z = the distal joint's flexion axis (knee: thigh × shank, elbow:
//! upper arm × forearm, averaged over the frames where it bends), signed to
//! point medially. So x is exactly along the bone in every frame and z
//! follows the limb's own twist. Pelvis and chest: x down the trunk, z to
//! the back, from the hips / shoulders' left-right axis. Every constant is
//! a mean over all frames.

use nalgebra::{UnitQuaternion, Vector3};

use super::body::{
    forward, Dims, LocalPose, BODIES, CHEST, HEAD, LIMBS, L_FOREARM, L_SHANK, L_THIGH, L_UPPER_ARM,
    PELVIS, R_FOREARM, R_SHANK, R_THIGH, R_UPPER_ARM,
};
use super::signal::frame_from_xz;
use super::SimError;
use skelfuse_core::skeleton::Joint;
use skelfuse_io::mocap::clip::MotionClip;

/// Where the clip's joints sit on their bones.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Convention {
    /// At the bone's start, rotating it (BVH).
    BoneStart,
    /// At the bone's end, rotating it (ASF as read by `mocap::asf_amc`).
    BoneEnd,
}

/// The clip as the simulator's subject.
#[derive(Debug, Clone)]
pub struct ClipRig {
    /// The subject's dimensions measured from the clip.
    pub dims: Dims,
    /// One pose per clip frame (not filtered).
    pub frames: Vec<LocalPose>,
    /// Seconds between clip frames.
    pub frame_time_s: f64,
    /// Role → the clip joint(s) used for it, for the truth file.
    pub mapping: Vec<(String, String)>,
    /// Where the clip's joints sit on their bones.
    pub convention: Convention,
    /// The floor's height in the clip world, m (from the grounded ankles).
    pub floor_y: f64,
}

/// Height of the ankle joint centre above the floor when standing, m
/// (lateral malleolus height of adults, ~0.07-0.09 m).
pub const ANKLE_HEIGHT_M: f64 = 0.08;

struct Roles {
    root: usize,
    chest: usize,
    head: usize,
    /// [right, left] of (hip, knee, foot)
    legs: [(usize, usize, usize); 2],
    /// [right, left] of (shoulder, elbow, hand)
    arms: [(usize, usize, usize); 2],
}

fn find_name(clip: &MotionClip, candidates: &[String]) -> Option<usize> {
    candidates.iter().find_map(|c| {
        clip.joint_names
            .iter()
            .position(|n| n.eq_ignore_ascii_case(c))
    })
}

fn children(clip: &MotionClip, j: usize) -> Vec<usize> {
    (0..clip.parents.len())
        .filter(|&k| clip.parents[k] == Some(j))
        .collect()
}

fn ancestors(clip: &MotionClip, j: usize) -> Vec<usize> {
    let mut out = vec![j];
    let mut cur = j;
    while let Some(p) = clip.parents[cur] {
        out.push(p);
        cur = p;
        if out.len() > clip.parents.len() {
            break;
        }
    }
    out
}

fn common_ancestor(clip: &MotionClip, a: usize, b: usize) -> Option<usize> {
    let up_a = ancestors(clip, a);
    ancestors(clip, b).into_iter().find(|j| up_a.contains(j))
}

fn missing(clip: &MotionClip, role: &str, tried: &[String]) -> SimError {
    SimError::MissingJoint {
        clip: clip.source.clone(),
        role: role.to_string(),
        tried: tried.join(", "),
        available: clip.joint_names.join(", "),
    }
}

fn find_roles(clip: &MotionClip) -> Result<Roles, SimError> {
    let mut legs = [(0, 0, 0); 2];
    let mut arms = [(0, 0, 0); 2];
    for (i, (word, letter)) in [("right", "r"), ("left", "l")].into_iter().enumerate() {
        let knee_names: Vec<String> = [
            format!("{word}leg"),
            format!("{word}knee"),
            format!("{word}lowleg"),
            format!("{word}lowerleg"),
            format!("{word}shin"),
            format!("{word}_knee"),
            format!("{letter}knee"),
            format!("{letter}_knee"),
            format!("{letter}femur"),
        ]
        .into();
        let elbow_names: Vec<String> = [
            format!("{word}forearm"),
            format!("{word}elbow"),
            format!("{word}lowerarm"),
            format!("{word}lowarm"),
            format!("{word}_elbow"),
            format!("{letter}elbow"),
            format!("{letter}_elbow"),
            format!("{letter}humerus"),
        ]
        .into();
        let knee = find_name(clip, &knee_names)
            .ok_or_else(|| missing(clip, &format!("{word} knee"), &knee_names))?;
        let elbow = find_name(clip, &elbow_names)
            .ok_or_else(|| missing(clip, &format!("{word} elbow"), &elbow_names))?;
        let hip = clip.parents[knee].ok_or_else(|| {
            missing(
                clip,
                &format!("{word} hip (parent of the knee)"),
                &knee_names,
            )
        })?;
        let shoulder = clip.parents[elbow].ok_or_else(|| {
            missing(
                clip,
                &format!("{word} shoulder (parent of the elbow)"),
                &elbow_names,
            )
        })?;
        let foot = *children(clip, knee).first().ok_or_else(|| {
            missing(
                clip,
                &format!("{word} ankle (child of the knee)"),
                &knee_names,
            )
        })?;
        let hand = *children(clip, elbow).first().ok_or_else(|| {
            missing(
                clip,
                &format!("{word} wrist (child of the elbow)"),
                &elbow_names,
            )
        })?;
        legs[i] = (hip, knee, foot);
        arms[i] = (shoulder, elbow, hand);
    }
    let root = common_ancestor(clip, legs[0].0, legs[1].0)
        .ok_or_else(|| missing(clip, "pelvis (common ancestor of the hips)", &[]))?;
    let chest = common_ancestor(clip, arms[0].0, arms[1].0)
        .ok_or_else(|| missing(clip, "chest (common ancestor of the shoulders)", &[]))?;
    let head_names = vec!["head".to_string(), "skull".to_string()];
    let head = find_name(clip, &head_names).ok_or_else(|| missing(clip, "head", &head_names))?;
    if !ancestors(clip, head).contains(&chest) {
        return Err(missing(clip, "head (below the chest)", &head_names));
    }
    Ok(Roles {
        root,
        chest,
        head,
        legs,
        arms,
    })
}

fn check_clip(clip: &MotionClip) -> Result<(), SimError> {
    let bad = |why: String| SimError::BadClip {
        clip: clip.source.clone(),
        why,
    };
    let n = clip.joint_names.len();
    if clip.frames() < 2 {
        return Err(bad(format!("{} frames; at least 2 needed", clip.frames())));
    }
    if !(clip.frame_time_s.is_finite() && clip.frame_time_s > 0.0) {
        return Err(bad(format!("frame time {} s", clip.frame_time_s)));
    }
    if clip.parents.len() != n || clip.rotations.len() != clip.positions.len() {
        return Err(bad("joint, parent and frame counts disagree".into()));
    }
    for (f, (p, r)) in clip.positions.iter().zip(&clip.rotations).enumerate() {
        if p.len() != n || r.len() != n {
            return Err(bad(format!(
                "frame {f} has {} positions for {n} joints",
                p.len()
            )));
        }
        if p.iter().any(|v| !v.iter().all(|c| c.is_finite()))
            || r.iter().any(|q| !q.coords.iter().all(|c| c.is_finite()))
        {
            return Err(bad(format!("frame {f} has a value that is not finite")));
        }
    }
    Ok(())
}

/// Spread of `R_c^-1 (b - a)` over the frames, relative to the bone length:
/// 0 when `c`'s rotation carries the bone rigidly.
fn carrier_spread(clip: &MotionClip, c: usize, a: usize, b: usize) -> f64 {
    let locals: Vec<Vector3<f64>> = (0..clip.frames())
        .map(|f| clip.rotations[f][c].inverse() * (clip.positions[f][b] - clip.positions[f][a]))
        .collect();
    let mean = locals.iter().sum::<Vector3<f64>>() / locals.len() as f64;
    let len = mean.norm().max(1e-9);
    (locals
        .iter()
        .map(|v| (v - mean).norm_squared())
        .sum::<f64>()
        / locals.len() as f64)
        .sqrt()
        / len
}

/// Builds the subject from the clip.
pub fn rig_from_clip(clip: &MotionClip) -> Result<ClipRig, SimError> {
    check_clip(clip)?;
    let roles = find_roles(clip)?;
    let name = |j: usize| clip.joint_names[j].clone();

    // Which convention: does the hip joint or the knee joint carry the thigh?
    let (hip, knee, _) = roles.legs[0];
    let (sh, el, _) = roles.arms[1];
    let start_spread = carrier_spread(clip, hip, hip, knee) + carrier_spread(clip, sh, sh, el);
    let end_spread = carrier_spread(clip, knee, hip, knee) + carrier_spread(clip, el, sh, el);
    let convention = if end_spread < start_spread {
        Convention::BoneEnd
    } else {
        Convention::BoneStart
    };

    // The neck point and the spine path from the pelvis to it.
    let head_path = ancestors(clip, roles.head);
    let chest_at = head_path
        .iter()
        .position(|&j| j == roles.chest)
        .expect("checked in find_roles");
    let neck_joint = match convention {
        Convention::BoneStart if chest_at > 0 => head_path[chest_at - 1],
        _ => roles.chest,
    };
    let mut spine: Vec<usize> = ancestors(clip, neck_joint)
        .into_iter()
        .take_while(|&j| j != roles.root)
        .collect();
    spine.push(roles.root);
    spine.reverse();
    let head_base_top = match convention {
        Convention::BoneStart => (roles.head, children(clip, roles.head).first().copied()),
        Convention::BoneEnd => (
            clip.parents[roles.head].unwrap_or(roles.head),
            Some(roles.head),
        ),
    };
    let carrier = |prox: usize, dist: usize| match convention {
        Convention::BoneStart => prox,
        Convention::BoneEnd => dist,
    };

    let frames = clip.frames();
    // Per frame: the 15 joints of the clip.
    let points: Vec<[Vector3<f64>; Joint::COUNT]> = (0..frames)
        .map(|f| {
            let pos = &clip.positions[f];
            let mut j = [Vector3::zeros(); Joint::COUNT];
            for (side, (h, k, a)) in roles.legs.iter().enumerate() {
                let (jh, jk, ja) = match side {
                    0 => (Joint::RightHip, Joint::RightKnee, Joint::RightFoot),
                    _ => (Joint::LeftHip, Joint::LeftKnee, Joint::LeftFoot),
                };
                j[jh.index()] = pos[*h];
                j[jk.index()] = pos[*k];
                j[ja.index()] = pos[*a];
            }
            for (side, (s, e, w)) in roles.arms.iter().enumerate() {
                let (js, je, jw) = match side {
                    0 => (Joint::RightShoulder, Joint::RightElbow, Joint::RightHand),
                    _ => (Joint::LeftShoulder, Joint::LeftElbow, Joint::LeftHand),
                };
                j[js.index()] = pos[*s];
                j[je.index()] = pos[*e];
                j[jw.index()] = pos[*w];
            }
            let neck = pos[neck_joint];
            j[Joint::Neck.index()] = neck;
            let base = pos[head_base_top.0];
            j[Joint::Head.index()] = match head_base_top.1 {
                Some(top) if (pos[top] - base).norm() > 1e-6 => base + 0.5 * (pos[top] - base),
                _ => base + (base - neck).try_normalize(1e-9).unwrap_or(Vector3::y()) * 0.1,
            };
            j[Joint::Torso.index()] =
                along_path(&spine.iter().map(|&s| pos[s]).collect::<Vec<_>>(), 0.5);
            j
        })
        .collect();
    let at = |f: usize, joint: Joint| points[f][joint.index()];
    let root_pos = |f: usize| clip.positions[f][roles.root];
    let rot = |f: usize, j: usize| clip.rotations[f][j];
    let n = frames as f64;

    // Pelvis.
    let (mut up, mut left) = (Vector3::zeros(), Vector3::zeros());
    for f in 0..frames {
        let inv = rot(f, roles.root).inverse();
        let mid_hip = 0.5 * (at(f, Joint::RightHip) + at(f, Joint::LeftHip));
        up += inv * (at(f, Joint::Torso) - mid_hip);
        left += inv * (at(f, Joint::LeftHip) - at(f, Joint::RightHip));
    }
    let c_pelvis = frame_from_xz(-up, up.cross(&left)).ok_or_else(|| SimError::BadClip {
        clip: clip.source.clone(),
        why: "the hips and the spine are aligned: no pelvis frame".into(),
    })?;
    // Chest.
    let (mut up, mut left) = (Vector3::zeros(), Vector3::zeros());
    for f in 0..frames {
        let inv = rot(f, roles.chest).inverse();
        up += inv * (at(f, Joint::Neck) - at(f, Joint::Torso));
        left += inv * (at(f, Joint::LeftShoulder) - at(f, Joint::RightShoulder));
    }
    let c_chest = frame_from_xz(-up, up.cross(&left)).ok_or_else(|| SimError::BadClip {
        clip: clip.source.clone(),
        why: "the shoulders and the spine are aligned: no chest frame".into(),
    })?;
    // Head: its up from the neck, its back from the chest.
    let (mut up, mut back) = (Vector3::zeros(), Vector3::zeros());
    for f in 0..frames {
        let inv = rot(f, roles.head).inverse();
        up += inv * (at(f, Joint::Head) - at(f, Joint::Neck));
        back += inv * (rot(f, roles.chest) * c_chest * Vector3::z());
    }
    let c_head = frame_from_xz(-up, back).ok_or_else(|| SimError::BadClip {
        clip: clip.source.clone(),
        why: "no head frame".into(),
    })?;

    // Limbs.
    let limb_roles = |body: usize| -> (usize, usize, Joint, Joint) {
        let (r, l) = (&roles.legs, &roles.arms);
        match body {
            R_UPPER_ARM => (l[0].0, l[0].1, Joint::RightShoulder, Joint::RightElbow),
            L_UPPER_ARM => (l[1].0, l[1].1, Joint::LeftShoulder, Joint::LeftElbow),
            R_FOREARM => (l[0].1, l[0].2, Joint::RightElbow, Joint::RightHand),
            L_FOREARM => (l[1].1, l[1].2, Joint::LeftElbow, Joint::LeftHand),
            R_THIGH => (r[0].0, r[0].1, Joint::RightHip, Joint::RightKnee),
            L_THIGH => (r[1].0, r[1].1, Joint::LeftHip, Joint::LeftKnee),
            R_SHANK => (r[0].1, r[0].2, Joint::RightKnee, Joint::RightFoot),
            _ => (r[1].1, r[1].2, Joint::LeftKnee, Joint::LeftFoot),
        }
    };
    let mut c_limb = [UnitQuaternion::identity(); BODIES];
    let mut carriers = [0usize; BODIES];
    let mut lengths = [0.0; BODIES];
    for (body, _, _) in LIMBS {
        let (pj, dj, prox, dist) = limb_roles(body);
        let c = carrier(pj, dj);
        carriers[body] = c;
        // The flexion hinge: knee for thigh/shank, elbow for the arm.
        let (a, b, cjoint, sign) = match body {
            R_THIGH | R_SHANK => (Joint::RightHip, Joint::RightKnee, Joint::RightFoot, 1.0),
            L_THIGH | L_SHANK => (Joint::LeftHip, Joint::LeftKnee, Joint::LeftFoot, -1.0),
            R_UPPER_ARM | R_FOREARM => (
                Joint::RightShoulder,
                Joint::RightElbow,
                Joint::RightHand,
                -1.0,
            ),
            _ => (Joint::LeftShoulder, Joint::LeftElbow, Joint::LeftHand, 1.0),
        };
        let is_leg = matches!(body, R_THIGH | L_THIGH | R_SHANK | L_SHANK);
        let (mut x, mut axis, mut len, mut fallback) =
            (Vector3::zeros(), Vector3::zeros(), 0.0, Vector3::zeros());
        for f in 0..frames {
            let inv = rot(f, c).inverse();
            let bone = at(f, dist) - at(f, prox);
            x += inv * bone;
            len += bone.norm();
            let u = (at(f, b) - at(f, a))
                .try_normalize(1e-12)
                .unwrap_or_default();
            let w = (at(f, cjoint) - at(f, b))
                .try_normalize(1e-12)
                .unwrap_or_default();
            axis += inv * (u.cross(&w) * sign);
            // Fallback medial direction: toward the body's midline.
            let across = if is_leg {
                at(f, Joint::LeftHip) - at(f, Joint::RightHip)
            } else {
                at(f, Joint::LeftShoulder) - at(f, Joint::RightShoulder)
            };
            let medial = if matches!(body, R_THIGH | R_SHANK | R_UPPER_ARM | R_FOREARM) {
                across
            } else {
                -across
            };
            fallback += inv * medial;
        }
        lengths[body] = len / n;
        if lengths[body] < 0.05 {
            return Err(SimError::BadClip {
                clip: clip.source.clone(),
                why: format!(
                    "bone {}-{} is {:.3} m long",
                    name(pj),
                    name(dj),
                    lengths[body]
                ),
            });
        }
        // A mean bend below ~5 degrees leaves the hinge axis undefined.
        let x_dir = x.normalize();
        let axis_perp = axis - x_dir * x_dir.dot(&axis);
        let z_hint = if axis_perp.norm() / n > 0.08 {
            axis_perp
        } else {
            fallback
        };
        c_limb[body] = frame_from_xz(x, z_hint).ok_or_else(|| SimError::BadClip {
            clip: clip.source.clone(),
            why: format!("no frame for the {} bone", name(pj)),
        })?;
    }

    // Global rotations per frame, then the constant offsets.
    let globals: Vec<[UnitQuaternion<f64>; BODIES]> = (0..frames)
        .map(|f| {
            let mut g = [UnitQuaternion::identity(); BODIES];
            g[PELVIS] = rot(f, roles.root) * c_pelvis;
            g[CHEST] = rot(f, roles.chest) * c_chest;
            g[HEAD] = rot(f, roles.head) * c_head;
            for (body, _, _) in LIMBS {
                g[body] = rot(f, carriers[body]) * c_limb[body];
            }
            g
        })
        .collect();
    let mean_in = |body: usize, v: &dyn Fn(usize) -> Vector3<f64>| -> Vector3<f64> {
        (0..frames)
            .map(|f| globals[f][body].inverse() * v(f))
            .sum::<Vector3<f64>>()
            / n
    };
    let hips = [
        mean_in(PELVIS, &|f| at(f, Joint::RightHip) - root_pos(f)),
        mean_in(PELVIS, &|f| at(f, Joint::LeftHip) - root_pos(f)),
    ];
    let torso = mean_in(PELVIS, &|f| at(f, Joint::Torso) - root_pos(f));
    let neck = mean_in(CHEST, &|f| at(f, Joint::Neck) - at(f, Joint::Torso));
    let shoulders = [
        mean_in(CHEST, &|f| {
            at(f, Joint::RightShoulder) - at(f, Joint::Torso)
        }),
        mean_in(CHEST, &|f| at(f, Joint::LeftShoulder) - at(f, Joint::Torso)),
    ];
    let head = mean_in(HEAD, &|f| at(f, Joint::Head) - at(f, Joint::Neck));
    let dims = Dims {
        hips,
        torso,
        neck_length: (-neck.x).max(0.05),
        shoulders,
        head,
        lengths,
    };
    let poses: Vec<LocalPose> = (0..frames)
        .map(|f| LocalPose::from_globals(root_pos(f), &globals[f]))
        .collect();

    // The floor: grounded ankles (10th percentile of the lower ankle).
    let mut lowest: Vec<f64> = poses
        .iter()
        .map(|p| {
            let s = forward(&dims, p);
            s.joint(Joint::RightFoot).y.min(s.joint(Joint::LeftFoot).y)
        })
        .collect();
    lowest.sort_by(f64::total_cmp);
    let floor_y = lowest[lowest.len() / 10] - ANKLE_HEIGHT_M;

    let first = forward(&dims, &poses[0]);
    let stature = first.joint(Joint::Head).y - floor_y + 0.1;
    if !(1.0..=2.5).contains(&stature) {
        return Err(SimError::Units {
            clip: clip.source.clone(),
            stature_m: stature,
            metres_per_unit: clip.metres_per_unit,
        });
    }

    let mut mapping = vec![
        ("pelvis".to_string(), name(roles.root)),
        ("chest (torso segment)".to_string(), name(roles.chest)),
        (
            "torso joint".to_string(),
            format!(
                "half-way along {}",
                spine
                    .iter()
                    .map(|&j| name(j))
                    .collect::<Vec<_>>()
                    .join(" > ")
            ),
        ),
        ("neck".to_string(), name(neck_joint)),
        (
            "head".to_string(),
            match head_base_top.1 {
                Some(top) => format!("middle of {} .. {}", name(head_base_top.0), name(top)),
                None => format!("{} + 0.1 m", name(head_base_top.0)),
            },
        ),
    ];
    for (side, word) in ["right", "left"].iter().enumerate() {
        let (h, k, a) = roles.legs[side];
        let (s, e, w) = roles.arms[side];
        for (role, j) in [
            ("hip", h),
            ("knee", k),
            ("foot (ankle)", a),
            ("shoulder", s),
            ("elbow", e),
            ("hand (wrist)", w),
        ] {
            mapping.push((format!("{word} {role}"), name(j)));
        }
    }
    Ok(ClipRig {
        dims,
        frames: poses,
        frame_time_s: clip.frame_time_s,
        mapping,
        convention,
        floor_y,
    })
}

/// The point at `fraction` of the polyline's arc length.
fn along_path(points: &[Vector3<f64>], fraction: f64) -> Vector3<f64> {
    if points.len() < 2 {
        return points.first().copied().unwrap_or_default();
    }
    let total: f64 = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let mut left = total * fraction;
    for w in points.windows(2) {
        let seg = (w[1] - w[0]).norm();
        if left <= seg && seg > 0.0 {
            return w[0] + (w[1] - w[0]) * (left / seg);
        }
        left -= seg;
    }
    points[points.len() - 1]
}
