//! Acclaim ASF (skeleton) + AMC (motion) reader: the original format of the
//! CMU Graphics Lab Motion Capture Database, turned into a [`MotionClip`].
//!
//! Format sources: M. Schafer, "Acclaim Skeleton File Definition V1.10"
//! (1994); CMU's "Acclaim Format – ASF line Details"
//! (graphics.cs.cmu.edu/nsp/course/cs229/info/ACCLAIMdef.html: the root
//! `order` is both the AMC column order and the sequence of rotations about
//! fixed axes); J. Lander's ASF/AMC notes
//! (research.cs.wisc.edu/graphics/Courses/cs-838-1999/Jeff/ASF-AMC.html);
//! the CMU mocapPlayer (mocap.cs.cmu.edu/tools.php: `skeleton.cpp`,
//! `computeRotationParentChild`, `rotateBoneDirToLocalCoordSystem`) and
//! Y. Zhou's AMCParser (github.com/CalciferZh/AMCParser, `Joint.set_motion`).
//! They agree on the forward kinematics used here (column vectors):
//!
//! * a bone's `axis ax ay az XYZ` gives C = Rz(az)·Ry(ay)·Rx(ax): the bone's
//!   local frame in the world at rest (letters = order of application);
//! * its AMC values, in `dof` order, give M = … ·R₂·R₁ (first listed applied
//!   first, about the fixed axes of C; `rx ry rz` → M = Rz·Ry·Rx, which is
//!   what mocapPlayer hard-wires and all CMU files list);
//! * the bone's rest-aligned global rotation is
//!   `G = G_parent · C · M · C⁻¹` (AMCParser's `parent.matrix·C·M·Cinv`;
//!   the row-vector `L = Cinv·M·C·B` of the Acclaim text), and its end is
//!   `end = end_parent + G · direction · length`, `direction` being given in
//!   world axes at rest;
//! * the root has `G = R(orientation) · M(order)` and sits at
//!   `position + (TX, TY, TZ)`; its `order` lists the AMC root channels.
//!
//! Joints of the clip are `root` and the ASF bones in hierarchy order, each
//! at its bone's END (so `ltibia` is the ankle, `head` the top of the head).
//! Rotations are `G`, which is the identity in the ASF rest pose — the same
//! convention as BVH joints, whose rotations the CMU BVH conversions write as
//! exactly this `C·M·C⁻¹`. Translation dofs (`tx ty tz`) of a bone move its
//! end in its posed local frame `G·C`; `l` stretches it along `direction`.
//!
//! Lengths: `:units length L` means one file unit is 1/L inch (CMU FAQ:
//! metres = units · (1/0.45) · 0.0254), angles follow `:units angle` in the
//! ASF and `:DEGREES`/`:RADIANS` in the AMC. AMC files carry no frame rate;
//! CMU captured at 120 Hz.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};

use crate::mocap::clip::MotionClip;
use crate::mocap::error::{
    axis_rotation, checked_scale, clip_token, finite, posed_clip, read_text, resolve_units,
    span_words, vertical_span,
};
pub use crate::mocap::error::{MocapError, Units};

/// Seconds per frame of the CMU database (120 Hz), the default for AMC.
pub const CMU_FRAME_TIME_S: f64 = 1.0 / 120.0;

/// One degree of freedom of a bone or of the root.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dof {
    /// Translation along axis 0 (x), 1, 2.
    Translation(usize),
    /// Rotation about axis 0 (x), 1, 2.
    Rotation(usize),
    /// Change of bone length (`l`).
    Length,
}

impl Dof {
    fn parse(token: &str) -> Option<Self> {
        match token.to_ascii_lowercase().as_str() {
            "tx" => Some(Dof::Translation(0)),
            "ty" => Some(Dof::Translation(1)),
            "tz" => Some(Dof::Translation(2)),
            "rx" => Some(Dof::Rotation(0)),
            "ry" => Some(Dof::Rotation(1)),
            "rz" => Some(Dof::Rotation(2)),
            "l" => Some(Dof::Length),
            _ => None,
        }
    }
}

/// A joint of an ASF skeleton: `root` or a bone.
#[derive(Debug, Clone, PartialEq)]
pub struct AsfJoint {
    /// The joint's name as the file gives it (`root` or the bone's `name`).
    pub name: String,
    /// Index into [`AsfSkeleton::joints`]; `None` for the root.
    pub parent: Option<usize>,
    /// Rest direction in world axes (zero for the root), file units per
    /// unit length.
    pub direction: Vector3<f64>,
    /// File units (zero for the root).
    pub length: f64,
    /// C, the bone's local frame at rest; the root's `orientation`.
    pub axis: UnitQuaternion<f64>,
    /// The AMC values' meaning, in file order (the root's `order`).
    pub dof: Vec<Dof>,
}

