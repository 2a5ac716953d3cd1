//! BVH export: joint positions over time → a BVH animation (HIERARCHY with
//! fixed offsets, MOTION with one line of Euler angles per frame), so that
//! Blender, MotionBuilder and BVH viewers can play skelfuse's results.
//! [`crate::mocap::bvh`] is the reader; the two agree on every convention, and the
//! tests read every file written here back through it.
//!
//! This module owns:
//! * [`animate`]: any hierarchy of positions → [`BvhAnimation`] (offsets
//!   from a rest pose, per frame the root position and each joint's local
//!   rotation);
//! * [`fused_skeleton_bvh`]: the fused skeleton ([`skelfuse_core::skeleton::Pose`]s)
//!   in the hierarchy [`JOINT_TREE`], rest pose taken at the stand;
//! * [`write_bvh`]: the file, atomically.
//!
//! Conventions (those of [`crate::mocap::bvh`]):
//! * Offsets are the rest pose's bone vectors in the world frame: every
//!   rotation is the identity in the rest pose. The root's `OFFSET` is zero
//!   and its position channels carry its world position (the CMU files'
//!   convention, which every importer reads the same way).
//! * Rotation channels are `Zrotation Xrotation Yrotation`, R = Rz·Rx·Ry,
//!   degrees; `R_world(j) = R_world(parent)·R(j)`. ZXY rather than CMU's
//!   ZYX: with y up, the heading (a turn about y) is then the last angle
//!   and free, and the order's gimbal lock is at a 90° tilt about x, which
//!   a standing or walking subject's segments rarely reach; ZYX locks at
//!   ±90° heading, which every turn of a walk crosses.
//! * A joint's rotation takes its rest bones to the frame's bones: with
//!   one child bone the smallest rotation (swing) between the child bone
//!   as the parent's rotation carries it and the bone of the frame, so no
//!   twist accumulates; with several the least-squares rotation over them
//!   (Kabsch / Wahba, by SVD). The bone lengths come from the rest pose:
//!   a frame whose bones are longer or shorter is matched in direction.
//! * BVH has no gaps: a joint whose rotation the frame does not give (it or
//!   all its children unknown) keeps the previous frame's local rotation,
//!   the identity (the rest pose) before any; an unknown root keeps its
//!   previous position. [`BvhAnimation::held`] says which, and
//!   [`held_runs`] lists them for the sidecar `fused_bvh_filled.csv`.
//! * A leaf joint becomes an `End Site`, which carries no name in BVH (our
//!   reader calls it `<parent>_end`).
//! * One frame per sample on a uniform grid; a grid that is not uniform is
//!   resampled linearly at its median step (a joint is unknown at a new
//!   instant unless it is known on both sides).
//! * Euler angles are unwrapped frame to frame (±360° per channel, the same
//!   rotation) so that importers interpolating keys do not spin a joint.

use std::io::{self, Write};
use std::path::Path;

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::atomic::{write_atomically, WriteError};
use crate::results::filled_csv::FilledRun;
use crate::results::grid::{bracket, uniform_grid, GridError, UniformGrid};
use skelfuse_core::skeleton::{Joint, Pose, JOINT_TREE};

