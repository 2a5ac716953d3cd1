//! Calibration (paper sections 2.3-2.4): the plank frame that ties every
//! sensor filter to one common frame and to the camera, and the reference
//! skeleton from a still stand; without a plank step, each sensor tied to
//! the camera from the recording (`camera_tie`). The sensor-to-segment
//! mounting (`hinge`, `bones`) and the protocol's mounting as a prior on
//! the arms' bones (`mounting_prior`).

pub mod bones;
pub mod camera_tie;
pub mod hinge;
pub mod mounting_prior;
pub mod plank;
pub mod reference;
pub mod stand_prior;