/// A parsed ASF file.
#[derive(Debug, Clone, PartialEq)]
pub struct AsfSkeleton {
    /// The file read, as given, for messages.
    pub source: String,
    /// `:units length`, when given.
    pub length_unit: Option<f64>,
    /// Whether `:units angle` is degrees (the default).
    pub degrees: bool,
    /// `:root position`, file units.
    pub root_position: Vector3<f64>,
    /// `root` first, then the bones, parents before children.
    pub joints: Vec<AsfJoint>,
}

/// A parsed AMC file, aligned with the [`AsfSkeleton`] it was read against.
#[derive(Debug, Clone, PartialEq)]
pub struct AmcMotion {
    /// The file read, as given, for messages.
    pub source: String,
    /// The frame numbers as written (CMU starts at 1).
    pub frame_numbers: Vec<i64>,
    /// Per frame, per skeleton joint, the values in `dof` order; rotations
    /// already in radians, translations in file units. Bones a frame omits
    /// are zero.
    pub values: Vec<Vec<Vec<f64>>>,
}

/// Reads a CMU-style ASF + AMC pair: units from `:units length`, 120 Hz.
pub fn read_asf_amc(
    asf_path: impl AsRef<Path>,
    amc_path: impl AsRef<Path>,
) -> Result<MotionClip, MocapError> {
    read_asf_amc_with(asf_path, amc_path, Units::Detect, CMU_FRAME_TIME_S)
}

/// Reads an ASF + AMC pair with the given unit choice and frame period.
pub fn read_asf_amc_with(
    asf_path: impl AsRef<Path>,
    amc_path: impl AsRef<Path>,
    units: Units,
    frame_time_s: f64,
) -> Result<MotionClip, MocapError> {
    let (asf_name, asf_text) = read_text(asf_path.as_ref())?;
    let (amc_name, amc_text) = read_text(amc_path.as_ref())?;
    let skeleton = parse_asf(&asf_text, &asf_name)?;
    let motion = parse_amc(&amc_text, &amc_name, &skeleton)?;
    asf_amc_clip(&skeleton, &motion, units, frame_time_s)
}

/// Poses `skeleton` with every frame of `motion`.
pub fn asf_amc_clip(
    skeleton: &AsfSkeleton,
    motion: &AmcMotion,
    units: Units,
    frame_time_s: f64,
) -> Result<MotionClip, MocapError> {
    let source = format!("{} + {}", skeleton.source, motion.source);
    if !(frame_time_s.is_finite() && frame_time_s > 0.0) {
        return Err(MocapError::structure(
            &source,
            format!("frame time must be finite and > 0, got {frame_time_s}"),
        ));
    }
    let units = skeleton.units(units)?;
    Ok(posed_clip(
        source,
        frame_time_s,
        skeleton.joints.iter().map(|j| (j.name.as_str(), j.parent)),
        &motion.values,
        units,
        |frame, scale| skeleton.pose(frame, scale),
    ))
}

impl AsfSkeleton {
    /// Bone ends with every dof zero, file units.
    pub fn rest_positions(&self) -> Vec<Vector3<f64>> {
        let zeros: Vec<Vec<f64>> = self.joints.iter().map(|j| vec![0.0; j.dof.len()]).collect();
        self.pose(&zeros, 1.0).0
    }

    /// The metres per unit for `units`, and how it was decided.
    fn units(&self, units: Units) -> Result<(f64, String), MocapError> {
        let span = vertical_span(&self.rest_positions());
        match (units, self.length_unit) {
            (Units::Detect, Some(l)) => {
                let m = checked_scale(&self.source, 0.0254 / l)?;
                let note = format!(
                    "from ASF ':units length {l}' (1 unit = 1/{l} inch = {m:.6} m); {}",
                    span_words(span * m)
                );
                Ok((m, note))
            }
            _ => resolve_units(&self.source, units, span),
        }
    }

