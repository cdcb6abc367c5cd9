//! # baselines: what a user would pick instead
//!
//! A particle filter on single-point magnetic likelihood, a gait (step-and-heading) PDR,
//! and an exhaustive grid search of the matching cost, behind the same runner as `fusion`.

pub mod gait_pdr;

pub use gait_pdr::{GaitOutput, GaitPdr, GaitPdrConfig};
