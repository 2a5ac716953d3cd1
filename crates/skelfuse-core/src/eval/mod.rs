//! Evaluation against a gold standard: orientation error metrics (BROAD),
//! joint-angle RMSE and correlation (the paper's Table 1), and their
//! summary over a study's sessions, and the instants a figure of whole
//! skeletons shows.

pub mod angles;
pub mod instants;
pub mod orientation;
pub mod study;