    /// Forward kinematics (see the module doc) for one frame: per joint,
    /// the bone end (metres, via `scale`) and `G`.
    fn pose(
        &self,
        frame: &[Vec<f64>],
        scale: f64,
    ) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>) {
        let n = self.joints.len();
        let mut positions: Vec<Vector3<f64>> = Vec::with_capacity(n);
        let mut rotations: Vec<UnitQuaternion<f64>> = Vec::with_capacity(n);
        for (joint, vals) in self.joints.iter().zip(frame) {
            let d = DofValues::of(&joint.dof, vals);
            let (p, g) = match joint.parent {
                None => (
                    (self.root_position + d.translation) * scale,
                    joint.axis * d.rotation,
                ),
                Some(parent) => {
                    let c = joint.axis;
                    let g = rotations[parent] * c * d.rotation * c.inverse();
                    let bone = joint.direction * (joint.length + d.stretch);
                    let shift = g * c * d.translation;
                    (positions[parent] + (g * bone + shift) * scale, g)
                }
            };
            positions.push(p);
            rotations.push(g);
        }
        (positions, rotations)
    }
}

/// A joint's AMC values gathered by kind.
struct DofValues {
    rotation: UnitQuaternion<f64>,
    translation: Vector3<f64>,
    stretch: f64,
}

impl DofValues {
    /// Rotations compose so that the first listed is applied first
    /// (`rx ry rz` → Rz·Ry·Rx), as in mocapPlayer and the Acclaim text.
    fn of(dof: &[Dof], vals: &[f64]) -> Self {
        let mut out = DofValues {
            rotation: UnitQuaternion::identity(),
            translation: Vector3::zeros(),
            stretch: 0.0,
        };
        for (d, &v) in dof.iter().zip(vals) {
            match *d {
                Dof::Rotation(a) => out.rotation = axis_rotation(a, v) * out.rotation,
                Dof::Translation(a) => out.translation[a] = v,
                Dof::Length => out.stretch = v,
            }
        }
        out
    }
}

/// The rotation of Euler angles `xyz` (radians, by axis) applied in `order`
/// (axis indices, first applied first): for XYZ, Rz·Ry·Rx.
fn euler(xyz: Vector3<f64>, order: [usize; 3]) -> UnitQuaternion<f64> {
    order.iter().fold(UnitQuaternion::identity(), |acc, &a| {
        axis_rotation(a, xyz[a]) * acc
    })
}

/// `XYZ`-style order letters → axis indices; each axis exactly once.
fn axis_order(token: &str) -> Option<[usize; 3]> {
    let mut out = [0; 3];
    let mut seen = [false; 3];
    let bytes = token.as_bytes();
    if bytes.len() != 3 {
        return None;
    }
    for (slot, b) in out.iter_mut().zip(bytes) {
        let a = match b.to_ascii_uppercase() {
            b'X' => 0,
            b'Y' => 1,
            b'Z' => 2,
            _ => return None,
        };
        if seen[a] {
            return None;
        }
        seen[a] = true;
        *slot = a;
    }
    Some(out)
}

/// The significant lines of a text: 1-based number and tokens, skipping
/// blanks and `#` comments. Commas separate like spaces (Acclaim allows them).
fn significant_lines(text: &str) -> impl Iterator<Item = (usize, Vec<&str>)> {
    text.lines().enumerate().filter_map(|(i, l)| {
        let l = l.trim();
        let toks: Vec<&str> = l
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|t| !t.is_empty())
            .collect();
        (!toks.is_empty() && !l.starts_with('#')).then_some((i + 1, toks))
    })
}

/// Parses ASF text; `source_name` labels errors.
pub fn parse_asf(text: &str, source_name: &str) -> Result<AsfSkeleton, MocapError> {
    let mut p = AsfParser::new(source_name);
    let mut last_line = 1;
    for (line, toks) in significant_lines(text) {
        last_line = line;
        p.line(line, &toks)?;
    }
    p.finish(last_line)
}

/// A bone between `begin` and `end`.
#[derive(Debug, Default)]
struct BoneDraft {
    begin_line: usize,
    name: Option<String>,
    direction: Option<Vector3<f64>>,
    length: Option<f64>,
    axis: Option<(Vector3<f64>, [usize; 3])>,
    dof: Vec<Dof>,
}

#[derive(Debug)]
struct ParsedBone {
    name: String,
    line: usize,
    direction: Vector3<f64>,
    length: f64,
    axis: (Vector3<f64>, [usize; 3]),
    dof: Vec<Dof>,
}

