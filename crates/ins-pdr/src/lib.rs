//! # ins-pdr: INS-based pedestrian dead reckoning for smartphones
//!
//! Turns a phone's gyroscope, accelerometer and magnetometer samples (Android body axes)
//! into a navigation state in a local East-North-Up frame and a heading-free magnetic
//! feature `[m_h, m_v]` (the paper's sections 2.1-2.2). Pure library: no files, no
//! printing.

mod types;

pub use types::{ImuSample, MagSample, Vec3Sample};
