//! The BVH and ASF/AMC readers against hand-derived answers, against each
//! other on one real CMU capture written in both formats, and against
//! mangled input. Fixtures: `tests/fixtures/mocap/` (CMU excerpts, see the
//! README there); the full files come from `shared_data_dir()` when present.

use std::path::{Path, PathBuf};

use approx::assert_relative_eq;
use nalgebra::{Rotation3, Vector3};
use proptest::prelude::*;
use skelfuse::mocap::asf_amc::{
    asf_amc_clip, parse_amc, parse_asf, read_asf_amc, AsfSkeleton, CMU_FRAME_TIME_S,
};
use skelfuse::mocap::bvh::{parse_bvh, read_bvh, Units};
use skelfuse::mocap::clip::MotionClip;
use skelfuse::mocap::error::{MocapError, CMU_METRES_PER_UNIT};
use skelfuse::session::{shared_data_dir, skip_without_shared};

const EPS: f64 = 1e-12;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/mocap")
        .join(name)
}

fn cmu_dir() -> Option<PathBuf> {
    let dir = shared_data_dir()?.join("data/mocap/cmu");
    dir.is_dir().then_some(dir)
}

fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

/// Vertical extent of one frame, metres.
fn height(clip: &MotionClip, frame: usize) -> f64 {
    let ys = clip.positions[frame].iter().map(|p| p.y);
    ys.clone().fold(f64::MIN, f64::max) - ys.fold(f64::MAX, f64::min)
}

fn pos(clip: &MotionClip, frame: usize, joint: &str) -> Vector3<f64> {
    let j = clip
        .joint(joint)
        .unwrap_or_else(|| panic!("no joint {joint}"));
    clip.positions[frame][j]
}

fn metres(text: &str) -> MotionClip {
    parse_bvh(text, "t.bvh", Units::MetresPerUnit(1.0)).unwrap_or_else(|e| panic!("{e}"))
}

// ---------------------------------------------------------------- BVH ----

/// Root `a` (6 channels) → joint `b` at (1, 2, 3) → End Site at +x.
fn bvh_chain(frames: &[&str]) -> String {
    format!(
        "HIERARCHY
ROOT a
{{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT b
  {{
    OFFSET 1 2 3
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {{
      OFFSET 1 0 0
    }}
  }}
}}
MOTION
Frames: {}
Frame Time: 0.01
{}
",
        frames.len(),
        frames.join("\n")
    )
}

#[test]
fn bvh_chain_rotated_90_about_each_axis() {
    let c = metres(&bvh_chain(&[
        "0 0 0 0 0 0 0 0 0",
        "0 0 0 0 0 90 0 0 0",    // root Rx 90: (x, y, z) → (x, -z, y)
        "0 0 0 0 90 0 0 0 0",    // root Ry 90: (x, y, z) → (z, y, -x)
        "0 0 0 90 0 0 0 0 0",    // root Rz 90: (x, y, z) → (-y, x, z)
        "10 20 30 0 0 0 90 0 0", // root moved, b turned Rz 90
    ]));
    assert_eq!(c.joint_names, ["a", "b", "b_end"]);
    assert_eq!(c.parents, [None, Some(0), Some(1)]);
    assert_eq!(c.frame_time_s, 0.01);
    let expect = [
        (v(1., 2., 3.), v(2., 2., 3.)),
        (v(1., -3., 2.), v(2., -3., 2.)),
        (v(3., 2., -1.), v(3., 2., -2.)),
        (v(-2., 1., 3.), v(-2., 2., 3.)),
        (v(11., 22., 33.), v(11., 23., 33.)),
    ];
    for (f, (b, end)) in expect.iter().enumerate() {
        assert_relative_eq!(pos(&c, f, "b"), b, epsilon = EPS);
        assert_relative_eq!(pos(&c, f, "b_end"), end, epsilon = EPS);
        // An End Site moves with its parent.
        assert_eq!(c.rotations[f][2], c.rotations[f][1]);
    }
}

