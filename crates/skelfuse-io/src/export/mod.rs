//! The fused result for other tools: C3D for Nexus, Mokka and Visual3D
//! ([`c3d`]), BVH for animation tools ([`bvh`]), TRC/MOT/OpenSense files for
//! OpenSim ([`opensim`]), all in the lab frame ([`lab_frame`]) unless the
//! camera's is asked for.

pub mod bvh;
pub mod c3d;
pub mod lab_frame;
pub mod opensim;