/// Why an animation could not be made.
#[derive(Debug, thiserror::Error)]
pub enum BvhExportError {
    /// The number of sample times differs from the number of poses.
    #[error("BVH export: {times} sample times for {frames} frames")]
    LengthMismatch {
        /// How many times were given.
        times: usize,
        /// How many poses were given.
        frames: usize,
    },
    /// Fewer than two samples (the count given): no frame time can be taken.
    #[error("BVH export: needs at least two samples for its frame time, got {0}")]
    TooFewFrames(usize),
    /// The sample times are not finite and increasing, first failing at the sample given (index from 0).
    #[error("BVH export: sample times must be finite and increasing (sample {0})")]
    BadTimes(usize),
    /// The joint names and parents do not form a BVH hierarchy (root first, parents before children, names as single tokens), or a frame's joint count differs; the message says how.
    #[error("BVH export: bad hierarchy: {0}")]
    Hierarchy(String),
    /// The rest pose lacks the named joint, so its BVH offset is unknown.
    #[error("BVH export: the rest pose lacks joint '{0}' (BVH offsets need every joint)")]
    IncompleteRest(String),
    /// No sample has every joint known, so there is no rest pose for the offsets.
    #[error(
        "BVH export: no sample has every joint known, so there is no rest pose for the offsets"
    )]
    NoCompletePose,
    /// The file could not be written atomically.
    #[error(transparent)]
    Write(#[from] WriteError),
}

/// A BVH animation in metres and seconds, ready to write.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhAnimation {
    /// Joint names; leaves are written as End Sites.
    pub names: Vec<String>,
    /// Each joint's parent; index 0 is the root, parents come first.
    pub parents: Vec<Option<usize>>,
    /// Each joint's origin in its parent's frame (the rest bone), metres;
    /// zero for the root.
    pub offsets_m: Vec<Vector3<f64>>,
    /// Time between frames, s (the BVH `Frame Time`).
    pub frame_time_s: f64,
    /// Time of the first frame on the input's clock.
    pub start_s: f64,
    /// Per frame: the root's world position, metres.
    pub root_m: Vec<Vector3<f64>>,
    /// Per frame, per joint: the local rotation (identity for leaves).
    pub local: Vec<Vec<UnitQuaternion<f64>>>,
    /// The input grid was not uniform and was resampled.
    pub resampled: bool,
    /// Per frame, per joint: the frame did not give the joint's rotation
    /// (or the root's position), so it was carried over (see the module).
    pub held: Vec<Vec<bool>>,
}

impl BvhAnimation {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.root_m.len()
    }

    fn children(&self, j: usize) -> impl Iterator<Item = usize> + '_ {
        self.parents
            .iter()
            .enumerate()
            .filter(move |(_, p)| **p == Some(j))
            .map(|(c, _)| c)
    }

    fn is_leaf(&self, j: usize) -> bool {
        self.children(j).next().is_none()
    }

    /// The joints in file order (depth first, children in index order).
    fn file_order(&self) -> Vec<usize> {
        let mut order = Vec::with_capacity(self.names.len());
        let mut stack = vec![0];
        while let Some(j) = stack.pop() {
            order.push(j);
            let kids: Vec<usize> = self.children(j).collect();
            stack.extend(kids.into_iter().rev());
        }
        order
    }
}

/// Metres per unit of `fused.bvh`: centimetres, the unit of most BVH files
/// (CMU's conversions, MotionBuilder's default), which Blender imports as
/// they are and our reader's unit detection recognises.
pub const FUSED_BVH_METRES_PER_UNIT: f64 = 0.01;

/// The fused skeleton as a BVH animation in [`JOINT_TREE`]. The rest
/// pose (the offsets) is the fused sample nearest `stand_s` with every
/// joint known: at the middle of the stand that is the calibrated
/// reference skeleton itself (fitted bones, stand prior), with the fused
/// skeleton's own bone lengths, which the Kinect's stand average
/// (`FuseOutput::reference`) does not have.
pub fn fused_skeleton_bvh(
    time_s: &[f64],
    poses: &[Pose],
    stand_s: f64,
) -> Result<BvhAnimation, BvhExportError> {
    let complete = |p: &Pose| p.joints.iter().all(|j| j.as_ref().is_some_and(finite));
    let rest = time_s
        .iter()
        .zip(poses)
        .filter(|(_, p)| complete(p))
        .min_by(|(a, _), (b, _)| (*a - stand_s).abs().total_cmp(&(*b - stand_s).abs()))
        .map(|(_, p)| p)
        .ok_or(BvhExportError::NoCompletePose)?;
    let index_of = |joint: Joint| JOINT_TREE.iter().position(|(j, _)| *j == joint);
    let names: Vec<String> = JOINT_TREE
        .iter()
        .map(|(j, _)| j.as_str().to_string())
        .collect();
    let parents: Vec<Option<usize>> = JOINT_TREE
        .iter()
        .map(|(_, p)| p.and_then(index_of))
        .collect();
    let in_order = |p: &Pose| -> Vec<Option<Vector3<f64>>> {
        JOINT_TREE.iter().map(|(j, _)| p.position(*j)).collect()
    };
    let frames: Vec<Vec<Option<Vector3<f64>>>> = poses.iter().map(in_order).collect();
    let rest: Vec<Vector3<f64>> = in_order(rest).into_iter().flatten().collect();
    animate(&names, &parents, &rest, time_s, &frames)
}

