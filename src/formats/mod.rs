//! File formats at the edge of the crate: writing results atomically, and
//! (planned) device adapters and exports (NiTE, Kinect v2, Azure Kinect,
//! Xsens, x-IMU3, Shimmer, C3D, BVH, OpenSim).
