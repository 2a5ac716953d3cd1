//! Joint angles (paper section 3.2). This module owns how the crate turns a
//! skeleton or a pair of segment orientations into knee and elbow angles:
//!
//! - [`flexion`]: the flexion of the spec's `reference.csv`, the angle
//!   between the proximal and distal bones, from joint positions (Kinect or
//!   fused skeleton), and the four column names every angles file shares.
//! - [`jcs`]: equation 7 of the paper, the joint rotation between two
//!   segment orientations, decomposed into three anatomical angles by joint
//!   coordinate systems: Grood & Suntay (1983) for the knee, the ISB
//!   recommendation (Wu et al. 2005) for the elbow.
//!
//! Conventions shared by both (details in [`jcs`]):
//!
//! - Orientations are unit quaternions that rotate segment-frame vectors into
//!   the global (camera or earth) frame, `v_global = q ⊗ v_segment ⊗ q*`, as
//!   in [`crate::orientation`].
//! - Segment frames follow the spec's sensor mounting: x along the bone
//!   toward the distal joint, z medial, y = z × x.
//! - Angles are in degrees with anatomical signs that are the same on both
//!   sides: flexion, abduction (valgus) and internal rotation / pronation are
//!   positive on the right and on the left.
//!
//! ```
//! use nalgebra::Vector3;
//! use skelfuse_core::angles::flexion_deg;
//!
//! let thigh = Vector3::new(0.0, -0.45, 0.0); // hip -> knee, straight down
//! let shank = Vector3::new(0.0, 0.0, 0.42); // knee -> foot, backwards
//! assert!((flexion_deg(thigh, shank) - 90.0).abs() < 1e-12);
//! ```

pub mod flexion;
pub mod jcs;
pub mod velocity;

pub use crate::skeleton::Side;
pub use flexion::{
    axis_flexion_deg, flexion_deg, segment_flexion_deg, FlexionAngles, FlexionColumn,
    FLEXION_COLUMNS,
};
pub use jcs::{
    compose, decompose, elbow_isb, elbow_rotation, joint_rotation, knee_grood_suntay,
    knee_rotation, JointAngles3, JointKind,
};
