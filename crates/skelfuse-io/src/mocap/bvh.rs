//! Biovision Hierarchy (BVH) reader: text → [`MotionClip`] with every
//! joint's global position (metres) and orientation per frame.
//!
//! Format sources: M. Meredith & S. Maddock, "Motion Capture File Formats
//! Explained" (Univ. of Sheffield, 2001), §BVH; the CMU BVH conversions
//! (B. Hahne, cgspeed, 2008) that `/work/shared/data/mocap` ships.
//!
//! Conventions, all as in those sources:
//! * `OFFSET` is the joint's origin in its parent's frame; `End Site`s are
//!   kept as joints named `<parent>_end` (the simulator needs the tips of
//!   feet, hands and head), with the parent's orientation.
//! * Rotation channels compose in the order listed: `Zrotation Yrotation
//!   Xrotation` gives R = Rz·Ry·Rx, and `v_parent = T·R·v_child`; globally
//!   `R_world(j) = R_world(parent)·R(j)` and
//!   `p(j) = p(parent) + R_world(parent)·t(j)`.
//! * Position channels give the translation `t` in the parent frame and
//!   replace the `OFFSET` on the axes they name (exporters that put 6
//!   channels on every joint, e.g. LAFAN1, write the offset into them, and
//!   the root's `OFFSET` is zero in CMU files; Meredith & Maddock's "offset
//!   plus channels" for the root agrees whenever the offset is zero).
//! * Angles are degrees; the world is y up; one frame per line.
//!
//! The rest-pose joint positions (offsets only) give the height used for
//! [`Units::Detect`].

use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};

use crate::mocap::clip::MotionClip;
use crate::mocap::error::{
    axis_rotation, clip_token, finite, posed_clip, read_text, resolve_units, vertical_span,
};
pub use crate::mocap::error::{MocapError, Units};

/// Most channels a joint may declare (6 in practice); bounds allocation on
/// garbage input.
const MAX_CHANNELS_PER_JOINT: usize = 64;

/// Reads a BVH file, detecting its length unit.
pub fn read_bvh(path: impl AsRef<Path>) -> Result<MotionClip, MocapError> {
    read_bvh_with(path, Units::Detect)
}

/// Reads a BVH file with the given unit choice.
pub fn read_bvh_with(path: impl AsRef<Path>, units: Units) -> Result<MotionClip, MocapError> {
    let (name, text) = read_text(path.as_ref())?;
    parse_bvh(&text, &name, units)
}

/// Parses BVH text; `source_name` labels errors and [`MotionClip::source`].
pub fn parse_bvh(text: &str, source_name: &str, units: Units) -> Result<MotionClip, MocapError> {
    let lines: Vec<&str> = text.lines().collect();
    let motion_at = lines
        .iter()
        .position(|l| l.split_whitespace().next() == Some("MOTION"))
        .ok_or_else(|| MocapError::structure(source_name, "no MOTION section"))?;
    let tokens = tokenize(&lines[..motion_at]);
    let skeleton = Hierarchy::new(source_name, &tokens).parse()?;
    let motion = parse_motion(source_name, &lines, motion_at, skeleton.channel_count)?;
    let rest = skeleton.rest_positions();
    let units = resolve_units(source_name, units, vertical_span(&rest))?;
    Ok(posed_clip(
        source_name.to_string(),
        motion.frame_time_s,
        skeleton.joints.iter().map(|j| (j.name.as_str(), j.parent)),
        &motion.values,
        units,
        |frame, scale| skeleton.pose(frame, scale),
    ))
}

/// One BVH channel: a translation or rotation about axis 0 (x), 1, 2.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Channel {
    Position(usize),
    Rotation(usize),
}

impl Channel {
    fn parse(token: &str) -> Option<Self> {
        let lower = token.to_ascii_lowercase();
        let axis = match lower.as_bytes().first()? {
            b'x' => 0,
            b'y' => 1,
            b'z' => 2,
            _ => return None,
        };
        match &lower[1..] {
            "position" => Some(Channel::Position(axis)),
            "rotation" => Some(Channel::Rotation(axis)),
            _ => None,
        }
    }
}

#[derive(Debug, Clone)]
struct Joint {
    name: String,
    parent: Option<usize>,
    offset: Option<Vector3<f64>>,
    channels: Vec<Channel>,
    /// Index of this joint's first value in a frame line (the order of the
    /// CHANNELS lines in the file).
    first_channel: usize,
}

#[derive(Debug)]
struct Skeleton {
    joints: Vec<Joint>,
    channel_count: usize,
}

