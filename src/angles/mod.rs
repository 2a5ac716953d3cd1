//! Joint angles (paper section 3.2): flexion from bone vectors, and the
//! quaternion joint rotation of equation 7 decomposed (Grood & Suntay, ISB).
//! Planned (issue 3).