/// One root with three rotation channels in `order` and a child at +x.
fn bvh_order(order: &str, values: &str) -> String {
    format!(
        "HIERARCHY\nROOT r\n{{\n OFFSET 0 0 0\n CHANNELS 3 {order}\n End Site\n {{\n  OFFSET 1 0 0\n }}\n}}\n\
         MOTION\nFrames: 1\nFrame Time: 0.01\n{values}\n"
    )
}

#[test]
fn bvh_channel_order_matters() {
    // The same angles (x = 90°, y = 90°, z = 0) in two channel orders.
    let zyx = metres(&bvh_order("Zrotation Yrotation Xrotation", "0 90 90"));
    let xyz = metres(&bvh_order("Xrotation Yrotation Zrotation", "90 90 0"));
    // Rz·Ry·Rx·x̂: Rx leaves x̂, Ry(90) takes it to -ẑ.
    assert_relative_eq!(pos(&zyx, 0, "r_end"), v(0., 0., -1.), epsilon = EPS);
    // Rx·Ry·Rz·x̂: Ry(90) gives -ẑ, then Rx(90) takes -ẑ to +ŷ.
    assert_relative_eq!(pos(&xyz, 0, "r_end"), v(0., 1., 0.), epsilon = EPS);
}

#[test]
fn bvh_position_channels_replace_the_offset_in_the_parent_frame() {
    let text = "HIERARCHY
ROOT r
{
  OFFSET 0 0 0
  CHANNELS 1 Zrotation
  JOINT slider
  {
    OFFSET 5 5 5
    CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 0 0
    }
  }
  JOINT lift
  {
    OFFSET 5 5 5
    CHANNELS 1 Yposition
  }
}
MOTION
Frames: 2
Frame Time: 0.5
0 5 5 5 0 0 0 5
90 1 0 0 0 0 0 2
";
    let c = metres(text);
    assert_relative_eq!(pos(&c, 0, "slider"), v(5., 5., 5.), epsilon = EPS);
    // Root turned Rz 90: the slider's (1, 0, 0) lands on +y.
    assert_relative_eq!(pos(&c, 1, "slider"), v(0., 1., 0.), epsilon = EPS);
    // Only y is channelled; x and z keep the offset: Rz90·(5, 2, 5).
    assert_relative_eq!(pos(&c, 1, "lift"), v(-2., 5., 5.), epsilon = EPS);
    assert_eq!(c.joint_names, ["r", "slider", "slider_end", "lift"]);
}

proptest! {
    /// Any ZYX channel triple equals nalgebra's Rz(yaw)·Ry(pitch)·Rx(roll).
    #[test]
    fn bvh_zyx_matches_an_independent_euler(z in -180.0..180.0f64, y in -90.0..90.0f64, x in -180.0..180.0f64) {
        let c = metres(&bvh_order("Zrotation Yrotation Xrotation", &format!("{z} {y} {x}")));
        let r = Rotation3::from_euler_angles(x.to_radians(), y.to_radians(), z.to_radians());
        let got = pos(&c, 0, "r_end");
        prop_assert!((got - r * Vector3::x()).norm() < 1e-9);
        prop_assert!((c.rotations[0][0].to_rotation_matrix().matrix() - r.matrix()).norm() < 1e-9);
    }
}

#[test]
fn bvh_errors_name_file_line_and_token() {
    let short = bvh_chain(&["0 0 0 0 0 0 0 0"]);
    let e = parse_bvh(&short, "x.bvh", Units::Detect).unwrap_err();
    assert!(matches!(e, MocapError::Syntax { line: 19, .. }), "{e:?}");
    assert_eq!(
        e.to_string(),
        "x.bvh line 19: expected 9 numbers per frame, found 8"
    );

    let bad = bvh_chain(&["0 0 0 0 0 0 0 zero 0"]);
    let e = parse_bvh(&bad, "x.bvh", Units::Detect)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "x.bvh line 19: 'zero' is not a number");

    let bad = bvh_chain(&["0 0 0 0 0 0 0 0 0"]).replace("Xrotation\n  JOINT", "Wrotation\n  JOINT");
    let e = parse_bvh(&bad, "x.bvh", Units::Detect)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("x.bvh line 5: unknown channel 'Wrotation'"),
        "{e}"
    );

    let bad = bvh_chain(&["0 0 0 0 0 0 0 0 0"]).replace("OFFSET 1 2 3", "OFFSET 1 2");
    let e = parse_bvh(&bad, "x.bvh", Units::Detect)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "x.bvh line 9: 'CHANNELS' is not a number");

    let unclosed = bvh_chain(&["0 0 0 0 0 0 0 0 0"]).replacen("}\n}\nMOTION", "}\nMOTION", 1);
    let e = parse_bvh(&unclosed, "x.bvh", Units::Detect)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "x.bvh line 14: joint 'a' is not closed before MOTION");

    let e = parse_bvh("HIERARCHY\n", "x.bvh", Units::Detect)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "x.bvh: no MOTION section");

    let missing = fixture("no_such_file.bvh");
    let e = read_bvh(&missing).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{}: cannot read", missing.display())),
        "{e}"
    );
}