/// Offsets from `rest` (one position per joint) and, per sample of
/// `frames` (a position per joint, `None` where unknown), the root position
/// and the local rotations, as the module doc says.
pub fn animate(
    names: &[String],
    parents: &[Option<usize>],
    rest: &[Vector3<f64>],
    time_s: &[f64],
    frames: &[Vec<Option<Vector3<f64>>>],
) -> Result<BvhAnimation, BvhExportError> {
    check_hierarchy(names, parents)?;
    if let Some(j) = (0..names.len()).find(|&j| rest.get(j).is_none_or(|p| !finite(p))) {
        return Err(BvhExportError::IncompleteRest(names[j].clone()));
    }
    if time_s.len() != frames.len() {
        return Err(BvhExportError::LengthMismatch {
            times: time_s.len(),
            frames: frames.len(),
        });
    }
    if let Some(k) = frames.iter().position(|f| f.len() != names.len()) {
        return Err(BvhExportError::Hierarchy(format!(
            "frame {k} has {} joints, the hierarchy {}",
            frames[k].len(),
            names.len()
        )));
    }
    let UniformGrid { step, resample_to } = uniform_grid(time_s).map_err(|e| match e {
        GridError::TooFew(n) => BvhExportError::TooFewFrames(n),
        GridError::BadTime(k) => BvhExportError::BadTimes(k),
    })?;
    let resampled = resample_to.is_some();
    let frames = match &resample_to {
        Some(grid) => resample(time_s, frames, grid, step),
        None => frames
            .iter()
            .map(|f| f.iter().map(|p| p.filter(finite)).collect())
            .collect(),
    };
    let offsets_m: Vec<Vector3<f64>> = parents
        .iter()
        .enumerate()
        .map(|(j, p)| p.map_or_else(Vector3::zeros, |p| rest[j] - rest[p]))
        .collect();
    let children: Vec<Vec<usize>> = (0..names.len())
        .map(|j| {
            (0..names.len())
                .filter(|&c| parents[c] == Some(j))
                .collect()
        })
        .collect();
    let identity = UnitQuaternion::identity();
    let mut local = vec![identity; names.len()];
    let mut root = rest[0];
    let mut root_m = Vec::with_capacity(frames.len());
    let mut locals = Vec::with_capacity(frames.len());
    let mut held = Vec::with_capacity(frames.len());
    for frame in &frames {
        let mut global = vec![identity; names.len()];
        let mut kept = vec![false; names.len()];
        // Parents come first, so a parent's rotation is final here.
        for j in 0..names.len() {
            let parent = parents[j].map_or(identity, |p| global[p]);
            let pairs: Vec<(Vector3<f64>, Vector3<f64>)> = match frame[j] {
                Some(at) => children[j]
                    .iter()
                    .filter_map(|&c| Some((offsets_m[c], frame[c]? - at)))
                    .filter(|(_, now)| now.norm() > 0.0)
                    .collect(),
                None => Vec::new(),
            };
            match joint_rotation(&parent, &pairs) {
                Some(g) => local[j] = parent.inverse() * g,
                // A leaf has no rotation to give.
                None => kept[j] = !children[j].is_empty(),
            }
            global[j] = parent * local[j];
        }
        match frame[0] {
            Some(p) => root = p,
            None => kept[0] = true,
        }
        root_m.push(root);
        locals.push(local.clone());
        held.push(kept);
    }
    Ok(BvhAnimation {
        names: names.to_vec(),
        parents: parents.to_vec(),
        offsets_m,
        frame_time_s: step,
        start_s: time_s[0],
        root_m,
        local: locals,
        resampled,
        held,
    })
}

