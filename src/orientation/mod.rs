//! Orientation filters (paper section 2.2): each IMU's orientation from its
//! gyroscope and accelerometer (and optionally magnetometer) samples.
//!
//! Convention for every filter here: quaternions are `[w, x, y, z]` and rotate
//! sensor-frame vectors into the earth frame (`v_earth = q ⊗ v_sensor ⊗ q*`).
//! The earth frame has z up (gravity along −z, so a sensor at rest reads
//! +9.81 along its own up axis). With a magnetometer, x points to magnetic
//! north and y west: North-West-Up (NWU). Without one, heading is arbitrary.

pub mod madgwick;
pub mod vqf;