#[test]
fn bvh_error_on_a_real_frame_line() {
    // Drop the last number of the first frame of the 131_01 excerpt.
    let path = fixture("131_01_first20.bvh");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    let first = lines[187].trim_end();
    let cut = first.rfind(' ').unwrap();
    lines[187] = &first[..cut];
    let e = parse_bvh(&lines.join("\n"), "131_01.bvh", Units::Detect).unwrap_err();
    assert_eq!(
        e.to_string(),
        "131_01.bvh line 188: expected 96 numbers per frame, found 95"
    );
}

#[test]
fn bvh_units_can_be_forced_and_are_detected() {
    let chain = bvh_chain(&["0 0 0 0 0 0 0 0 0"]);
    let c = parse_bvh(&chain, "t.bvh", Units::MetresPerUnit(0.5)).unwrap();
    assert_eq!(c.metres_per_unit, 0.5);
    assert_relative_eq!(pos(&c, 0, "b"), v(0.5, 1.0, 1.5), epsilon = EPS);
    assert!(c.unit_note.contains("caller"), "{}", c.unit_note);
    // A 170 cm figure: the chain stretched so its rest pose spans 170 units.
    let tall = chain.replace("OFFSET 1 2 3", "OFFSET 1 170 3");
    let c = parse_bvh(&tall, "t.bvh", Units::Detect).unwrap();
    assert_eq!(c.metres_per_unit, 0.01, "{}", c.unit_note);
    assert!(c.unit_note.contains("centimetres"), "{}", c.unit_note);
    assert!(parse_bvh(&chain, "t.bvh", Units::MetresPerUnit(-1.0)).is_err());
}

// ----------------------------------------------------------- ASF/AMC ----

/// root → `a` (length 2 along `dir_a`, dof `dof_a`) → `b` (length 1 along +y).
fn asf(dir_a: &str, axis_a: &str, dof_a: &str) -> String {
    format!(
        ":version 1.10
:name test
:units
  mass 1.0
  length 1.0
  angle deg
:documentation
  anything here
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name a
     direction {dir_a}
     length 2
     axis {axis_a} XYZ
    dof {dof_a}
  end
  begin
     id 2
     name b
     direction 0 1 0
     length 1
     axis 0 0 0 XYZ
  end
:hierarchy
  begin
    root a
    a b
  end
"
    )
}

fn pose_asf(asf_text: &str, amc_text: &str) -> MotionClip {
    let s = parse_asf(asf_text, "t.asf").unwrap_or_else(|e| panic!("{e}"));
    let m = parse_amc(amc_text, "t.amc", &s).unwrap_or_else(|e| panic!("{e}"));
    asf_amc_clip(&s, &m, Units::MetresPerUnit(1.0), CMU_FRAME_TIME_S).unwrap()
}

