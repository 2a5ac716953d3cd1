//! Motion capture in: a clip in memory ([`clip`]) read from BVH ([`bvh`]) or
//! the CMU's ASF/AMC ([`asf_amc`]), and C3D trials ([`c3d`]: points, force
//! plates, events); their faults ([`error`]) name file, line and field.

pub mod asf_amc;
pub mod bvh;
pub mod c3d;
pub mod clip;
pub mod error;
