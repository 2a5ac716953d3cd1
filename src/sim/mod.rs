//! Simulation: sessions with a known truth made from real motion capture
//! (IMU physics, sensor errors, a Kinect model). The clip type is here; the
//! simulator itself is planned (issue 4).

pub mod clip;