#[test]
fn asf_chain_rotated_90_about_each_axis() {
    let frames = [
        ("0 0 0 0 0 0", "0 0 0"),
        ("0 0 0 90 0 0", "0 0 0"), // root RX 90
        ("0 0 0 0 90 0", "0 0 0"), // root RY 90
        ("0 0 0 0 0 90", "0 0 0"), // root RZ 90
        ("1 2 3 0 0 0", "0 0 90"), // root moved, a turned rz 90
    ];
    let amc: String = frames
        .iter()
        .enumerate()
        .map(|(i, (root, a))| format!("{}\nroot {root}\na {a}\nb\n", i + 1))
        .collect();
    let c = pose_asf(
        &asf("1 0 0", "0 0 0", "rx ry rz"),
        &format!(":FULLY-SPECIFIED\n:DEGREES\n{amc}"),
    );
    assert_eq!(c.joint_names, ["root", "a", "b"]);
    assert_eq!(c.parents, [None, Some(0), Some(1)]);
    let expect = [
        (v(2., 0., 0.), v(2., 1., 0.)),
        (v(2., 0., 0.), v(2., 0., 1.)),
        (v(0., 0., -2.), v(0., 1., -2.)),
        (v(0., 2., 0.), v(-1., 2., 0.)),
        (v(1., 4., 3.), v(0., 4., 3.)),
    ];
    for (f, (a, b)) in expect.iter().enumerate() {
        assert_relative_eq!(pos(&c, f, "a"), a, epsilon = EPS);
        assert_relative_eq!(pos(&c, f, "b"), b, epsilon = EPS);
    }
    assert_relative_eq!(pos(&c, 4, "root"), v(1., 2., 3.), epsilon = EPS);
}

#[test]
fn asf_dof_order_is_the_rotation_order() {
    let amc = "1\nroot 0 0 0 0 0 0\na 90 90\nb\n";
    // rx ry: Rx then Ry (fixed axes) → Ry·Rx·x̂ = -ẑ.
    let xy = pose_asf(&asf("1 0 0", "0 0 0", "rx ry"), amc);
    assert_relative_eq!(pos(&xy, 0, "a"), v(0., 0., -2.), epsilon = EPS);
    // ry rx: Ry then Rx → Rx·Ry·x̂ = +ŷ.
    let yx = pose_asf(&asf("1 0 0", "0 0 0", "ry rx"), amc);
    assert_relative_eq!(pos(&yx, 0, "a"), v(0., 2., 0.), epsilon = EPS);
}

proptest! {
    /// A bone with an arbitrary `axis` and rx ry rz follows AMCParser's
    /// `G = C·M·C⁻¹`, end = G·direction·length, built here from matrices.
    #[test]
    fn asf_axis_matches_amcparser_formula(
        ax in -180.0..180.0f64, ay in -90.0..90.0f64, az in -180.0..180.0f64,
        rx in -180.0..180.0f64, ry in -90.0..90.0f64, rz in -180.0..180.0f64,
    ) {
        let text = asf("0.6 -0.8 0", &format!("{ax} {ay} {az}"), "rx ry rz");
        let c = pose_asf(&text, &format!("1\nroot 0 0 0 0 0 0\na {rx} {ry} {rz}\nb\n"));
        let rad = f64::to_radians;
        let cm = Rotation3::from_euler_angles(rad(ax), rad(ay), rad(az));
        let m = Rotation3::from_euler_angles(rad(rx), rad(ry), rad(rz));
        let g = cm * m * cm.inverse();
        let a = g * (v(0.6, -0.8, 0.0) * 2.0);
        prop_assert!((pos(&c, 0, "a") - a).norm() < 1e-9);
        // b has no dof: it follows a rigidly, G_b = G_a.
        prop_assert!((pos(&c, 0, "b") - (a + g * Vector3::y())).norm() < 1e-9);
        prop_assert!((c.rotations[0][1].to_rotation_matrix().matrix() - g.matrix()).norm() < 1e-9);
    }
}