impl Skeleton {
    /// Joint positions with all channels zero: offsets summed down the tree.
    fn rest_positions(&self) -> Vec<Vector3<f64>> {
        let mut out: Vec<Vector3<f64>> = Vec::with_capacity(self.joints.len());
        for j in &self.joints {
            let base = j.parent.map_or_else(Vector3::zeros, |p| out[p]);
            out.push(base + j.offset.unwrap_or_else(Vector3::zeros));
        }
        out
    }

    /// Forward kinematics for one frame of channel values.
    fn pose(&self, values: &[f64], scale: f64) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>) {
        let n = self.joints.len();
        let mut positions: Vec<Vector3<f64>> = Vec::with_capacity(n);
        let mut rotations: Vec<UnitQuaternion<f64>> = Vec::with_capacity(n);
        for j in &self.joints {
            let vals = &values[j.first_channel..j.first_channel + j.channels.len()];
            let (t, r) = local_transform(j, vals);
            let (p0, r0) = match j.parent {
                Some(p) => (positions[p], rotations[p]),
                None => (Vector3::zeros(), UnitQuaternion::identity()),
            };
            positions.push(p0 + r0 * (t * scale));
            rotations.push(r0 * r);
        }
        (positions, rotations)
    }
}

/// A joint's translation and rotation in its parent's frame: position
/// channels override the offset axis by axis, rotations compose left to
/// right in channel order (R = R_c1·R_c2·R_c3).
fn local_transform(j: &Joint, vals: &[f64]) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let mut t = j.offset.unwrap_or_else(Vector3::zeros);
    let mut r = UnitQuaternion::identity();
    for (ch, &v) in j.channels.iter().zip(vals) {
        match *ch {
            Channel::Position(a) => t[a] = v,
            Channel::Rotation(a) => r *= axis_rotation(a, v.to_radians()),
        }
    }
    (t, r)
}

/// A whitespace-separated token with its 1-based line number.
type Token<'a> = (usize, &'a str);

fn tokenize<'a>(lines: &[&'a str]) -> Vec<Token<'a>> {
    lines
        .iter()
        .enumerate()
        .flat_map(|(i, l)| l.split_whitespace().map(move |t| (i + 1, t)))
        .collect()
}

/// Recursive-descent over the HIERARCHY tokens, with an explicit stack of
/// open joints so that deep or unbalanced garbage cannot overflow the call
/// stack.
struct Hierarchy<'a, 't> {
    file: &'a str,
    tokens: &'t [Token<'t>],
    at: usize,
    joints: Vec<Joint>,
    open: Vec<usize>,
    channel_count: usize,
}

