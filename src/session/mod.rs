//! The session folder of ../shared/spec/session-format.md (version 1):
//! manifest, IMU CSVs, Kinect CSV, reference CSV, read strictly into typed
//! structures.
