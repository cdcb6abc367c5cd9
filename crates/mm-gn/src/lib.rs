//! # mm-gn: magnetic field sequence matching by Gauss-Newton
//!
//! Lays the last few metres of measured field `[m_h, m_v]`, placed along the INS track,
//! onto a [`mag_map::MagMap`] by the rigid transform `xi = [p_x0, p_y0, dphi]` that fits
//! best (the paper's section 2.3.2, eqs. 12-24), and says whether the fit can be trusted.
//!
//! * [`Sequence`] (eq. 12) is fed every magnetometer sample with the INS position of that
//!   instant. It keeps a point every 0.1 m of *travelled distance* (position and time
//!   interpolated by distance between the two bracketing samples, the feature averaged
//!   over the 0.1 m around the point, [`FeatureFilter::BinMean`], or interpolated as in
//!   the paper, [`FeatureFilter::Interpolate`]; standing still adds nothing), a sliding
//!   7 m window in a ring buffer allocated once, and returns `true`
//!   from [`Sequence::push`] when a match is due (window full, then every metre).
//!   [`Sequence::with_history`] also keeps a longer track behind the window, for
//!   [`Matcher::match_history`].
//! * [`Matcher`] minimises eq. 17 by Gauss-Newton (eqs. 19-24) from the INS's own
//!   placement (`xi = 0`), with Levenberg-Marquardt damping whenever a step would raise
//!   the cost. Map values and gradients come from [`mag_map::MagMap::sample`] only;
//!   points on uncovered cells are left out. It runs coarse-to-fine over pyramid levels
//!   (`&pyramid.levels` of a [`mag_map::MapPyramid`], level 0 = full resolution), as
//!   Hector SLAM does. Optional: a Huber loss, an additive offset per channel
//!   estimated jointly (`xi` then has five parameters) for a magnetometer that reads a
//!   few µT off, and an along-track scale of the sequence about its newest point
//!   ([`MatcherConfig::estimate_scale`], with a prior on `ln s`) for a walked distance a
//!   few per cent off (`xi` then has four parameters, six with the offsets; measured:
//!   no gain on the real sets, docs/results.md), and relative weights of the two
//!   channels ([`MatcherConfig::channel_weights`], with an optional per-channel
//!   covariance; measured: more true IPIN accepts, no closed-loop gain). Buffers are
//!   reused: after the first match of a given length nothing is allocated.
//!
//! ## Rotation centre: the newest point
//!
//! Eq. 18 rotates about the map origin, which couples `dphi` with the shift through a
//! lever arm of the distance to the origin (100 m in a mall). Here the sequence turns
//! about its **newest point** `c` instead: `P_k(xi) = R(dphi) (P_k - c) + c + [p_x0, p_y0]`.
//! The lever arm is then at most the window length (7 m), and, unlike the centroid,
//! the newest point is the one the fusion layer uses: its matched position is simply
//! [`Match::position_m`] `= c + [p_x0, p_y0]`, its covariance is the shift block of
//! [`Match::covariance`] with no lever-arm propagation, and the jump gate compares that
//! shift directly with the INS position covariance at the same instant. (Gauss-Newton
//! steps do not depend on the choice: the two parameterisations differ by a linear
//! change of variables, and the LM damping is scaled by `diag(H)`.)
//!
//! ## Beyond the paper, by measurement (docs/results.md, `## mm-gn`)
//!
//! * The sequence averages the feature over the 0.1 m around each point
//!   ([`FeatureFilter::BinMean`]) instead of interpolating it at the point: with a sample
//!   every 2.5 cm the paper's interpolation uses one sample in four. On the synthetic
//!   fields (0.4 µT per sample) this took ±2 m / ±10° recovery to < 0.1 m and < 1° from
//!   97.0 % to 99.8 % (median σ of the rotation 0.34° → 0.16°).
//! * Coarse levels estimate the shift only; `dphi` is estimated on level 0 (a smoothed
//!   map says little about rotation; letting it turn there sent many starts astray).
//! * With a [`Prior`], the descent starts on the coarsest level whose cell is at most
//!   half the prior standard deviation (a well-known position is matched on level 0
//!   alone), and if the prior is wide (2 σ ≥ 1 m) the cost of pure shifts is first
//!   evaluated on a 1 m grid out to ±2 σ on the coarsest level; the descent runs from the
//!   four cheapest cells and the best result wins. This took recovery of ±5 m
//!   displacements from 72 % (pyramid alone) to 99.5 %.
//!
//! ## Verdict
//!
//! Every match returns a [`Match`] with a [`Verdict`]; the first failed check names the
//! [`RejectReason`], in this order: fewer than `min_points` finite points
//! (`TooFewPoints`); under `min_covered_fraction` of them on covered cells at the optimum
//! (`TooFewCoveredPoints`); a measured profile that barely varies (`FlatProfile`:
//! nothing to locate); `H` singular or with a reciprocal condition number under
//! `min_rcond` (`IllConditioned`); the descent on level 0 did not meet its step tolerance
//! (`NotConverged`); RMS residual above `max_rms_residual_ut` (`ResidualTooHigh`); the
//! map explains under `min_explained_fraction` of the profile's variance (`PoorFit`);
//! optionally, a cost at the optimum above `max_cost_contrast` times the median cost 3 m
//! around it (`LowContrast`, off by default); the search found a distinct solution (more
//! than `distinct_m` away) whose cost is within a factor `min_runner_up_ratio` of the
//! best (`Ambiguous`); position standard deviation from `σ² H⁻¹` above
//! `max_position_sigma_m` (`Uncertain`); that standard deviation times the RMS residual
//! (times the prior's standard deviation when it exceeds 1 m) above
//! `max_sigma_residual_ut_m` (`LowSignificance`: a fit too loose for its residual; this
//! is what rejects sequences from elsewhere without an absolute µT limit); an estimated
//! offset above
//! `max_offset_ut` (`OffsetTooLarge`); and the Mahalanobis distance of the shift against
//! the prior (plus the match's own covariance) beyond `gate_chi2`, or `dphi` beyond 3 σ
//! of the prior heading (`JumpTooLarge`). `σ²` is the residual variance
//! `SSR / (2 n - parameters)`. Calls that cannot be answered at all (no map levels,
//! mismatched lengths, an invalid prior or configuration) are an [`MmError`].
//!
//! ## Example
//!
//! ```
//! use mag_map::{MagMap, MapPyramid};
//! use mm_gn::{Matcher, MatcherConfig, Prior, Sequence, SequenceConfig};
//!
//! // A 20 m x 20 m map at 0.1 m of a smooth field with a few µT per metre.
//! let field = |x: f64, y: f64| {
//!     [
//!         25.0 + 3.0 * (1.3 * x).sin() * (0.9 * y).cos() + 2.0 * (0.7 * y + 0.5 * x).sin(),
//!         -43.0 + 2.5 * (1.1 * x - 0.4 * y).cos() + 2.0 * (1.7 * y).sin(),
//!     ]
//! };
//! let map = MagMap::from_fn(0.0, 0.0, 0.1, 201, 201, |x, y| {
//!     let m = field(x, y);
//!     [m[0] as f32, m[1] as f32]
//! })
//! .unwrap();
//! let pyramid = MapPyramid::build(&map, 4);
//!
//! // Walk an L: 4 m east, then 3.55 m north, a sample every 2.5 cm (the point at 7.5 m is
//! // complete when its 0.1 m averaging bin is). The INS believes it is 0.4 m west and
//! // 0.3 m north of where it really is.
//! let mut seq = Sequence::new(SequenceConfig::default()).unwrap();
//! let ins_error = [-0.4, 0.3];
//! let mut due = false;
//! for k in 0..=302 {
//!     let s = 0.025 * k as f64;
//!     let truth = if s <= 4.0 { [8.0 + s, 8.0] } else { [12.0, 8.0 + (s - 4.0)] };
//!     let ins = [truth[0] + ins_error[0], truth[1] + ins_error[1]];
//!     due |= seq.push(s / 1.2, ins, field(truth[0], truth[1])).unwrap();
//! }
//! assert!(due && seq.is_full());
//!
//! let mut matcher = Matcher::new(MatcherConfig::default()).unwrap();
//! let m = matcher
//!     .match_sequence(&pyramid.levels, &seq, Some(&Prior::isotropic(0.5)))
//!     .unwrap();
//! assert!(m.verdict.is_accepted(), "{:?}", m.verdict);
//! // The newest point, moved onto the map: close to the true [12.0, 11.5].
//! assert!((m.position_m[0] - 12.0).abs() < 0.05 && (m.position_m[1] - 11.5).abs() < 0.05);
//! assert!(m.xi[2].abs() < 0.01); // no rotation error was introduced
//! ```

// `!(x <= limit)` is used on purpose throughout: a NaN must fail every check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod error;
mod matcher;
mod rigid;
mod sequence;

pub use error::MmError;
pub use matcher::{CoveredTrials, Match, Matcher, MatcherConfig, Prior, RejectReason, Verdict};
pub use rigid::Rigid2;
pub use sequence::{FeatureFilter, SeqPoint, Sequence, SequenceConfig};