impl<'a, 't> Hierarchy<'a, 't> {
    fn new(file: &'a str, tokens: &'t [Token<'t>]) -> Self {
        Hierarchy {
            file,
            tokens,
            at: 0,
            joints: Vec::new(),
            open: Vec::new(),
            channel_count: 0,
        }
    }

    fn parse(mut self) -> Result<Skeleton, MocapError> {
        self.expect("HIERARCHY")?;
        while let Some((line, word)) = self.next_opt() {
            self.statement(line, word)?;
        }
        if let Some(&j) = self.open.last() {
            return Err(self.error_at_end(format!(
                "joint '{}' is not closed before MOTION",
                self.joints[j].name
            )));
        }
        if self.joints.is_empty() {
            return Err(self.error_at_end("no ROOT joint".to_string()));
        }
        Ok(Skeleton {
            joints: self.joints,
            channel_count: self.channel_count,
        })
    }

    fn statement(&mut self, line: usize, word: &str) -> Result<(), MocapError> {
        match (word, self.open.last().copied()) {
            ("ROOT", None) => self.open_joint(None),
            ("JOINT", Some(p)) => self.open_joint(Some(p)),
            ("End", Some(p)) => self.end_site(p),
            ("OFFSET", Some(j)) => self.offset(line, j),
            ("CHANNELS", Some(j)) => self.channels(line, j),
            ("}", Some(j)) => self.close(line, j),
            _ => Err(self.unexpected(line, word)),
        }
    }

    fn open_joint(&mut self, parent: Option<usize>) -> Result<(), MocapError> {
        let (line, name) = self.next("a joint name")?;
        // A frame's values and the clip's joints are found by name: a
        // second joint of the same name would take the first one's place.
        if self.joints.iter().any(|j| j.name == name) {
            return Err(self.syntax(
                line,
                format!("joint name '{}' used twice", clip_token(name)),
            ));
        }
        self.expect("{")?;
        self.joints.push(Joint {
            name: name.to_string(),
            parent,
            offset: None,
            channels: Vec::new(),
            first_channel: self.channel_count,
        });
        self.open.push(self.joints.len() - 1);
        Ok(())
    }

    /// `End Site { OFFSET x y z }`: a channel-less joint named after its
    /// parent, unique even if a parent has several.
    fn end_site(&mut self, parent: usize) -> Result<(), MocapError> {
        if self.peek() == Some("Site") {
            self.at += 1;
        }
        let (line, _) = self.expect("{")?;
        let base = format!("{}_end", self.joints[parent].name);
        let mut name = base.clone();
        let mut k = 2;
        while self.joints.iter().any(|j| j.name == name) {
            name = format!("{base}{k}");
            k += 1;
        }
        self.joints.push(Joint {
            name,
            parent: Some(parent),
            offset: None,
            channels: Vec::new(),
            first_channel: self.channel_count,
        });
        let j = self.joints.len() - 1;
        let (l, w) = self.next("OFFSET")?;
        if w != "OFFSET" {
            return Err(self.unexpected(l, w));
        }
        self.offset(line, j)?;
        self.expect("}").map(|_| ())
    }

    fn offset(&mut self, line: usize, j: usize) -> Result<(), MocapError> {
        if self.joints[j].offset.is_some() {
            return Err(self.syntax(line, format!("second OFFSET for '{}'", self.joints[j].name)));
        }
        let mut v = Vector3::zeros();
        for k in 0..3 {
            v[k] = self.number()?;
        }
        self.joints[j].offset = Some(v);
        Ok(())
    }

    fn channels(&mut self, line: usize, j: usize) -> Result<(), MocapError> {
        if !self.joints[j].channels.is_empty() {
            return Err(self.syntax(
                line,
                format!("second CHANNELS for '{}'", self.joints[j].name),
            ));
        }
        // Frame lines hold the values in the order the CHANNELS lines come.
        self.joints[j].first_channel = self.channel_count;
        let (l, w) = self.next("a channel count")?;
        let n = w
            .parse::<usize>()
            .ok()
            .filter(|&n| n <= MAX_CHANNELS_PER_JOINT)
            .ok_or_else(|| self.syntax(l, format!("bad channel count '{}'", clip_token(w))))?;
        for _ in 0..n {
            let (l, w) = self.next("a channel name")?;
            let ch = Channel::parse(w).ok_or_else(|| {
                self.syntax(
                    l,
                    format!(
                        "unknown channel '{}' (want X/Y/Z + position/rotation)",
                        clip_token(w)
                    ),
                )
            })?;
            self.joints[j].channels.push(ch);
        }
        self.channel_count += n;
        Ok(())
    }

    fn close(&mut self, line: usize, j: usize) -> Result<(), MocapError> {
        if self.joints[j].offset.is_none() {
            return Err(self.syntax(
                line,
                format!("joint '{}' has no OFFSET", self.joints[j].name),
            ));
        }
        self.open.pop();
        Ok(())
    }

    fn peek(&self) -> Option<&'t str> {
        self.tokens.get(self.at).map(|&(_, w)| w)
    }

    fn next_opt(&mut self) -> Option<Token<'t>> {
        let t = self.tokens.get(self.at).copied();
        self.at += usize::from(t.is_some());
        t
    }

    fn next(&mut self, wanted: &str) -> Result<Token<'t>, MocapError> {
        self.next_opt().ok_or_else(|| {
            self.error_at_end(format!("expected {wanted}, found the end of HIERARCHY"))
        })
    }

    fn expect(&mut self, word: &str) -> Result<Token<'t>, MocapError> {
        let (line, w) = self.next(&format!("'{word}'"))?;
        if w == word {
            Ok((line, w))
        } else {
            Err(self.syntax(
                line,
                format!("expected '{word}', found '{}'", clip_token(w)),
            ))
        }
    }

    fn number(&mut self) -> Result<f64, MocapError> {
        let (line, w) = self.next("a number")?;
        finite(w).map_err(|m| self.syntax(line, m))
    }

    fn unexpected(&self, line: usize, word: &str) -> MocapError {
        self.syntax(
            line,
            format!("unexpected '{}' in HIERARCHY", clip_token(word)),
        )
    }

    fn syntax(&self, line: usize, message: String) -> MocapError {
        MocapError::syntax(self.file, line, message)
    }

    fn error_at_end(&self, message: String) -> MocapError {
        let line = self.tokens.last().map_or(1, |&(l, _)| l);
        self.syntax(line, message)
    }
}

struct Motion {
    frame_time_s: f64,
    values: Vec<Vec<f64>>,
}

