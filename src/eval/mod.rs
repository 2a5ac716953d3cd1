//! Evaluation against a gold standard: orientation error metrics (BROAD),
//! joint-angle RMSE and correlation (the paper's Table 1).

pub mod angles;
pub mod orientation;
