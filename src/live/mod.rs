//! Live streaming: one fusion engine fed sample by sample, network input and
//! a browser viewer. Planned.