struct AsfParser<'a> {
    file: &'a str,
    section: String,
    length_unit: Option<f64>,
    degrees: bool,
    root_order: Option<Vec<Dof>>,
    root_axis: [usize; 3],
    root_position: Vector3<f64>,
    root_orientation: Vector3<f64>,
    draft: Option<BoneDraft>,
    bones: Vec<ParsedBone>,
    /// (line, parent, children) from `:hierarchy`.
    links: Vec<(usize, String, Vec<String>)>,
    hierarchy_open: bool,
}

impl<'a> AsfParser<'a> {
    fn new(file: &'a str) -> Self {
        AsfParser {
            file,
            section: String::new(),
            length_unit: None,
            degrees: true,
            root_order: None,
            root_axis: [0, 1, 2],
            root_position: Vector3::zeros(),
            root_orientation: Vector3::zeros(),
            draft: None,
            bones: Vec::new(),
            links: Vec::new(),
            hierarchy_open: false,
        }
    }

    fn err(&self, line: usize, message: String) -> MocapError {
        MocapError::syntax(self.file, line, message)
    }

    fn line(&mut self, line: usize, toks: &[&str]) -> Result<(), MocapError> {
        if toks[0].starts_with(':') {
            return self.section_start(line, toks);
        }
        match self.section.as_str() {
            ":units" => self.units_line(line, toks),
            ":root" => self.root_line(line, toks),
            ":bonedata" => self.bone_line(line, toks),
            ":hierarchy" => self.hierarchy_line(line, toks),
            // :version, :name, :documentation and unknown sections carry
            // nothing the kinematics needs.
            _ => Ok(()),
        }
    }

    fn section_start(&mut self, line: usize, toks: &[&str]) -> Result<(), MocapError> {
        if let Some(d) = &self.draft {
            return Err(self.err(
                line,
                format!("bone begun at line {} has no 'end'", d.begin_line),
            ));
        }
        self.section = toks[0].to_ascii_lowercase();
        Ok(())
    }

    fn units_line(&mut self, line: usize, toks: &[&str]) -> Result<(), MocapError> {
        match toks {
            ["length", v] => {
                let l = finite(v).map_err(|m| self.err(line, m))?;
                if l <= 0.0 {
                    return Err(self.err(line, "':units length' must be > 0".to_string()));
                }
                self.length_unit = Some(l);
            }
            ["angle", a] => {
                self.degrees = match a.to_ascii_lowercase().as_str() {
                    "deg" | "degree" | "degrees" => true,
                    "rad" | "radian" | "radians" => false,
                    _ => {
                        return Err(
                            self.err(line, format!("unknown angle unit '{}'", clip_token(a)))
                        )
                    }
                }
            }
            _ => {} // mass and vendor extras do not affect kinematics
        }
        Ok(())
    }

    fn root_line(&mut self, line: usize, toks: &[&str]) -> Result<(), MocapError> {
        match toks[0] {
            "order" => {
                let dof = self.dof_list(line, &toks[1..])?;
                if dof.contains(&Dof::Length) {
                    return Err(self.err(line, "the root has no length dof".to_string()));
                }
                self.root_order = Some(dof);
            }
            "axis" => {
                self.root_axis = match toks.get(1).and_then(|t| axis_order(t)) {
                    Some(o) if toks.len() == 2 => o,
                    _ => {
                        return Err(
                            self.err(line, "root 'axis' wants an order like XYZ".to_string())
                        )
                    }
                }
            }
            "position" => self.root_position = self.vector(line, toks)?,
            "orientation" => self.root_orientation = self.vector(line, toks)?,
            other => {
                return Err(self.err(
                    line,
                    format!("unknown :root keyword '{}'", clip_token(other)),
                ))
            }
        }
        Ok(())
    }

    fn bone_line(&mut self, line: usize, toks: &[&str]) -> Result<(), MocapError> {
        match (toks[0], self.draft.is_some()) {
            ("begin", false) => {
                self.draft = Some(BoneDraft {
                    begin_line: line,
                    ..BoneDraft::default()
                });
                Ok(())
            }
            ("end", true) => self.finish_bone(line),
            (_, true) => self.bone_field(line, toks),
            (other, false) => Err(self.err(
                line,
                format!(
                    "expected 'begin' in :bonedata, found '{}'",
                    clip_token(other)
                ),
            )),
        }
    }

