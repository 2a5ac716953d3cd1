//! Calibration (paper sections 2.3-2.4): the plank frame that ties every
//! sensor filter to one common frame and to the camera, the reference
//! skeleton from a still stand, and sensor-to-segment mounting.
//! Planned (issues 3 and 5).
