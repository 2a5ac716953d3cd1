//! Fusion (paper section 2.4, equations 5-6): the torso follows the camera,
//! every bone is rotated hierarchically by its sensor's rotation since the
//! reference time. Planned (issues 3 and 5).