    fn bone_field(&mut self, line: usize, toks: &[&str]) -> Result<(), MocapError> {
        match toks[0] {
            "name" if toks.len() == 2 => self.draft_mut().name = Some(toks[1].to_string()),
            "direction" => {
                let v = self.vector(line, toks)?;
                // The bone's end lies along it: without one, no pose can
                // place the bone.
                if v.norm() < 1e-9 {
                    return Err(self.err(
                        line,
                        format!("bone direction {} {} {} points nowhere", v.x, v.y, v.z),
                    ));
                }
                self.draft_mut().direction = Some(v);
            }
            "length" if toks.len() == 2 => {
                let l = finite(toks[1]).map_err(|m| self.err(line, m))?;
                self.draft_mut().length = Some(l);
            }
            "axis" => {
                let axis = self.bone_axis(line, toks)?;
                self.draft_mut().axis = Some(axis);
            }
            "dof" => {
                let dof = self.dof_list(line, &toks[1..])?;
                self.draft_mut().dof = dof;
            }
            // Limits (and their continuation lines), ids and masses do not
            // affect the kinematics.
            "id" | "limits" | "bodymass" | "cofmass" => {}
            t if t.starts_with('(') => {}
            other => {
                return Err(self.err(
                    line,
                    format!("unknown bone keyword '{}'", clip_token(other)),
                ))
            }
        }
        Ok(())
    }

    fn draft_mut(&mut self) -> &mut BoneDraft {
        self.draft.get_or_insert_with(BoneDraft::default)
    }

    fn finish_bone(&mut self, line: usize) -> Result<(), MocapError> {
        let d = self.draft.take().unwrap_or_default();
        let missing = |what: &str| self.err(line, format!("bone has no '{what}'"));
        let name = d.name.ok_or_else(|| missing("name"))?;
        let direction = d.direction.ok_or_else(|| missing("direction"))?;
        let length = d.length.ok_or_else(|| missing("length"))?;
        if name == "root" || self.bones.iter().any(|b| b.name == name) {
            return Err(self.err(
                line,
                format!("bone name '{}' used twice", clip_token(&name)),
            ));
        }
        self.bones.push(ParsedBone {
            name,
            line: d.begin_line,
            direction,
            length,
            axis: d.axis.unwrap_or((Vector3::zeros(), [0, 1, 2])),
            dof: d.dof,
        });
        Ok(())
    }

    fn hierarchy_line(&mut self, line: usize, toks: &[&str]) -> Result<(), MocapError> {
        match (toks, self.hierarchy_open) {
            (["begin"], false) => self.hierarchy_open = true,
            (["end"], true) => self.hierarchy_open = false,
            ([parent, children @ ..], true) if !children.is_empty() => {
                let children = children.iter().map(|c| c.to_string()).collect();
                self.links.push((line, parent.to_string(), children));
            }
            _ => {
                return Err(self.err(
                    line,
                    format!("unexpected '{}' in :hierarchy", clip_token(&toks.join(" "))),
                ))
            }
        }
        Ok(())
    }

    fn vector(&self, line: usize, toks: &[&str]) -> Result<Vector3<f64>, MocapError> {
        if toks.len() != 4 {
            return Err(self.err(line, format!("'{}' wants 3 numbers", toks[0])));
        }
        let mut v = Vector3::zeros();
        for k in 0..3 {
            v[k] = finite(toks[k + 1]).map_err(|m| self.err(line, m))?;
        }
        Ok(v)
    }

    /// `axis ax ay az XYZ`: angles by axis, then the order they apply in.
    fn bone_axis(
        &self,
        line: usize,
        toks: &[&str],
    ) -> Result<(Vector3<f64>, [usize; 3]), MocapError> {
        let bad = || {
            self.err(
                line,
                "'axis' wants 3 angles and an order like XYZ".to_string(),
            )
        };
        let order = match toks {
            [_, _, _, _, o] => axis_order(o).ok_or_else(bad)?,
            _ => return Err(bad()),
        };
        let v = self.vector(line, &toks[..4])?;
        Ok((v, order))
    }

    fn dof_list(&self, line: usize, toks: &[&str]) -> Result<Vec<Dof>, MocapError> {
        let mut out: Vec<Dof> = Vec::with_capacity(toks.len());
        for t in toks {
            let d = Dof::parse(t)
                .ok_or_else(|| self.err(line, format!("unknown dof '{}'", clip_token(t))))?;
            if out.contains(&d) {
                return Err(self.err(line, format!("dof '{t}' listed twice")));
            }
            out.push(d);
        }
        Ok(out)
    }

    fn to_radians(&self, v: Vector3<f64>) -> Vector3<f64> {
        if self.degrees {
            v.map(f64::to_radians)
        } else {
            v
        }
    }