#[test]
fn asf_amc_errors_name_file_line_and_token() {
    let good = asf("1 0 0", "0 0 0", "rx ry rz");
    let e = parse_asf(&good.replace("dof rx ry rz", "dof rx rq rz"), "t.asf").unwrap_err();
    assert_eq!(e.to_string(), "t.asf line 21: unknown dof 'rq'");
    let e = parse_asf(&good.replace("length 2", "length two"), "t.asf").unwrap_err();
    assert_eq!(e.to_string(), "t.asf line 19: 'two' is not a number");
    let e = parse_asf(&good.replace("    a b\n", "    a b a\n"), "t.asf").unwrap_err();
    assert_eq!(e.to_string(), "t.asf line 33: bone 'a' has two parents");
    let e = parse_asf(&good.replace("  end\n:hierarchy", ":hierarchy"), "t.asf").unwrap_err();
    assert_eq!(
        e.to_string(),
        "t.asf line 29: bone begun at line 23 has no 'end'"
    );

    let s = parse_asf(&good, "t.asf").unwrap();
    let e = parse_amc("1\nroot 0 0 0 0 0 0\nc 1\n", "t.amc", &s).unwrap_err();
    assert_eq!(
        e.to_string(),
        "t.amc line 3: unknown bone 'c' (not in t.asf)"
    );
    let e = parse_amc("1\nroot 0 0 0 0 0\n", "t.amc", &s).unwrap_err();
    assert_eq!(
        e.to_string(),
        "t.amc line 2: 'root' expects 6 values, found 5"
    );
    let e = parse_amc("1\na 1 2 x\n", "t.amc", &s).unwrap_err();
    assert_eq!(e.to_string(), "t.amc line 2: 'x' is not a number");
    let e = parse_amc("1\na 1 2 3\na 1 2 3\n", "t.amc", &s).unwrap_err();
    assert_eq!(e.to_string(), "t.amc line 3: 'a' given twice in one frame");

    let missing = fixture("none.amc");
    let e = read_asf_amc(fixture("11.asf"), &missing)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(&format!("{}: cannot read", missing.display())),
        "{e}"
    );
}

// ------------------------------------------------------------ fixtures ----

/// Every bone keeps its length over the frames: FK moves bones rigidly.
fn assert_rigid(c: &MotionClip) {
    for (j, parent) in c.parents.iter().enumerate() {
        let Some(p) = *parent else { continue };
        let len0 = (c.positions[0][j] - c.positions[0][p]).norm();
        for f in 1..c.frames() {
            let len = (c.positions[f][j] - c.positions[f][p]).norm();
            assert!(
                (len - len0).abs() < 1e-9,
                "{} frame {f}: {len} vs {len0}",
                c.joint_names[j]
            );
        }
    }
}

#[test]
fn fixture_131_bvh_excerpt() {
    let c = read_bvh(fixture("131_01_first20.bvh")).unwrap();
    assert_eq!(c.frames(), 20);
    assert_eq!(c.frame_time_s, 0.0083333);
    // 31 joints + 7 End Sites (2 toes, head, 2 fingers, 2 thumbs).
    assert_eq!(c.joint_names.len(), 38);
    for name in [
        "Hips",
        "LeftKnee",
        "LeftAnkle",
        "LeftToe_end",
        "Head_end",
        "RThumb_end",
    ] {
        assert!(c.joint(name).is_some(), "{name}");
    }
    // Not metres, whatever the shared README says: CMU units.
    assert_eq!(c.metres_per_unit, CMU_METRES_PER_UNIT, "{}", c.unit_note);
    assert!(!c.unit_note.contains("WARNING"), "{}", c.unit_note);
    let h = height(&c, 0);
    assert!((1.3..2.0).contains(&h), "{h}");
    // Feet near the floor (y = 0) while standing at the start.
    let foot = pos(&c, 0, "LeftToe_end")
        .y
        .min(pos(&c, 0, "RightToe_end").y);
    assert!((-0.02..0.1).contains(&foot), "{foot}");
    assert_rigid(&c);
}

