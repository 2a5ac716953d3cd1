//! The skeleton model: the 15 OpenNI2/NiTE2 joints, the bones between them
//! and their hierarchy (torso -> upper arms / thighs -> forearms / shanks).
//! Planned (issue 3).
