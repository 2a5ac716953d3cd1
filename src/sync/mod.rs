//! Synchronisation of the sensor and camera clocks by the vertical-jump
//! landings (paper section 3.1): spike detection, per-clock offset and drift.
//! Planned (issue 3).