/// The runs of frames in which a joint was carried over, frames counted
/// from 0 as the MOTION lines.
pub fn held_runs(animation: &BvhAnimation) -> Vec<FilledRun> {
    let mut runs = Vec::new();
    for (j, name) in animation.names.iter().enumerate() {
        let mut start = None;
        for k in 0..=animation.held.len() {
            let held = animation.held.get(k).is_some_and(|h| h[j]);
            match (held, start) {
                (true, None) => start = Some(k),
                (false, Some(a)) => {
                    runs.push(FilledRun {
                        name: name.clone(),
                        first: a,
                        last: k - 1,
                    });
                    start = None;
                }
                _ => {}
            }
        }
    }
    runs
}

fn finite(p: &Vector3<f64>) -> bool {
    p.iter().all(|c| c.is_finite())
}

fn check_hierarchy(names: &[String], parents: &[Option<usize>]) -> Result<(), BvhExportError> {
    let bad = |m: String| Err(BvhExportError::Hierarchy(m));
    if names.is_empty() || names.len() != parents.len() {
        return bad(format!("{} names, {} parents", names.len(), parents.len()));
    }
    if parents[0].is_some() {
        return bad("joint 0 must be the root".into());
    }
    for (j, p) in parents.iter().enumerate().skip(1) {
        match p {
            Some(p) if *p < j => {}
            _ => return bad(format!("'{}' needs a parent listed before it", names[j])),
        }
    }
    if !parents.contains(&Some(0)) {
        return bad("the root has no child, so no bone to rotate".into());
    }
    // Names go into the file as single tokens.
    if let Some(n) = names
        .iter()
        .find(|n| n.is_empty() || n.contains(char::is_whitespace) || n.contains(['{', '}']))
    {
        return bad(format!("joint name '{n}' is not one BVH token"));
    }
    Ok(())
}

/// Linear interpolation of every joint onto `grid`; unknown where a
/// neighbour is.
fn resample(
    time_s: &[f64],
    frames: &[Vec<Option<Vector3<f64>>>],
    grid: &[f64],
    step: f64,
) -> Vec<Vec<Option<Vector3<f64>>>> {
    grid.iter()
        .map(|&t| {
            // The grid spans the samples: every instant has neighbours.
            let (lo, hi, w) =
                bracket(time_s, t, step).unwrap_or((time_s.len() - 1, time_s.len() - 1, 0.0));
            frames[lo]
                .iter()
                .zip(&frames[hi])
                .map(|(a, b)| {
                    let (a, b) = (a.filter(finite)?, b.filter(finite)?);
                    Some(a + (b - a) * w)
                })
                .collect()
        })
        .collect()
}

/// A joint's world rotation from its (rest bone, frame bone) pairs, given
/// its parent's world rotation; `None` when the frame gives none.
fn joint_rotation(
    parent: &UnitQuaternion<f64>,
    pairs: &[(Vector3<f64>, Vector3<f64>)],
) -> Option<UnitQuaternion<f64>> {
    match pairs {
        [] => None,
        [(rest, now)] => Some(swing(&(parent * rest), now) * parent),
        _ => kabsch(pairs).or_else(|| {
            let (rest, now) = pairs[0];
            Some(swing(&(parent * rest), &now) * parent)
        }),
    }
}