#[test]
fn fixture_11_asf_amc_excerpt() {
    let asf_text = std::fs::read_to_string(fixture("11.asf")).unwrap();
    let s: AsfSkeleton = parse_asf(&asf_text, "11.asf").unwrap();
    assert_eq!(s.joints.len(), 31);
    assert_eq!(s.length_unit, Some(0.45));
    let c = read_asf_amc(fixture("11.asf"), fixture("11_01_first20.amc")).unwrap();
    assert_eq!(c.frames(), 20);
    assert_eq!(c.frame_time_s, CMU_FRAME_TIME_S);
    assert_relative_eq!(c.metres_per_unit, 0.0254 / 0.45);
    assert!(
        c.unit_note.contains(":units length 0.45"),
        "{}",
        c.unit_note
    );
    assert!(!c.unit_note.contains("WARNING"), "{}", c.unit_note);
    // The shin is as long as the ASF says, in metres, in every frame (its
    // `direction` is unit to 6 digits, so that rounding stays in).
    let tibia = s.joints.iter().find(|j| j.name == "ltibia").unwrap();
    let shin = tibia.length * tibia.direction.norm() * c.metres_per_unit;
    assert_relative_eq!(shin, 7.80828 * 0.0254 / 0.45, max_relative = 1e-6);
    for f in 0..c.frames() {
        let d = (pos(&c, f, "ltibia") - pos(&c, f, "lfemur")).norm();
        assert_relative_eq!(d, shin, epsilon = 1e-9);
    }
    let h = height(&c, 0);
    assert!((1.3..2.0).contains(&h), "{h}");
    assert_rigid(&c);
}

// ---------------------------------------------------- real CMU files ----

