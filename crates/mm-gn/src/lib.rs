//! # mm-gn: magnetic field sequence matching by Gauss-Newton
//!
//! Lays the last few metres of measured field `[m_h, m_v]`, placed along the INS track,
//! onto a [`mag_map::MagMap`] by the rigid transform `xi = [p_x0, p_y0, dphi]` that fits
//! best (the paper's eqs. 16-24).

// `!(x <= limit)` is used on purpose throughout: a NaN must fail every check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod error;
mod matcher;
mod sequence;

pub use error::MmError;
pub use matcher::{Match, Matcher, MatcherConfig, Prior, RejectReason, Verdict};
pub use sequence::{SeqPoint, Sequence, SequenceConfig};
