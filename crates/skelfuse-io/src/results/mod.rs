//! The files `fuse` writes and the readers `eval` and `view` use on them:
//! joint angles ([`angles_csv`]), skeletons ([`skeleton_csv`]), events
//! ([`events_csv`]), orientations ([`quaternion_csv`]), gap-filled columns
//! for tools that cannot take gaps ([`filled_csv`]), the output instants
//! ([`grid`]), numbers and rows written fast ([`numbers`], [`rows`]), the
//! skeleton and orientations written as the fusion makes them
//! ([`streamed`]), and the run's manifest that seals them as one set
//! ([`output_set`]).

pub mod angles_csv;
pub mod events_csv;
pub mod filled_csv;
pub mod grid;
pub mod numbers;
pub mod output_set;
pub mod quaternion_csv;
pub mod rows;
pub mod skeleton_csv;
pub mod streamed;