#[test]
fn real_files_parse_as_their_headers_say() {
    let Some(dir) = cmu_dir() else {
        skip_without_shared("../shared/data/mocap/cmu not found (set SKELFUSE_SHARED)");
        return;
    };
    for (name, frames) in [
        ("131_01.bvh", 994),
        ("131_03.bvh", 1102),
        ("01_01.bvh", 2752),
    ] {
        let c = read_bvh(dir.join(name)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(c.frames(), frames, "{name}");
        assert_eq!(c.frame_time_s, 0.0083333, "{name}");
        assert_eq!(
            c.metres_per_unit, CMU_METRES_PER_UNIT,
            "{name}: {}",
            c.unit_note
        );
        let h = height(&c, 0);
        eprintln!(
            "{name}: {frames} frames, first-frame height {h:.3} m; {}",
            c.unit_note
        );
        assert!((1.3..2.0).contains(&h), "{name}: {h}");
    }
    for (asf, amc, frames) in [("01.asf", "01_01.amc", 2751), ("11.asf", "11_01.amc", 597)] {
        let t = std::time::Instant::now();
        let c = read_asf_amc(dir.join(asf), dir.join(amc)).unwrap_or_else(|e| panic!("{e}"));
        let took = t.elapsed();
        assert_eq!(c.frames(), frames, "{amc}");
        let h = height(&c, 0);
        eprintln!(
            "{amc}: {frames} frames in {took:?}, first-frame height {h:.3} m; {}",
            c.unit_note
        );
        assert!((1.3..2.0).contains(&h), "{amc}: {h}");
        assert!(!c.unit_note.contains("WARNING"), "{}", c.unit_note);
    }
}

#[test]
fn fixtures_are_verbatim_excerpts() {
    let Some(dir) = cmu_dir() else {
        skip_without_shared("../shared/data/mocap/cmu not found (set SKELFUSE_SHARED)");
        return;
    };
    let full = read_bvh(dir.join("131_01.bvh")).unwrap();
    let part = read_bvh(fixture("131_01_first20.bvh")).unwrap();
    assert_eq!(part.positions[..], full.positions[..20]);
    let full = read_asf_amc(dir.join("11.asf"), dir.join("11_01.amc")).unwrap();
    let part = read_asf_amc(fixture("11.asf"), fixture("11_01_first20.amc")).unwrap();
    assert_eq!(part.positions[..], full.positions[..20]);
}

/// BVH joint ↔ ASF bone whose END is at that joint.
const SAME_POINT: [(&str, &str); 13] = [
    ("Hips", "root"),
    ("LeftUpLeg", "lhipjoint"),
    ("LeftLeg", "lfemur"),
    ("LeftFoot", "ltibia"),
    ("LeftToeBase", "lfoot"),
    ("LeftToeBase_end", "ltoes"),
    ("RightUpLeg", "rhipjoint"),
    ("RightLeg", "rfemur"),
    ("RightFoot", "rtibia"),
    ("RightToeBase", "rfoot"),
    ("RightToeBase_end", "rtoes"),
    ("Spine", "lowerback"),
    ("Spine1", "upperback"),
];

/// Above the chest: the CMU BVH drops the `thorax` bone (Spine1 carries
/// its rotation at zero length), so these sit one thorax vector lower.
const ABOVE_THORAX: [(&str, &str); 9] = [
    ("Neck1", "lowerneck"),
    ("Head", "upperneck"),
    ("Head_end", "head"),
    ("LeftArm", "lclavicle"),
    ("LeftForeArm", "lhumerus"),
    ("LeftHand", "lradius"),
    ("RightArm", "rclavicle"),
    ("RightForeArm", "rhumerus"),
    ("RightHand", "rradius"),
];

/// BVH joint ↔ ASF bone that STARTS there: same rotation (C·M·C⁻¹).
const SAME_ROTATION: [(&str, &str); 12] = [
    ("Hips", "root"),
    ("LeftUpLeg", "lfemur"),
    ("LeftLeg", "ltibia"),
    ("LeftFoot", "lfoot"),
    ("RightUpLeg", "rfemur"),
    ("LowerBack", "lowerback"),
    ("Spine", "upperback"),
    ("Spine1", "thorax"),
    ("Neck1", "upperneck"),
    ("LeftArm", "lhumerus"),
    ("LeftForeArm", "lradius"),
    ("RightArm", "rhumerus"),
];

#[test]
fn bvh_and_asf_amc_of_one_capture_agree() {
    let Some(dir) = cmu_dir() else {
        skip_without_shared("../shared/data/mocap/cmu not found (set SKELFUSE_SHARED)");
        return;
    };
    let b = read_bvh(dir.join("01_01.bvh")).unwrap();
    let a = read_asf_amc(dir.join("01.asf"), dir.join("01_01.amc")).unwrap();
    // The BVH opens with one extra rest-pose frame: BVH k + 1 ↔ AMC k.
    assert_eq!(b.frames(), a.frames() + 1);
    let (thorax, upperback) = (a.joint("thorax").unwrap(), a.joint("upperback").unwrap());
    let mut worst_pos = 0.0f64;
    let mut sum = 0.0;
    let mut n = 0usize;
    for k in 0..a.frames() {
        let shift = a.positions[k][thorax] - a.positions[k][upperback];
        let pairs = SAME_POINT.iter().map(|p| (p, Vector3::zeros()));
        let upper = ABOVE_THORAX.iter().map(|p| (p, shift));
        for (&(bn, an), s) in pairs.chain(upper) {
            let d = (pos(&b, k + 1, bn) - (pos(&a, k, an) - s)).norm();
            worst_pos = worst_pos.max(d);
            sum += d;
            n += 1;
        }
    }
    let mut worst_rot = 0.0f64;
    for k in 0..a.frames() {
        for &(bn, an) in &SAME_ROTATION {
            let (bj, aj) = (b.joint(bn).unwrap(), a.joint(an).unwrap());
            worst_rot = worst_rot.max(b.rotations[k + 1][bj].angle_to(&a.rotations[k][aj]));
        }
    }
    eprintln!(
        "01_01 BVH vs ASF/AMC over {} frames, {} joints: mean {:.2e} m, max {:.2e} m; \
         rotations max {:.2e} deg",
        a.frames(),
        SAME_POINT.len() + ABOVE_THORAX.len(),
        sum / n as f64,
        worst_pos,
        worst_rot.to_degrees()
    );
    // The BVH prints 4–5 decimals, so agreement is to rounding: far inside
    // the couple of centimetres a wrong convention would stay under.
    assert!(worst_pos < 1e-3, "{worst_pos} m");
    assert!(worst_rot.to_degrees() < 0.01, "{worst_rot} rad");
}

// ------------------------------------------------------- robustness ----

/// Tokens that steer a mangled file into the parsers' corners.
const NASTY: [&str; 20] = [
    "{",
    "}",
    "JOINT x",
    "End Site",
    "OFFSET",
    "CHANNELS 99",
    "ROOT",
    "MOTION",
    "Frames: 99999999999",
    "inf",
    "NaN",
    "-1e309",
    "1e308",
    "begin",
    "end",
    ":hierarchy",
    "root",
    "dof rx rx",
    "axis 0 0 0 XXY",
    "\n",
];

#[derive(Debug, Clone)]
enum Mutation {
    Truncate(usize),
    Delete(usize, usize),
    Insert(usize, usize),
    Replace(usize, u8),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), 1..64usize).prop_map(|(a, n)| Mutation::Delete(a, n)),
        (any::<usize>(), 0..NASTY.len()).prop_map(|(a, k)| Mutation::Insert(a, k)),
        (any::<usize>(), 32..127u8).prop_map(|(a, c)| Mutation::Replace(a, c)),
    ]
}