/// The smallest rotation taking direction `from` to direction `to`; for
/// opposite directions, a half turn about an axis perpendicular to both.
fn swing(from: &Vector3<f64>, to: &Vector3<f64>) -> UnitQuaternion<f64> {
    if let Some(q) = UnitQuaternion::rotation_between(from, to) {
        return q;
    }
    let other = if from.x.abs() < from.y.abs() {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let axis = nalgebra::Unit::new_normalize(from.cross(&other));
    UnitQuaternion::from_axis_angle(&axis, std::f64::consts::PI)
}

/// The rotation R minimising Σ |R·rest − now|² (Kabsch 1976), or `None`
/// when the bones are (nearly) collinear and leave a turn about them free.
fn kabsch(pairs: &[(Vector3<f64>, Vector3<f64>)]) -> Option<UnitQuaternion<f64>> {
    let covariance: Matrix3<f64> = pairs.iter().map(|(rest, now)| now * rest.transpose()).sum();
    let svd = covariance.svd(true, true);
    let s = svd.singular_values;
    let mut by_size = [0, 1, 2];
    by_size.sort_by(|&a, &b| s[b].total_cmp(&s[a]));
    // NaN bones fail this too, and fall back like collinear ones.
    let spans_a_plane = s[by_size[1]] > 1e-9 * s[by_size[0]];
    if !spans_a_plane {
        return None;
    }
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut d = Vector3::repeat(1.0);
    // A reflection is no rotation: flip the weakest direction instead.
    d[by_size[2]] = (u * v_t).determinant().signum();
    let r = u * Matrix3::from_diagonal(&d) * v_t;
    Some(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(r),
    ))
}

/// Writes `animation` to `path` atomically, lengths in units of
/// `metres_per_unit` metres.
pub fn write_bvh(
    path: &Path,
    animation: &BvhAnimation,
    metres_per_unit: f64,
) -> Result<(), WriteError> {
    write_atomically(path, |out| write_text(out, animation, metres_per_unit))
}