/// The MOTION section: `Frames: n`, `Frame Time: t`, then n lines of
/// `channels` numbers each.
fn parse_motion(
    file: &str,
    lines: &[&str],
    motion_at: usize,
    channels: usize,
) -> Result<Motion, MocapError> {
    let mut rest = lines
        .iter()
        .enumerate()
        .skip(motion_at + 1)
        .map(|(i, l)| (i + 1, *l))
        .filter(|(_, l)| !l.trim().is_empty());
    let eof = lines.len().max(1);
    let (l, header) = rest
        .next()
        .ok_or_else(|| MocapError::syntax(file, eof, "expected 'Frames:' after MOTION"))?;
    let frames = header_value(file, l, header, "Frames:")?
        .parse::<usize>()
        .map_err(|_| MocapError::syntax(file, l, "'Frames:' needs a whole number"))?;
    let (l, header) = rest
        .next()
        .ok_or_else(|| MocapError::syntax(file, eof, "expected 'Frame Time:' after 'Frames:'"))?;
    let frame_time_s = finite(header_value(file, l, header, "Frame Time:")?)
        .map_err(|m| MocapError::syntax(file, l, m))?;
    if frame_time_s <= 0.0 {
        return Err(MocapError::syntax(file, l, "'Frame Time:' must be > 0"));
    }
    // The header count bounds nothing in garbage input; the lines do.
    let mut values = Vec::with_capacity(frames.min(lines.len()));
    for (line, text) in rest {
        values.push(frame_values(file, line, text, channels)?);
    }
    if values.len() != frames {
        return Err(MocapError::structure(
            file,
            format!("header says {frames} frames, found {}", values.len()),
        ));
    }
    Ok(Motion {
        frame_time_s,
        values,
    })
}

/// The text after `key` on a header line (`Frames: 994` → `994`).
fn header_value<'l>(
    file: &str,
    line: usize,
    text: &'l str,
    key: &str,
) -> Result<&'l str, MocapError> {
    let trimmed = text.trim();
    let rest = trimmed
        .strip_prefix(key)
        .ok_or_else(|| {
            MocapError::syntax(
                file,
                line,
                format!("expected '{key}', found '{}'", clip_token(trimmed)),
            )
        })?
        .trim();
    Ok(rest)
}

fn frame_values(
    file: &str,
    line: usize,
    text: &str,
    channels: usize,
) -> Result<Vec<f64>, MocapError> {
    let mut out = Vec::with_capacity(channels);
    for token in text.split_whitespace() {
        out.push(finite(token).map_err(|m| MocapError::syntax(file, line, m))?);
    }
    if out.len() != channels {
        return Err(MocapError::syntax(
            file,
            line,
            format!("expected {channels} numbers per frame, found {}", out.len()),
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const CHAIN: &str = "HIERARCHY
ROOT a
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT b
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 0 0 0 0 0 0
0 0 0 90 0 0 0 0 0
";

    #[test]
    fn chain_positions_and_end_site() {
        let c = parse_bvh(CHAIN, "chain.bvh", Units::MetresPerUnit(1.0)).unwrap();
        assert_eq!(c.joint_names, ["a", "b", "b_end"]);
        assert_eq!(c.parents, [None, Some(0), Some(1)]);
        assert_eq!(c.frames(), 2);
        assert_relative_eq!(c.positions[0][2], Vector3::new(1.0, 4.0, 3.0));
        // Root turned +90° about z: its +y child offset points to -x.
        assert_relative_eq!(
            c.positions[1][1],
            Vector3::new(-1.0, 0.0, 0.0),
            epsilon = 1e-12
        );
        assert_relative_eq!(
            c.positions[1][2],
            Vector3::new(-2.0, 0.0, 0.0),
            epsilon = 1e-12
        );
        assert_eq!(c.rotations[1][2], c.rotations[1][1]);
    }

    #[test]
    fn rest_span_drives_detection() {
        let c = parse_bvh(&CHAIN.replace(" 1 0\n", " 85 0\n"), "cm.bvh", Units::Detect).unwrap();
        assert_eq!(c.metres_per_unit, 0.01, "{}", c.unit_note);
    }

    #[test]
    fn frame_count_mismatch_is_an_error() {
        let e = parse_bvh(
            &CHAIN.replace("Frames: 2", "Frames: 3"),
            "x.bvh",
            Units::Detect,
        )
        .unwrap_err()
        .to_string();
        assert_eq!(e, "x.bvh: header says 3 frames, found 2");
    }

    #[test]
    fn a_joint_name_used_twice_is_an_error_naming_its_line() {
        let twice = CHAIN.replace("JOINT b", "JOINT a");
        let e = parse_bvh(&twice, "x.bvh", Units::Detect)
            .unwrap_err()
            .to_string();
        assert_eq!(e, "x.bvh line 6: joint name 'a' used twice");
    }

    #[test]
    fn channel_parse_is_case_insensitive_and_strict() {
        assert_eq!(Channel::parse("Xrotation"), Some(Channel::Rotation(0)));
        assert_eq!(Channel::parse("zPOSITION"), Some(Channel::Position(2)));
        assert_eq!(Channel::parse("Wrotation"), None);
        assert_eq!(Channel::parse("Xrot"), None);
        assert_eq!(Channel::parse(""), None);
    }
}