/// Applies mutations to an ASCII text (so every byte index is a boundary).
fn mangle(text: &str, muts: &[Mutation]) -> String {
    let mut s = text.as_bytes().to_vec();
    for m in muts {
        let at = |i: usize| i % (s.len() + 1);
        match *m {
            Mutation::Truncate(i) => s.truncate(at(i)),
            Mutation::Delete(i, n) => {
                let a = at(i);
                let b = (a + n).min(s.len());
                s.drain(a..b);
            }
            Mutation::Insert(i, k) => {
                let a = at(i);
                let word = format!(" {} ", NASTY[k]);
                s.splice(a..a, word.bytes());
            }
            Mutation::Replace(i, c) => {
                if !s.is_empty() {
                    let a = i % s.len();
                    s[a] = c;
                }
            }
        }
    }
    String::from_utf8(s).unwrap_or_default()
}

fn small_bvh() -> String {
    bvh_chain(&["0 0 0 0 0 0 0 0 0", "1 2 3 10 20 30 40 50 60"])
}

fn small_amc() -> &'static str {
    ":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 0 0 0 0\na 1 2 3\nb\n2\nroot 1 2 3 4 5 6\na 4 5 6\nb\n"
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn mangled_bvh_never_panics(muts in prop::collection::vec(mutation(), 1..6)) {
        let text = mangle(&small_bvh(), &muts);
        if let Err(e) = parse_bvh(&text, "m.bvh", Units::Detect) {
            prop_assert!(e.to_string().starts_with("m.bvh"), "{}", e);
        }
    }

    #[test]
    fn mangled_asf_amc_never_panics(
        asf_muts in prop::collection::vec(mutation(), 0..4),
        amc_muts in prop::collection::vec(mutation(), 0..4),
    ) {
        let asf_text = mangle(&asf("1 0 0", "0 0 20", "rx ry rz"), &asf_muts);
        let amc_text = mangle(small_amc(), &amc_muts);
        match parse_asf(&asf_text, "m.asf") {
            Err(e) => prop_assert!(e.to_string().starts_with("m.asf"), "{}", e),
            Ok(s) => match parse_amc(&amc_text, "m.amc", &s) {
                Err(e) => prop_assert!(e.to_string().starts_with("m.amc"), "{}", e),
                Ok(m) => {
                    let _ = asf_amc_clip(&s, &m, Units::Detect, CMU_FRAME_TIME_S);
                }
            },
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// The real excerpts, mangled: bigger inputs, the same promise.
    #[test]
    fn mangled_fixtures_never_panic(muts in prop::collection::vec(mutation(), 1..4)) {
        let bvh = std::fs::read_to_string(fixture("131_01_first20.bvh")).unwrap();
        let _ = parse_bvh(&mangle(&bvh, &muts), "m.bvh", Units::Detect);
        let asf_text = std::fs::read_to_string(fixture("11.asf")).unwrap();
        let amc_text = std::fs::read_to_string(fixture("11_01_first20.amc")).unwrap();
        if let Ok(s) = parse_asf(&mangle(&asf_text, &muts), "m.asf") {
            if let Ok(m) = parse_amc(&mangle(&amc_text, &muts), "m.amc", &s) {
                let _ = asf_amc_clip(&s, &m, Units::Detect, CMU_FRAME_TIME_S);
            }
        }
    }
}