/// The BVH text of `animation` (what [`write_bvh`] writes).
pub fn write_text(
    out: &mut dyn Write,
    animation: &BvhAnimation,
    metres_per_unit: f64,
) -> io::Result<()> {
    let a = animation;
    let scale = 1.0 / metres_per_unit;
    writeln!(out, "HIERARCHY")?;
    // An explicit stack of open braces keeps deep hierarchies off the call
    // stack, as the reader does.
    let order = a.file_order();
    let depth = |mut j: usize| {
        let mut d = 0;
        while let Some(p) = a.parents[j] {
            d += 1;
            j = p;
        }
        d
    };
    let mut open: Vec<usize> = Vec::new();
    for &j in &order {
        let d = depth(j);
        while open.len() > d {
            open.pop();
            writeln!(out, "{}}}", "  ".repeat(open.len()))?;
        }
        let pad = "  ".repeat(d);
        let o = a.offsets_m[j] * scale;
        if a.is_leaf(j) {
            writeln!(out, "{pad}End Site")?;
            writeln!(out, "{pad}{{")?;
            writeln!(out, "{pad}  OFFSET {:.6} {:.6} {:.6}", o.x, o.y, o.z)?;
            writeln!(out, "{pad}}}")?;
            continue;
        }
        let kind = if d == 0 { "ROOT" } else { "JOINT" };
        writeln!(out, "{pad}{kind} {}", a.names[j])?;
        writeln!(out, "{pad}{{")?;
        writeln!(out, "{pad}  OFFSET {:.6} {:.6} {:.6}", o.x, o.y, o.z)?;
        if d == 0 {
            writeln!(
                out,
                "{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
            )?;
        } else {
            writeln!(out, "{pad}  CHANNELS 3 Zrotation Xrotation Yrotation")?;
        }
        open.push(j);
    }
    while !open.is_empty() {
        open.pop();
        writeln!(out, "{}}}", "  ".repeat(open.len()))?;
    }
    writeln!(out, "MOTION")?;
    writeln!(out, "Frames: {}", a.frames())?;
    writeln!(out, "Frame Time: {}", a.frame_time_s)?;
    let rotating: Vec<usize> = order.iter().copied().filter(|&j| !a.is_leaf(j)).collect();
    let mut previous: Vec<[f64; 3]> = vec![[0.0; 3]; a.names.len()];
    let mut line = String::new();
    for (root, local) in a.root_m.iter().zip(&a.local) {
        line.clear();
        let r = root * scale;
        line.push_str(&format!("{:.6} {:.6} {:.6}", r.x, r.y, r.z));
        for &j in &rotating {
            let zxy = unwrapped(zxy_degrees(&local[j]), previous[j]);
            previous[j] = zxy;
            for v in zxy {
                line.push_str(&format!(" {v:.6}"));
            }
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}

/// The `Zrotation Xrotation Yrotation` angles (z, x, y), degrees, of
/// R = Rz(z)·Rx(x)·Ry(y). Multiplied out, R's bottom row is
/// (−cos x·sin y, sin x, cos x·cos y) and its middle column
/// (−sin z·cos x, cos z·cos x, sin x); at the lock (cos x = 0) only z + y
/// or z − y is defined, and y is taken as 0.
fn zxy_degrees(q: &UnitQuaternion<f64>) -> [f64; 3] {
    let m = q.to_rotation_matrix().into_inner();
    let sin_x = m[(2, 1)].clamp(-1.0, 1.0);
    let x = sin_x.asin();
    let (z, y) = if sin_x.abs() < 1.0 - 1e-12 {
        ((-m[(0, 1)]).atan2(m[(1, 1)]), (-m[(2, 0)]).atan2(m[(2, 2)]))
    } else {
        (m[(1, 0)].atan2(m[(0, 0)]), 0.0)
    };
    [z.to_degrees(), x.to_degrees(), y.to_degrees()]
}

/// Each angle moved by whole turns to lie nearest the previous frame's.
fn unwrapped(angles: [f64; 3], previous: [f64; 3]) -> [f64; 3] {
    let mut out = angles;
    for (a, p) in out.iter_mut().zip(previous) {
        *a += 360.0 * ((p - *a) / 360.0).round();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mocap::bvh::{parse_bvh, Units};
    use approx::assert_relative_eq;

    fn text(a: &BvhAnimation, m: f64) -> String {
        let mut out = Vec::new();
        write_text(&mut out, a, m).unwrap();
        String::from_utf8(out).unwrap()
    }

    fn names(n: &[&str]) -> Vec<String> {
        n.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn zxy_angles_compose_as_the_reader_does() {
        let lock = std::f64::consts::FRAC_PI_2;
        for (roll, pitch, yaw) in [(0.3, -0.7, 2.1), (-2.9, 1.4, -3.0), (lock, 0.4, 0.0)] {
            let q = UnitQuaternion::from_euler_angles(roll, pitch, yaw);
            let [z, x, y] = zxy_degrees(&q);
            let back = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), z.to_radians())
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), x.to_radians())
                * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), y.to_radians());
            assert!(back.angle_to(&q) < 1e-7, "{roll} {pitch} {yaw}");
        }
        let at_lock = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), lock)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.5);
        let [z, x, y] = zxy_degrees(&at_lock);
        let back = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), z.to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), x.to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), y.to_radians());
        assert!(back.angle_to(&at_lock) < 1e-7);
    }

    #[test]
    fn kabsch_recovers_a_rotation_and_refuses_collinear_bones() {
        let r = UnitQuaternion::from_euler_angles(0.4, 1.2, -2.5);
        let rest = [Vector3::new(0.0, 1.0, 0.0), Vector3::new(0.3, -0.5, 0.1)];
        let pairs: Vec<_> = rest.iter().map(|v| (*v, r * v)).collect();
        assert!(kabsch(&pairs).unwrap().angle_to(&r) < 1e-12);
        let line = [(Vector3::y(), Vector3::x()), (-Vector3::y(), -Vector3::x())];
        assert!(kabsch(&line).is_none());
    }

    #[test]
    fn swing_handles_opposite_directions() {
        let q = swing(&Vector3::y(), &-Vector3::y());
        assert_relative_eq!(q * Vector3::y(), -Vector3::y(), epsilon = 1e-12);
    }

    #[test]
    fn an_unknown_joint_keeps_the_previous_rotation() {
        let n = names(&["a", "b", "c"]);
        let parents = [None, Some(0), Some(1)];
        let rest = [Vector3::zeros(), Vector3::y(), Vector3::new(0.0, 2.0, 0.0)];
        let bent = vec![
            Some(rest[0]),
            Some(rest[1]),
            Some(Vector3::new(1.0, 1.0, 0.0)),
        ];
        let lost = vec![Some(rest[0]), Some(rest[1]), None];
        let frames = vec![bent.clone(), lost, bent];
        let a = animate(&n, &parents, &rest, &[0.0, 0.1, 0.2], &frames).unwrap();
        assert!(a.local[1][1].angle() > 1.0);
        assert_eq!(a.local[1][1], a.local[0][1]);
        assert_eq!(a.local[2][1], a.local[0][1]);
        assert_eq!(a.held[1], [false, true, false]);
        assert_eq!(
            held_runs(&a),
            [FilledRun {
                name: "b".into(),
                first: 1,
                last: 1
            }]
        );
    }

    #[test]
    fn an_uneven_grid_is_resampled_at_its_median_step() {
        let n = names(&["a", "b"]);
        let parents = [None, Some(0)];
        let rest = [Vector3::zeros(), Vector3::y()];
        let times = [0.0, 0.1, 0.2, 0.35, 0.4];
        let frames: Vec<_> = times
            .iter()
            .map(|&t| {
                vec![
                    Some(Vector3::new(t, 0.0, 0.0)),
                    Some(Vector3::new(t, 1.0, 0.0)),
                ]
            })
            .collect();
        let a = animate(&n, &parents, &rest, &times, &frames).unwrap();
        assert!(a.resampled);
        assert_relative_eq!(a.frame_time_s, 0.1, epsilon = 1e-12);
        assert_eq!(a.frames(), 5);
        assert_relative_eq!(a.root_m[3].x, 0.3, epsilon = 1e-12);
        let c = parse_bvh(&text(&a, 0.01), "r.bvh", Units::MetresPerUnit(0.01)).unwrap();
        assert_relative_eq!(c.frame_time_s, 0.1, epsilon = 1e-12);
    }

    #[test]
    fn bad_input_is_refused() {
        let n = names(&["a", "b"]);
        let rest = [Vector3::zeros(), Vector3::y()];
        let f = vec![vec![Some(Vector3::zeros()), Some(Vector3::y())]; 2];
        let e = |r: Result<BvhAnimation, BvhExportError>| r.unwrap_err().to_string();
        assert!(e(animate(&n, &[None, Some(0)], &rest, &[0.0], &f[..1])).contains("two"));
        assert!(e(animate(&n, &[None, Some(0)], &rest, &[0.1, 0.1], &f)).contains("increasing"));
        assert!(e(animate(&n, &[Some(1), None], &rest, &[0.0, 0.1], &f)).contains("root"));
        assert!(e(animate(&n, &[None, Some(0)], &rest[..1], &[0.0, 0.1], &f)).contains("'b'"));
        assert!(e(animate(
            &names(&["a", "b c"]),
            &[None, Some(0)],
            &rest,
            &[0.0, 0.1],
            &f
        ))
        .contains("token"));
    }
}
