//! File formats at the edge of the crate: results written atomically and
//! sealed as one set by a manifest, the
//! quaternion CSV of `orient`, the BROAD ground truth, the BVH, ASF/AMC and
//! C3D motion-capture readers, the figures (joint angles over time,
//! Bland–Altman, whole skeletons at chosen instants), the HTML report, the fused result as
//! C3D and as BVH, the
//! fused result for OpenSim (TRC, MOT, OpenSense orientations), the x-IMU3
//! and Xsens device adapters, Azure Kinect body tracking; (planned) more
//! adapters (NiTE, Kinect v2, Shimmer).

pub mod angles_csv;
pub mod asf_amc;
pub mod atomic;
pub mod azure_kinect;
pub mod bland_altman;
pub mod bvh;
pub mod bvh_export;
pub mod c3d;
pub mod c3d_export;
pub mod device;
pub mod events_csv;
pub mod filled_csv;
pub mod grid;
pub mod lab_frame;
pub mod mocap_error;
pub mod opensim;
pub mod output_set;
pub mod plot;
pub mod quaternion_csv;
pub mod report;
pub mod report_html;
pub mod session_writer;
pub mod skeleton_csv;
pub mod skeleton_figure;
pub mod study_report;
pub mod ximu3;
pub mod ximu3_stream;
pub mod xsens;
