//! Calibration (paper sections 2.3-2.4): the plank frame that ties every
//! sensor filter to one common frame and to the camera, and the reference
//! skeleton from a still stand. (Sensor-to-segment mounting: issue 5; the
//! protocol's mounting as a prior on the arms' bones: `mounting_prior`.)

pub mod bones;
pub mod hinge;
pub mod mounting_prior;
pub mod plank;
pub mod reference;
pub mod stand_prior;