    fn finish(mut self, last_line: usize) -> Result<AsfSkeleton, MocapError> {
        if let Some(d) = &self.draft {
            return Err(self.err(
                last_line,
                format!("bone begun at line {} has no 'end'", d.begin_line),
            ));
        }
        if self.hierarchy_open {
            return Err(self.err(last_line, ":hierarchy has no 'end'".to_string()));
        }
        let order = self.tree_order()?;
        let root_order = self.root_order.take().unwrap_or_else(|| {
            // Acclaim's default root order.
            [
                Dof::Translation(0),
                Dof::Translation(1),
                Dof::Translation(2),
                Dof::Rotation(0),
                Dof::Rotation(1),
                Dof::Rotation(2),
            ]
            .to_vec()
        });
        let mut joints = vec![AsfJoint {
            name: "root".to_string(),
            parent: None,
            direction: Vector3::zeros(),
            length: 0.0,
            axis: euler(self.to_radians(self.root_orientation), self.root_axis),
            dof: root_order,
        }];
        for (bone, parent) in order {
            let b = &self.bones[bone];
            joints.push(AsfJoint {
                name: b.name.clone(),
                parent: Some(parent),
                direction: b.direction,
                length: b.length,
                axis: euler(self.to_radians(b.axis.0), b.axis.1),
                dof: b.dof.clone(),
            });
        }
        Ok(AsfSkeleton {
            source: self.file.to_string(),
            length_unit: self.length_unit,
            degrees: self.degrees,
            root_position: self.root_position,
            joints,
        })
    }

    /// The bones in depth-first hierarchy order, each with its parent's
    /// index in the joint list (root = 0). Every bone needs exactly one
    /// parent and a path up to `root`.
    fn tree_order(&self) -> Result<Vec<(usize, usize)>, MocapError> {
        let index: HashMap<&str, usize> = self
            .bones
            .iter()
            .enumerate()
            .map(|(i, b)| (b.name.as_str(), i + 1))
            .chain(std::iter::once(("root", 0)))
            .collect();
        let n = self.bones.len() + 1;
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut has_parent = vec![false; n];
        for (line, parent, kids) in &self.links {
            let lookup = |name: &str| {
                index.get(name).copied().ok_or_else(|| {
                    self.err(
                        *line,
                        format!("':hierarchy' names unknown bone '{}'", clip_token(name)),
                    )
                })
            };
            let p = lookup(parent)?;
            for kid in kids {
                let k = lookup(kid)?;
                if k == 0 || has_parent[k] {
                    return Err(
                        self.err(*line, format!("bone '{}' has two parents", clip_token(kid)))
                    );
                }
                has_parent[k] = true;
                children[p].push(k);
            }
        }
        let mut out = Vec::with_capacity(n - 1);
        let mut stack: Vec<(usize, usize)> = children[0].iter().rev().map(|&k| (k, 0)).collect();
        // Joint indices in the output: root is 0, then in push order.
        while let Some((bone, parent_joint)) = stack.pop() {
            out.push((bone - 1, parent_joint));
            let me = out.len();
            stack.extend(children[bone].iter().rev().map(|&k| (k, me)));
        }
        if out.len() != n - 1 {
            let orphan = (1..n)
                .find(|&k| !out.iter().any(|&(b, _)| b == k - 1))
                .map_or(0, |k| k - 1);
            let b = &self.bones[orphan];
            return Err(self.err(
                b.line,
                format!(
                    "bone '{}' is not connected to root in :hierarchy",
                    clip_token(&b.name)
                ),
            ));
        }
        Ok(out)
    }
}

/// Parses AMC text against `skeleton`; `source_name` labels errors.
pub fn parse_amc(
    text: &str,
    source_name: &str,
    skeleton: &AsfSkeleton,
) -> Result<AmcMotion, MocapError> {
    let index: HashMap<&str, usize> = skeleton
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| (j.name.as_str(), i))
        .collect();
    let mut p = AmcParser {
        file: source_name,
        skeleton,
        index,
        degrees: skeleton.degrees,
        motion: AmcMotion {
            source: source_name.to_string(),
            frame_numbers: Vec::new(),
            values: Vec::new(),
        },
        seen: Vec::new(),
        frame_line: 0,
    };
    for (line, toks) in significant_lines(text) {
        p.line(line, &toks)?;
    }
    p.check_frame_complete()?;
    Ok(p.motion)
}

