//! # fusion: the INS/MM integrated navigator
//!
//! Joins `ins-pdr` and `mm-gn`: accepted magnetic matches enter the INS error EKF as
//! position measurements (the paper's eqs. 25-27). [`metrics`] measures solutions
//! against ground truth as `shared/docs/evaluation.md` defines it.

pub mod metrics;
