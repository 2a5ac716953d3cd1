//! Simulation: sessions with a known truth made from real motion capture
//! (IMU physics, sensor errors, a Kinect model). Planned (issue 4).
