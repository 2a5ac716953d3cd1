//! What a person reads: the session's report (report.md and report.json,
//! [`session`]) and its HTML rendering ([`html`]), the figures (joint angles
//! over time and the common chart look, [`plot`]; Bland–Altman,
//! [`bland_altman`]; whole skeletons at chosen instants,
//! [`skeleton_figure`]) and the study's summary ([`study`]).

pub mod bland_altman;
pub mod findings;
pub mod html;
pub mod plot;
pub mod session;
pub mod skeleton_figure;
pub mod study;