struct AmcParser<'a> {
    file: &'a str,
    skeleton: &'a AsfSkeleton,
    index: HashMap<&'a str, usize>,
    degrees: bool,
    motion: AmcMotion,
    /// Which joints the current frame has given.
    seen: Vec<bool>,
    /// Line of the current frame's number.
    frame_line: usize,
}

impl AmcParser<'_> {
    fn err(&self, line: usize, message: String) -> MocapError {
        MocapError::syntax(self.file, line, message)
    }

    fn line(&mut self, line: usize, toks: &[&str]) -> Result<(), MocapError> {
        if let Some(keyword) = toks[0].strip_prefix(':') {
            // Only the angle unit matters; :FULLY-SPECIFIED is the norm.
            match keyword.to_ascii_uppercase().as_str() {
                "DEGREES" => self.degrees = true,
                "RADIANS" => self.degrees = false,
                _ => {}
            }
            return Ok(());
        }
        match (toks, toks[0].parse::<i64>()) {
            ([_], Ok(number)) => {
                self.check_frame_complete()?;
                if let Some(previous) = self.motion.frame_numbers.last() {
                    if number != previous + 1 {
                        return Err(self.err(
                            line,
                            format!("frame {number} follows frame {previous}: frames must be numbered one after another"),
                        ));
                    }
                }
                self.frame_line = line;
                self.start_frame(number);
                Ok(())
            }
            _ => self.bone_values(line, toks),
        }
    }

    /// A frame that leaves out a moving bone (a file cut off mid-frame)
    /// would put that bone at rest for one frame: an error naming it.
    fn check_frame_complete(&self) -> Result<(), MocapError> {
        let (Some(number), Some(missing)) = (
            self.motion.frame_numbers.last(),
            self.skeleton
                .joints
                .iter()
                .zip(&self.seen)
                .find(|(j, seen)| !j.dof.is_empty() && !**seen),
        ) else {
            return Ok(());
        };
        Err(self.err(
            self.frame_line,
            format!("frame {number} gives no values for '{}'", missing.0.name),
        ))
    }

    fn start_frame(&mut self, number: i64) {
        let frame = self
            .skeleton
            .joints
            .iter()
            .map(|j| vec![0.0; j.dof.len()])
            .collect();
        self.motion.frame_numbers.push(number);
        self.motion.values.push(frame);
        self.seen = vec![false; self.skeleton.joints.len()];
    }

    fn bone_values(&mut self, line: usize, toks: &[&str]) -> Result<(), MocapError> {
        let name = toks[0];
        let j = *self.index.get(name).ok_or_else(|| {
            self.err(
                line,
                format!(
                    "unknown bone '{}' (not in {})",
                    clip_token(name),
                    self.skeleton.source
                ),
            )
        })?;
        let dof = &self.skeleton.joints[j].dof;
        if toks.len() - 1 != dof.len() {
            return Err(self.err(
                line,
                format!(
                    "'{name}' expects {} values, found {}",
                    dof.len(),
                    toks.len() - 1
                ),
            ));
        }
        if self.motion.values.is_empty() {
            return Err(self.err(
                line,
                "bone values before the first frame number".to_string(),
            ));
        }
        if std::mem::replace(&mut self.seen[j], true) {
            return Err(self.err(line, format!("'{name}' given twice in one frame")));
        }
        let mut vals = Vec::with_capacity(dof.len());
        for (d, t) in dof.iter().zip(&toks[1..]) {
            let v = finite(t).map_err(|m| self.err(line, m))?;
            let angle = matches!(d, Dof::Rotation(_)) && self.degrees;
            vals.push(if angle { v.to_radians() } else { v });
        }
        if let Some(frame) = self.motion.values.last_mut() {
            frame[j] = vals;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const ASF: &str = "# two bones
:version 1.10
:units
  length 0.45
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name thigh
     direction 0 -1 0
     length 2
     axis 0 0 90 XYZ
    dof rx
    limits (-10.0 170.0)
  end
  begin
     id 2
     name shin
     direction 0 -1 0
     length 1
     axis 0 0 0 XYZ
    dof rx ry rz
    limits (-10.0 170.0)
           (-1 1)
           (-1 1)
  end
:hierarchy
  begin
    root thigh
    thigh shin
  end
";

    #[test]
    fn euler_order_is_first_applied_first() {
        let xyz = Vector3::new(0.3, -0.2, 0.5);
        let expect = axis_rotation(2, 0.5) * axis_rotation(1, -0.2) * axis_rotation(0, 0.3);
        assert_relative_eq!(euler(xyz, [0, 1, 2]), expect, epsilon = 1e-12);
        assert_eq!(axis_order("XYZ"), Some([0, 1, 2]));
        assert_eq!(axis_order("zyx"), Some([2, 1, 0]));
        assert_eq!(axis_order("XXY"), None);
        assert_eq!(axis_order("XY"), None);
    }

    #[test]
    fn local_axis_changes_the_rotation_axis() {
        // thigh's frame is turned 90° about z, so its rx turns about world y.
        let s = parse_asf(ASF, "t.asf").unwrap();
        let amc = ":DEGREES\n1\nroot 0 0 0 0 0 0\nthigh 90\nshin 0 0 0\n";
        let m = parse_amc(amc, "t.amc", &s).unwrap();
        let c = asf_amc_clip(&s, &m, Units::MetresPerUnit(1.0), 0.01).unwrap();
        assert_eq!(c.joint_names, ["root", "thigh", "shin"]);
        // A -y bone turned about world y stays at -y; it does not swing.
        assert_relative_eq!(
            c.positions[0][1],
            Vector3::new(0.0, -2.0, 0.0),
            epsilon = 1e-12
        );
        // G = Rz(90)·Rx(90)·Rz(-90) = Ry(90), which takes +x to -z.
        let gx = c.rotations[0][1] * Vector3::x();
        assert_relative_eq!(gx, Vector3::new(0.0, 0.0, -1.0), epsilon = 1e-12);
    }

    #[test]
    fn commas_separate_like_spaces() {
        let s = parse_asf(
            &ASF.replace("direction 0 -1 0", "direction 0, -1, 0"),
            "t.asf",
        )
        .unwrap();
        assert_eq!(s.joints[1].direction, Vector3::new(0.0, -1.0, 0.0));
    }

    #[test]
    fn a_bone_without_a_direction_is_an_error_naming_its_line() {
        let bad = ASF.replacen("direction 0 -1 0", "direction 0 0 0", 2);
        let e = parse_asf(&bad, "t.asf").unwrap_err().to_string();
        assert_eq!(e, "t.asf line 15: bone direction 0 0 0 points nowhere");
    }

    #[test]
    fn units_come_from_the_asf() {
        let s = parse_asf(ASF, "t.asf").unwrap();
        assert_eq!(s.length_unit, Some(0.45));
        let (m, note) = s.units(Units::Detect).unwrap();
        assert_relative_eq!(m, 0.0254 / 0.45);
        // A 3-unit skeleton is 0.17 m: flagged, not silently accepted.
        assert!(
            note.contains(":units length 0.45") && note.contains("WARNING"),
            "{note}"
        );
    }

    #[test]
    fn hierarchy_errors_name_the_line() {
        let bad = ASF.replace("thigh shin\n", "thigh shn\n");
        let e = parse_asf(&bad, "t.asf").unwrap_err().to_string();
        assert_eq!(e, "t.asf line 35: ':hierarchy' names unknown bone 'shn'");
        let orphan = ASF.replace("    thigh shin\n", "");
        let e = parse_asf(&orphan, "t.asf").unwrap_err().to_string();
        assert!(e.contains("'shin' is not connected to root"), "{e}");
    }

    #[test]
    fn amc_errors_name_the_line() {
        let s = parse_asf(ASF, "t.asf").unwrap();
        let e = parse_amc("1\nroot 0 0 0 0 0 0\nthigh 1 2\n", "t.amc", &s)
            .unwrap_err()
            .to_string();
        assert_eq!(e, "t.amc line 3: 'thigh' expects 1 values, found 2");
        let e = parse_amc("thigh 1\n", "t.amc", &s).unwrap_err().to_string();
        assert_eq!(e, "t.amc line 1: bone values before the first frame number");
        // A file cut off mid-frame, and a frame left out.
        let full = "root 0 0 0 0 0 0\nthigh 1\nshin 0 0 0\n";
        let cut = format!("1\n{full}2\nroot 0 0 0 0 0 0\n");
        let e = parse_amc(&cut, "t.amc", &s).unwrap_err().to_string();
        assert_eq!(e, "t.amc line 5: frame 2 gives no values for 'thigh'");
        let skipped = format!("1\n{full}3\n{full}");
        let e = parse_amc(&skipped, "t.amc", &s).unwrap_err().to_string();
        assert_eq!(
            e,
            "t.amc line 5: frame 3 follows frame 1: frames must be numbered one after another"
        );
        assert!(parse_amc(&format!("1\n{full}2\n{full}"), "t.amc", &s).is_ok());
    }
}
