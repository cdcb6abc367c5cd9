//! The 15-state error-state extended Kalman filter (eqs. 2-3).
//!
//! State (eq. 2), errors defined as estimate minus truth:
//! `δx = [δr_n (POS), δv_n (VEL), ψ (ATT), δb_g (BG), δb_a (BA)]`, with the attitude error
//! `ψ` in the n-frame such that `ĉ_nb = (I - ψ×) c_nb`.
//!
//! Continuous error model (Earth rotation neglected, as the mechanization):
//! ```text
//! δṙ = δv
//! δv̇ = (f_n×) ψ − c_nb δb_a
//! ψ̇  = c_nb δb_g
//! δḃ_g = w_bg,  δḃ_a = w_ba        (random walks)
//! ```
//! Velocity and attitude are driven by the accelerometer and gyro white noise (velocity
//! and angle random walk). The biases are modelled as **random walks** (not Gauss-Markov):
//! a phone's residual biases are nearly constant over a walk, and a random walk lets the
//! filter follow slow changes without a correlation time to tune.
//!
//! Discretisation: `Φ = I + F Δt` (first order), `Q = diag(0, N_a² Δt I, N_g² Δt I,
//! q_bg² Δt I, q_ba² Δt I)`. [`ErrorEkf::predict`] computes `Φ P Φᵀ + Q` block-sparsely
//! on the upper block triangle (about 1 000 flops instead of 7 000);
//! [`ErrorEkf::accumulate`] multiplies epoch transitions together instead (about 60
//! flops) and [`ErrorEkf::flush`] propagates once over the interval, which the
//! [`crate::Pdr`] uses to propagate the covariance at a lower rate than the
//! mechanization (`PdrConfig::cov_interval_s`); [`transition_matrix`] gives the dense `Φ`
//! for checking. Updates use the Joseph form `(I − K H) P (I − K H)ᵀ + K R Kᵀ` and return the
//! error estimate, which the caller injects into the [`crate::Ins`] and thereby resets
//! (the filter itself keeps no error mean: it is zero between updates). `P Hᵀ` and the
//! innovation covariance sum over the columns of `H` with a non-zero entry only (a
//! position measurement touches 2-3 of the 15 states).

use std::ops::Range;

use nalgebra::{Cholesky, Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::attitude::skew;
use crate::error::{InsPdrError, Result};

/// Number of error states.
pub const N_STATES: usize = 15;
/// Position error block, n-frame, m.
pub const POS: Range<usize> = 0..3;
/// Velocity error block, n-frame, m/s.
pub const VEL: Range<usize> = 3..6;
/// Attitude error block `ψ`, n-frame, rad.
pub const ATT: Range<usize> = 6..9;
/// Gyro bias error block, body frame, rad/s.
pub const BG: Range<usize> = 9..12;
/// Accelerometer bias error block, body frame, m/s².
pub const BA: Range<usize> = 12..15;

/// How a measurement update computes the new covariance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CovarianceForm {
    /// The Joseph form `(I − KH) P (I − KH)ᵀ + K R Kᵀ` (the filter's default): keeps `P`
    /// positive semi-definite against rounding.
    #[default]
    Joseph,
    /// The short form `P − K S Kᵀ`: equal up to rounding, about a quarter of the cost
    /// ([`ErrorEkf::update_gated_short`]).
    Short,
}

/// Error state vector.
pub type StateVec = SVector<f64, N_STATES>;
/// Error state covariance.
pub type StateCov = SMatrix<f64, N_STATES, N_STATES>;

/// IMU noise model of the filter. Defaults are a mid-range phone IMU with the white
/// noise inflated about 3x over the datasheet to cover what the model leaves out (scale
/// factor, axis misalignment, vibration, sampling jitter).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuNoise {
    /// Gyro angle random walk, rad/s/√Hz. Default 0.03 °/s/√Hz (datasheet ~0.01).
    pub gyro_noise_rad_s_sqrt_hz: f64,
    /// Accelerometer velocity random walk, m/s²/√Hz. Default 600 µg/√Hz (datasheet ~200).
    pub accel_noise_m_s2_sqrt_hz: f64,
    /// Gyro bias random walk, rad/s/√s. Default 1e-4 (≈ 0.34 °/s per hour^½): a phone
    /// gyro's bias wanders (temperature, hand-held), and with the 2e-5 of a steadier
    /// sensor the filter's bias estimate froze after the first stops, so ZARU and the
    /// matches could no longer correct it (IPIN 2023 INS-only mean 6.2 / 16.0 m with
    /// 2e-5, 5.4 / 4.1 m with 1e-4; sweep in docs/results.md, `### Gyro bias random walk`).
    pub gyro_bias_rw_rad_s_sqrt_s: f64,
    /// Accelerometer bias random walk, m/s²/√s. Default 2e-4 m/s²/√s.
    pub accel_bias_rw_m_s2_sqrt_s: f64,
}

impl Default for ImuNoise {
    fn default() -> Self {
        Self {
            gyro_noise_rad_s_sqrt_hz: 0.03f64.to_radians(),
            accel_noise_m_s2_sqrt_hz: 600e-6 * 9.80665,
            gyro_bias_rw_rad_s_sqrt_s: 1e-4,
            accel_bias_rw_m_s2_sqrt_s: 2e-4,
        }
    }
}

/// Initial standard deviations of the error state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialSigmas {
    /// Horizontal and vertical position, m. Default 0.1.
    pub pos_m: f64,
    /// Velocity, m/s. Default 0.05 (the walk starts at rest).
    pub vel_m_s: f64,
    /// Roll and pitch, rad. Default 1°.
    pub roll_pitch_rad: f64,
    /// Heading, rad. Default 2°.
    pub heading_rad: f64,
    /// Gyro bias, rad/s. Default 0.3 °/s (residual bias of a phone, 0.05-0.2 °/s).
    pub gyro_bias_rad_s: f64,
    /// Accelerometer bias, m/s². Default 30 mg (a phone's ~20 mg).
    pub accel_bias_m_s2: f64,
}

impl Default for InitialSigmas {
    fn default() -> Self {
        Self {
            pos_m: 0.1,
            vel_m_s: 0.05,
            roll_pitch_rad: 1.0f64.to_radians(),
            heading_rad: 2.0f64.to_radians(),
            gyro_bias_rad_s: 0.3f64.to_radians(),
            accel_bias_m_s2: 0.03 * 9.80665,
        }
    }
}

/// Result of one measurement update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateOutcome {
    /// Estimated error state to inject (estimate minus truth).
    pub dx: StateVec,
    /// Squared Mahalanobis distance of the innovation, `zᵀ S⁻¹ z`.
    pub mahalanobis2: f64,
}

/// The error-state EKF: covariance, noise model and the generic update.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorEkf {
    p: StateCov,
    noise: ImuNoise,
    /// Transitions accumulated since `p` was last propagated.
    pending: Transition,
    /// `p` with `pending` applied, kept by [`ErrorEkf::mahalanobis2_keeping`] until `p`
    /// or `pending` change: the propagation the next flush or update would compute
    /// (the same numbers), used instead of computing it again.
    flushed: Option<StateCov>,
    /// A second covariance that takes the same propagations and updates as `p` (the same
    /// `H`, `R`, its own gain) but only the changes made through
    /// [`ErrorEkf::modify_each`] that say so: the covariance without a process noise the
    /// caller adds to `p` alone ([`ErrorEkf::enable_shadow`]). `None` (the default): off.
    shadow: Option<Box<StateCov>>,
    /// While set (and a shadow is kept), updates take their gain from the shadow
    /// covariance ([`ErrorEkf::set_shadow_gain`]).
    shadow_gain: bool,
}

/// Dense discrete transition matrix `Φ = I + F Δt` for attitude `c_nb` and
/// bias-compensated n-frame specific force `f_n` (see the module docs).
pub fn transition_matrix(c_nb: &Matrix3<f64>, f_n: &Vector3<f64>, dt_s: f64) -> StateCov {
    let mut phi = StateCov::identity();
    phi.fixed_view_mut::<3, 3>(POS.start, VEL.start)
        .copy_from(&(Matrix3::identity() * dt_s));
    phi.fixed_view_mut::<3, 3>(VEL.start, ATT.start)
        .copy_from(&(skew(f_n) * dt_s));
    phi.fixed_view_mut::<3, 3>(VEL.start, BA.start)
        .copy_from(&(-c_nb * dt_s));
    phi.fixed_view_mut::<3, 3>(ATT.start, BG.start)
        .copy_from(&(c_nb * dt_s));
    phi
}

/// Product `Φ_N ⋯ Φ_1` of epoch transitions `Φ_k = I + F_k Δt_k`, kept in its 3 × 3
/// blocks. Every `Φ_k` is block upper unitriangular with `Φ[POS,VEL] = Δt I`,
/// `Φ[VEL,ATT] = (f_n×) Δt`, `Φ[VEL,BA] = −c_nb Δt`, `Φ[ATT,BG] = c_nb Δt`, and so is the
/// product, with `Φ[POS,VEL] = (Σ Δt) I`, the blocks named below and `Φ[ATT,BA] = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Transition {
    /// `Σ Δt`, s: `Φ[POS,VEL]` over `I`, and the interval of the process noise.
    dt_s: f64,
    /// `Φ[POS,ATT]`, `Φ[POS,BG]`, `Φ[POS,BA]` (zero for a single epoch).
    pos_att: Matrix3<f64>,
    pos_bg: Matrix3<f64>,
    pos_ba: Matrix3<f64>,
    /// `Φ[VEL,ATT]`, `Φ[VEL,BG]` (zero for a single epoch), `Φ[VEL,BA]`.
    vel_att: Matrix3<f64>,
    vel_bg: Matrix3<f64>,
    vel_ba: Matrix3<f64>,
    /// `Φ[ATT,BG]`.
    att_bg: Matrix3<f64>,
    epochs: usize,
}

impl Default for Transition {
    fn default() -> Self {
        let z = Matrix3::zeros();
        Self {
            dt_s: 0.0,
            pos_att: z,
            pos_bg: z,
            pos_ba: z,
            vel_att: z,
            vel_bg: z,
            vel_ba: z,
            att_bg: z,
            epochs: 0,
        }
    }
}

impl Transition {
    /// `self ← Φ self` with the epoch's `Φ = I + F Δt` (the newer transition on the left).
    fn push(&mut self, c_nb: &Matrix3<f64>, f_n: &Vector3<f64>, dt_s: f64) {
        let a = skew(f_n) * dt_s; // Φ[VEL, ATT]
        let cg = c_nb * dt_s; // Φ[ATT, BG]
        if self.epochs > 0 {
            // Row POS gains Δt × row VEL, row VEL gains Φ[VEL,ATT] × row ATT (old rows).
            self.pos_att += self.vel_att * dt_s;
            self.pos_bg += self.vel_bg * dt_s;
            self.pos_ba += self.vel_ba * dt_s;
            self.vel_bg += a * self.att_bg;
        }
        self.vel_att += a;
        self.vel_ba -= cg; // −c_nb Δt
        self.att_bg += cg;
        self.dt_s += dt_s;
        self.epochs += 1;
    }

    /// `P ← Φ (P + a Q) Φᵀ + (1 − a) Q` with `a = (N − 1) / 2N` (see
    /// [`ErrorEkf::accumulate`]), in place: `M = Φ P` by block rows, then `M Φᵀ` by
    /// block columns, each on the upper block triangle only, then mirrored.
    fn propagate(&self, p: &mut StateCov, noise: &ImuNoise) {
        let t = self.dt_s;
        let q = [
            (VEL.start, noise.accel_noise_m_s2_sqrt_hz.powi(2) * t),
            (ATT.start, noise.gyro_noise_rad_s_sqrt_hz.powi(2) * t),
            (BG.start, noise.gyro_bias_rw_rad_s_sqrt_s.powi(2) * t),
            (BA.start, noise.accel_bias_rw_m_s2_sqrt_s.powi(2) * t),
        ];
        let n = self.epochs.max(1) as f64;
        let a = (n - 1.0) / (2.0 * n);
        if a > 0.0 {
            for &(k0, qk) in &q {
                for k in k0..k0 + 3 {
                    p[(k, k)] += a * qk;
                }
            }
        }
        // Single epoch: the POS row has no ATT/BG/BA blocks, VEL no BG block.
        let full = self.epochs > 1;
        // Rows (M = Φ P), in the order POS, VEL, ATT so each reads the old rows below.
        // POS: all columns.
        let mut d0 = p.fixed_view::<3, 15>(VEL.start, 0) * t;
        if full {
            d0 += self.pos_att * p.fixed_view::<3, 15>(ATT.start, 0)
                + self.pos_bg * p.fixed_view::<3, 15>(BG.start, 0)
                + self.pos_ba * p.fixed_view::<3, 15>(BA.start, 0);
        }
        let mut r = p.fixed_view_mut::<3, 15>(POS.start, 0);
        r += d0;
        // VEL: columns from VEL on.
        let mut d1 = self.vel_att * p.fixed_view::<3, 12>(ATT.start, VEL.start)
            + self.vel_ba * p.fixed_view::<3, 12>(BA.start, VEL.start);
        if full {
            d1 += self.vel_bg * p.fixed_view::<3, 12>(BG.start, VEL.start);
        }
        let mut r = p.fixed_view_mut::<3, 12>(VEL.start, VEL.start);
        r += d1;
        // ATT: columns from ATT on.
        let d2 = self.att_bg * p.fixed_view::<3, 9>(BG.start, ATT.start);
        let mut r = p.fixed_view_mut::<3, 9>(ATT.start, ATT.start);
        r += d2;
        // Columns (P' = M Φᵀ), rows up to the diagonal block, order POS, VEL, ATT.
        let mut e0 = p.fixed_view::<3, 3>(POS.start, VEL.start) * t;
        if full {
            e0 += p.fixed_view::<3, 3>(POS.start, ATT.start) * self.pos_att.transpose()
                + p.fixed_view::<3, 3>(POS.start, BG.start) * self.pos_bg.transpose()
                + p.fixed_view::<3, 3>(POS.start, BA.start) * self.pos_ba.transpose();
        }
        let mut c = p.fixed_view_mut::<3, 3>(POS.start, POS.start);
        c += e0;
        let mut e1 = p.fixed_view::<6, 3>(POS.start, ATT.start) * self.vel_att.transpose()
            + p.fixed_view::<6, 3>(POS.start, BA.start) * self.vel_ba.transpose();
        if full {
            e1 += p.fixed_view::<6, 3>(POS.start, BG.start) * self.vel_bg.transpose();
        }
        let mut c = p.fixed_view_mut::<6, 3>(POS.start, VEL.start);
        c += e1;
        let e2 = p.fixed_view::<9, 3>(POS.start, BG.start) * self.att_bg.transpose();
        let mut c = p.fixed_view_mut::<9, 3>(POS.start, ATT.start);
        c += e2;
        for &(k0, qk) in &q {
            for k in k0..k0 + 3 {
                p[(k, k)] += (1.0 - a) * qk;
            }
        }
        // Mirror the upper triangle (the diagonal blocks symmetrised through it).
        for j in 0..N_STATES {
            let block_end = (j / 3 + 1) * 3;
            for i in j + 1..block_end {
                let v = 0.5 * (p[(i, j)] + p[(j, i)]);
                p[(i, j)] = v;
                p[(j, i)] = v;
            }
            for i in block_end..N_STATES {
                p[(i, j)] = p[(j, i)];
            }
        }
    }
}

impl ErrorEkf {
    /// A filter with covariance `p0` (symmetrised).
    pub fn new(p0: StateCov, noise: ImuNoise) -> Result<Self> {
        if !p0.iter().all(|v| v.is_finite()) {
            return Err(InsPdrError::InvalidInput(
                "initial covariance not finite".into(),
            ));
        }
        Ok(Self {
            p: 0.5 * (p0 + p0.transpose()),
            noise,
            pending: Transition::default(),
            flushed: None,
            shadow: None,
            shadow_gain: false,
        })
    }

    /// Starts the shadow covariance ([`ErrorEkf::shadow_covariance`]) as a copy of the
    /// current one (after flushing).
    pub fn enable_shadow(&mut self) {
        self.flush();
        self.shadow = Some(Box::new(self.p));
    }

    /// While `on` (and a shadow is kept), every update takes the gate and the gain
    /// `K = P̃ Hᵀ (H P̃ Hᵀ + R)⁻¹` of the shadow covariance `P̃` instead of the
    /// covariance's own: the update corrects the state as it would without the noise the
    /// shadow leaves out. The covariance takes the Joseph form of that gain,
    /// `(I − KH) P (I − KH)ᵀ + K R Kᵀ` (right for any gain), the shadow its own
    /// (optimal) update. Off by default; without a shadow it changes nothing.
    pub fn set_shadow_gain(&mut self, on: bool) {
        self.shadow_gain = on;
    }

    /// Whether a shadow covariance is kept ([`ErrorEkf::enable_shadow`]).
    pub fn has_shadow(&self) -> bool {
        self.shadow.is_some()
    }

    /// The shadow covariance as of the last propagation (as [`ErrorEkf::covariance`]).
    pub fn shadow(&self) -> Option<&StateCov> {
        self.shadow.as_deref()
    }

    /// The shadow covariance with the pending transition applied (a copy), if enabled:
    /// the covariance as it would be without the changes [`ErrorEkf::modify_each`] made
    /// to the main one alone.
    pub fn shadow_covariance(&self) -> Option<StateCov> {
        let mut p = **self.shadow.as_ref()?;
        if self.pending.epochs > 0 {
            self.pending.propagate(&mut p, &self.noise);
        }
        Some(p)
    }

    /// [`ErrorEkf::mahalanobis2`] with the shadow covariance (`None` when off).
    pub fn shadow_mahalanobis2<const M: usize>(
        &self,
        z: &SVector<f64, M>,
        h: &SMatrix<f64, M, N_STATES>,
        r: &SMatrix<f64, M, M>,
    ) -> Option<Result<f64>> {
        let p = self.shadow_covariance()?;
        Some(gate_statistic(&p, z, h, r))
    }

    /// Applies `f(p, shadow)` to the covariance (`shadow` false) and, if enabled, to the
    /// shadow covariance (`shadow` true), after flushing; both symmetrised.
    pub fn modify_each(&mut self, mut f: impl FnMut(&mut StateCov, bool)) {
        self.flush();
        let mut p = self.p;
        f(&mut p, false);
        self.p = 0.5 * (p + p.transpose());
        self.flushed = None;
        if let Some(s) = self.shadow.as_mut() {
            let mut q = **s;
            f(&mut q, true);
            **s = 0.5 * (q + q.transpose());
        }
    }

    /// A filter with a diagonal initial covariance from standard deviations. The heading
    /// sigma goes on the vertical attitude error, roll/pitch on the horizontal ones.
    pub fn from_sigmas(s: &InitialSigmas, noise: ImuNoise) -> Result<Self> {
        let mut p = StateCov::zeros();
        let set = |p: &mut StateCov, r: Range<usize>, sig: [f64; 3]| {
            for (i, s) in r.zip(sig) {
                p[(i, i)] = s * s;
            }
        };
        set(&mut p, POS, [s.pos_m; 3]);
        set(&mut p, VEL, [s.vel_m_s; 3]);
        set(
            &mut p,
            ATT,
            [s.roll_pitch_rad, s.roll_pitch_rad, s.heading_rad],
        );
        set(&mut p, BG, [s.gyro_bias_rad_s; 3]);
        set(&mut p, BA, [s.accel_bias_m_s2; 3]);
        Self::new(p, noise)
    }

    /// The covariance as of the last propagation: transitions accumulated since (see
    /// [`ErrorEkf::accumulate`]) are not in it until [`ErrorEkf::flush`];
    /// [`ErrorEkf::current_covariance`] gives the current one without flushing.
    pub fn covariance(&self) -> &StateCov {
        &self.p
    }

    /// Replaces the covariance (symmetrised) as the covariance *now*: a pending
    /// transition is dropped (flush before reading the covariance to modify it).
    ///
    /// A shadow covariance ([`ErrorEkf::enable_shadow`]) takes the same change
    /// (`p − covariance()` added); for changes that are not additive use
    /// [`ErrorEkf::modify_each`].
    pub fn set_covariance(&mut self, p: StateCov) {
        let p = 0.5 * (p + p.transpose());
        if let Some(s) = self.shadow.as_mut() {
            let d = p - self.p;
            **s += d;
        }
        self.p = p;
        self.pending = Transition::default();
        self.flushed = None;
    }

    /// The noise model.
    pub fn noise(&self) -> &ImuNoise {
        &self.noise
    }

    /// Time update `P ← Φ P Φᵀ + Q` over `dt_s` (eq. 3), block-sparse, applied at once
    /// (together with any transitions pending from [`ErrorEkf::accumulate`]).
    pub fn predict(&mut self, c_nb: &Matrix3<f64>, f_n: &Vector3<f64>, dt_s: f64) {
        self.accumulate(c_nb, f_n, dt_s);
        self.flush();
    }

    /// Multiplies the epoch's transition `Φ = I + F Δt` into the pending transition
    /// without touching the covariance (about 60 flops); [`ErrorEkf::flush`] applies the
    /// product. Propagating once over `N` epochs with `Φ_N ⋯ Φ_1` is exact for the
    /// transition; the process noise `Q` of the interval (`Σ Δt` times the densities) is
    /// split so that the fraction `(N − 1) / 2N`, the mean share of the interval it would
    /// have been propagated over, goes in before the product and the rest after:
    /// `P ← Φ (P + a Q) Φᵀ + (1 − a) Q`. `N = 1` is the plain `Φ P Φᵀ + Q`.
    pub fn accumulate(&mut self, c_nb: &Matrix3<f64>, f_n: &Vector3<f64>, dt_s: f64) {
        self.pending.push(c_nb, f_n, dt_s);
        self.flushed = None;
    }

    /// Number of epochs accumulated since the covariance was last propagated.
    pub fn pending_epochs(&self) -> usize {
        self.pending.epochs
    }

    /// Time accumulated since the covariance was last propagated, s.
    pub fn pending_s(&self) -> f64 {
        self.pending.dt_s
    }

    /// Applies the pending transition to the covariance (no-op when none is pending).
    pub fn flush(&mut self) {
        if self.pending.epochs == 0 {
            return;
        }
        match self.flushed.take() {
            Some(p) => self.p = p,
            None => self.pending.propagate(&mut self.p, &self.noise),
        }
        if let Some(s) = self.shadow.as_mut() {
            self.pending.propagate(s, &self.noise);
        }
        self.pending = Transition::default();
    }

    /// Adds `var_m2` to both horizontal position variances (after flushing): a
    /// process-noise term outside the IMU model, e.g. per distance walked.
    pub fn add_horizontal_position_variance(&mut self, var_m2: f64) {
        if !(var_m2.is_finite() && var_m2 > 0.0) {
            return;
        }
        self.flush();
        for k in POS.start..POS.start + 2 {
            self.p[(k, k)] += var_m2;
            if let Some(s) = self.shadow.as_mut() {
                s[(k, k)] += var_m2;
            }
        }
    }

    /// The covariance with the pending transition applied (a copy; `covariance()` when
    /// nothing is pending).
    pub fn current_covariance(&self) -> StateCov {
        if let Some(p) = self.flushed {
            return p;
        }
        let mut p = self.p;
        if self.pending.epochs > 0 {
            self.pending.propagate(&mut p, &self.noise);
        }
        p
    }

    /// Innovation covariance `S = H P Hᵀ + R` and the squared Mahalanobis distance of
    /// `z` (the gate statistic, χ² with `M` degrees of freedom under the model), with
    /// the current covariance (pending transitions included).
    pub fn mahalanobis2<const M: usize>(
        &self,
        z: &SVector<f64, M>,
        h: &SMatrix<f64, M, N_STATES>,
        r: &SMatrix<f64, M, M>,
    ) -> Result<f64> {
        let pending;
        let p = match (&self.flushed, self.pending.epochs > 0) {
            (Some(p), _) => p,
            (None, true) => {
                pending = self.current_covariance();
                &pending
            }
            (None, false) => &self.p,
        };
        gate_statistic(p, z, h, r)
    }

    /// [`ErrorEkf::mahalanobis2`], keeping the propagated covariance it computes for the
    /// next [`ErrorEkf::flush`] or update, as long as nothing changes the filter before
    /// (the same numbers, computed once; for a gate followed by its update).
    pub fn mahalanobis2_keeping<const M: usize>(
        &mut self,
        z: &SVector<f64, M>,
        h: &SMatrix<f64, M, N_STATES>,
        r: &SMatrix<f64, M, M>,
    ) -> Result<f64> {
        if self.pending.epochs > 0 && self.flushed.is_none() {
            self.flushed = Some(self.current_covariance());
        }
        self.mahalanobis2(z, h, r)
    }

    /// Measurement update with misclosure `z = h(x̂) − z̃ ≈ H δx + n`, `n ~ N(0, R)`
    /// (eq. 3). Joseph-form covariance update, after flushing any pending transition.
    /// Returns the error estimate to inject.
    pub fn update<const M: usize>(
        &mut self,
        name: &'static str,
        z: &SVector<f64, M>,
        h: &SMatrix<f64, M, N_STATES>,
        r: &SMatrix<f64, M, M>,
    ) -> Result<UpdateOutcome> {
        self.update_gated(name, z, h, r, f64::INFINITY)?
            .ok_or(InsPdrError::SingularInnovation(name))
    }

    /// [`ErrorEkf::update`] only if the innovation's squared Mahalanobis distance (as
    /// [`ErrorEkf::mahalanobis2`] gives it) is at most `max_mahalanobis2`; `Ok(None)`
    /// and the filter untouched (pending transitions still pending) otherwise; `+∞` or
    /// NaN: no gate. The gate and the update share one propagation and one `H P Hᵀ`.
    ///
    /// Cost: `P Hᵀ` and `S` use only the columns of `H` with a non-zero entry (the
    /// states the measurement touches: two for a horizontal position), `O(n·c·M)` for
    /// `c` such columns instead of `O(n²·M)`; the covariance update is the rank-`M`
    /// Joseph form, `O(n²·M)` (`K (H P)` and `K S Kᵀ` in full, combined and symmetrised
    /// on the upper triangle). A dense `H` is the case `c = n`.
    /// Every sum adds the same terms in the same order as the dense matrix products
    /// would (those add exact zeros besides), so the result is theirs.
    pub fn update_gated<const M: usize>(
        &mut self,
        name: &'static str,
        z: &SVector<f64, M>,
        h: &SMatrix<f64, M, N_STATES>,
        r: &SMatrix<f64, M, M>,
        max_mahalanobis2: f64,
    ) -> Result<Option<UpdateOutcome>> {
        self.update_gated_in(CovarianceForm::Joseph, name, z, h, r, max_mahalanobis2)
    }

    /// [`ErrorEkf::update_gated`] with the covariance update in the short form
    /// `P − K S Kᵀ = P − W Wᵀ`, `W = P Hᵀ L⁻ᵀ` for `S = L Lᵀ` (Cholesky), on the upper
    /// triangle and mirrored: `n(n+1)/2 · M` products instead of the Joseph form's
    /// `2 n² M`. The same gate (the same statistic, the same refusals); the correction
    /// `K z = W L⁻¹ z` and the covariance equal the Joseph form's up to rounding (test
    /// `short_update_equals_the_joseph_form`). Unlike the Joseph form it does not keep `P`
    /// positive semi-definite against rounding: for measurements of a few states whose
    /// innovation covariance is well conditioned (a horizontal position, a map's field).
    pub fn update_gated_short<const M: usize>(
        &mut self,
        name: &'static str,
        z: &SVector<f64, M>,
        h: &SMatrix<f64, M, N_STATES>,
        r: &SMatrix<f64, M, M>,
        max_mahalanobis2: f64,
    ) -> Result<Option<UpdateOutcome>> {
        self.update_gated_in(CovarianceForm::Short, name, z, h, r, max_mahalanobis2)
    }

    /// [`ErrorEkf::update_gated`] with the covariance update in `form`: the Joseph form
    /// ([`ErrorEkf::update_gated`]) or the short form ([`ErrorEkf::update_gated_short`]).
    /// Validation, propagation, gate and Cholesky factor are shared.
    pub fn update_gated_in<const M: usize>(
        &mut self,
        form: CovarianceForm,
        name: &'static str,
        z: &SVector<f64, M>,
        h: &SMatrix<f64, M, N_STATES>,
        r: &SMatrix<f64, M, M>,
        max_mahalanobis2: f64,
    ) -> Result<Option<UpdateOutcome>> {
        check_measurement(name, z, h, r)?;
        let support = Support::of(h);
        if self.shadow_gain && self.shadow.is_some() {
            return self.update_with_shadow_gain(form, name, z, h, r, max_mahalanobis2, &support);
        }
        // The flushed covariance, on a copy while the gate may still refuse: the same
        // propagation as `flush` (the same numbers), done once for gate and update.
        let flushed = (self.pending.epochs > 0).then(|| {
            self.flushed
                .take()
                .unwrap_or_else(|| self.current_covariance())
        });
        let (pht, hpht) = innovation(flushed.as_ref().unwrap_or(&self.p), h, &support);
        if max_mahalanobis2 < f64::INFINITY {
            // The gate's S as [`ErrorEkf::mahalanobis2`] sums it, (H P) Hᵀ + R.
            let chol = Cholesky::new(hpht.transpose() + r)
                .ok_or(InsPdrError::SingularInnovation("gate"))?;
            if z.dot(&chol.solve(z)) > max_mahalanobis2 {
                return Ok(None);
            }
        }
        let s = hpht + r;
        let chol = Cholesky::new(s).ok_or(InsPdrError::SingularInnovation(name))?;
        if let Some(sh) = self.shadow.as_mut() {
            // The same measurement on the shadow: its own propagation, gain and update.
            if self.pending.epochs > 0 {
                self.pending.propagate(sh, &self.noise);
            }
            let (spht, shpht) = innovation(sh, h, &support);
            let ss = shpht + r;
            if let Some(schol) = Cholesky::new(ss) {
                covariance_update(form, sh, &spht, &schol, &ss, z);
            }
        }
        if let Some(p) = flushed {
            self.p = p;
            self.pending = Transition::default();
        }
        self.flushed = None;
        let (dx, mahalanobis2) = covariance_update(form, &mut self.p, &pht, &chol, &s, z);
        Ok(Some(UpdateOutcome { dx, mahalanobis2 }))
    }
}

impl ErrorEkf {
    /// A Joseph-form update that leaves the states in `consider` uncorrected (a
    /// Schmidt "consider" update: their rows of the gain are zero, and the Joseph form,
    /// valid for any gain, keeps `P` consistent with that). For a measurement that
    /// relates the present to an earlier instant of the same state, e.g. the heading hold
    /// of a static run (the heading now against the one stored at the run's start): the
    /// heading error before the store, which the position shares through the distance
    /// walked, is not observed by it. Ungated; the shadow (if any) gets the same update.
    pub fn update_consider<const M: usize>(
        &mut self,
        name: &'static str,
        z: &SVector<f64, M>,
        h: &SMatrix<f64, M, N_STATES>,
        r: &SMatrix<f64, M, M>,
        consider: &[Range<usize>],
    ) -> Result<UpdateOutcome> {
        check_measurement(name, z, h, r)?;
        self.flush();
        self.flushed = None;
        let support = Support::of(h);
        if let Some(sh) = self.shadow.as_mut() {
            let (spht, shpht) = innovation(sh, h, &support);
            let ss = shpht + r;
            if let Some(schol) = Cholesky::new(ss) {
                joseph_update_masked(sh, &spht, &schol, &ss, z, consider);
            }
        }
        let (pht, hpht) = innovation(&self.p, h, &support);
        let s = hpht + r;
        let chol = Cholesky::new(s).ok_or(InsPdrError::SingularInnovation(name))?;
        let (dx, mahalanobis2) = joseph_update_masked(&mut self.p, &pht, &chol, &s, z, consider);
        Ok(UpdateOutcome { dx, mahalanobis2 })
    }

    /// [`ErrorEkf::update_gated_in`] with the shadow's gate and gain
    /// ([`ErrorEkf::set_shadow_gain`]).
    #[allow(clippy::too_many_arguments)]
    fn update_with_shadow_gain<const M: usize>(
        &mut self,
        form: CovarianceForm,
        name: &'static str,
        z: &SVector<f64, M>,
        h: &SMatrix<f64, M, N_STATES>,
        r: &SMatrix<f64, M, M>,
        max_mahalanobis2: f64,
        support: &Support,
    ) -> Result<Option<UpdateOutcome>> {
        let Some(mut sh) = self.shadow_covariance() else {
            return Ok(None);
        };
        let (spht, shpht) = innovation(&sh, h, support);
        let ss = shpht + r;
        let chol = Cholesky::new(ss).ok_or(InsPdrError::SingularInnovation(name))?;
        if max_mahalanobis2 < f64::INFINITY && z.dot(&chol.solve(z)) > max_mahalanobis2 {
            return Ok(None);
        }
        self.flush();
        // The shadow's own update (its optimal gain): the same numbers as its plain one.
        let (dx, mahalanobis2) = covariance_update(form, &mut sh, &spht, &chol, &ss, z);
        self.shadow = Some(Box::new(sh));
        // The covariance: the Joseph form with the shadow's gain.
        let k = chol.solve(&spht.transpose()).transpose();
        let a = StateCov::identity() - k * h;
        let p = a * self.p * a.transpose() + k * r * k.transpose();
        self.p = 0.5 * (p + p.transpose());
        self.flushed = None;
        Ok(Some(UpdateOutcome { dx, mahalanobis2 }))
    }
}

/// The covariance update of `form` on `p` ([`joseph_update`] or [`short_update`]);
/// returns `(K z, zᵀ S⁻¹ z)`.
fn covariance_update<const M: usize>(
    form: CovarianceForm,
    p: &mut StateCov,
    pht: &SMatrix<f64, N_STATES, M>,
    chol: &Cholesky<f64, nalgebra::Const<M>>,
    s: &SMatrix<f64, M, M>,
    z: &SVector<f64, M>,
) -> (StateVec, f64) {
    match form {
        CovarianceForm::Joseph => joseph_update(p, pht, chol, s, z),
        CovarianceForm::Short => short_update(p, pht, chol, z),
    }
}

/// `Err(InvalidInput)` naming the update `name` unless `z`, `h` and `r` are finite.
fn check_measurement<const M: usize>(
    name: &str,
    z: &SVector<f64, M>,
    h: &SMatrix<f64, M, N_STATES>,
    r: &SMatrix<f64, M, M>,
) -> Result<()> {
    let finite = |m: &[f64]| m.iter().all(|v| v.is_finite());
    if finite(z.as_slice()) && finite(h.as_slice()) && finite(r.as_slice()) {
        Ok(())
    } else {
        Err(InsPdrError::InvalidInput(format!(
            "{name} update: measurement not finite"
        )))
    }
}

/// The Joseph-form covariance update of [`ErrorEkf::update_gated`] on `p`, for the
/// support-sparse `P Hᵀ` and the factor of `S`; returns `(K z, zᵀ S⁻¹ z)`.
fn joseph_update<const M: usize>(
    p: &mut StateCov,
    pht: &SMatrix<f64, N_STATES, M>,
    chol: &Cholesky<f64, nalgebra::Const<M>>,
    s: &SMatrix<f64, M, M>,
    z: &SVector<f64, M>,
) -> (StateVec, f64) {
    joseph_update_masked(p, pht, chol, s, z, &[])
}

/// [`joseph_update`] with the gain's rows of the states in `consider` set to zero
/// (none: the optimal gain, the same numbers).
fn joseph_update_masked<const M: usize>(
    p: &mut StateCov,
    pht: &SMatrix<f64, N_STATES, M>,
    chol: &Cholesky<f64, nalgebra::Const<M>>,
    s: &SMatrix<f64, M, M>,
    z: &SVector<f64, M>,
    consider: &[Range<usize>],
) -> (StateVec, f64) {
    // K = P Hᵀ S⁻¹  ⇔  S Kᵀ = H P.
    let mut k = chol.solve(&pht.transpose()).transpose();
    for r in consider {
        for i in r.clone() {
            for m in 0..M {
                k[(i, m)] = 0.0;
            }
        }
    }
    let dx = k * z;
    let mahalanobis2 = z.dot(&chol.solve(z));
    // Joseph form (I − KH) P (I − KH)ᵀ + K R Kᵀ, expanded so that it costs O(n² M)
    // instead of two n×n×n products: P − K (HP) − (HP)ᵀ Kᵀ + K S Kᵀ, with
    // HP = (P Hᵀ)ᵀ and S = H P Hᵀ + R, then symmetrised. Entry by entry on the upper
    // triangle, each sum in the order of the dense matrix products.
    let ks = k * s;
    // K (HP) and K S Kᵀ in full, column by column (each entry summed over m in order,
    // as the dense products do), then combined on the upper triangle.
    let mut kpht = StateCov::zeros();
    let mut ksk = StateCov::zeros();
    for j in 0..N_STATES {
        for m in 0..M {
            let (a, b) = (pht[(j, m)], k[(j, m)]);
            for i in 0..N_STATES {
                if m == 0 {
                    kpht[(i, j)] = k[(i, 0)] * a;
                    ksk[(i, j)] = ks[(i, 0)] * b;
                } else {
                    kpht[(i, j)] += k[(i, m)] * a;
                    ksk[(i, j)] += ks[(i, m)] * b;
                }
            }
        }
    }
    for j in 0..N_STATES {
        for i in 0..=j {
            let v_ij = p[(i, j)] - kpht[(i, j)] - kpht[(j, i)] + ksk[(i, j)];
            let v_ji = p[(j, i)] - kpht[(j, i)] - kpht[(i, j)] + ksk[(j, i)];
            let v = 0.5 * (v_ij + v_ji);
            p[(i, j)] = v;
            p[(j, i)] = v;
        }
    }
    (dx, mahalanobis2)
}

/// The short-form covariance update of [`ErrorEkf::update_gated_short`] on `p`;
/// returns `(K z, zᵀ S⁻¹ z)`.
fn short_update<const M: usize>(
    p: &mut StateCov,
    pht: &SMatrix<f64, N_STATES, M>,
    chol: &Cholesky<f64, nalgebra::Const<M>>,
    z: &SVector<f64, M>,
) -> (StateVec, f64) {
    let l = chol.l();
    // W = P Hᵀ L⁻ᵀ (row i of W: L⁻¹ times row i of P Hᵀ) and v = L⁻¹ z, by forward
    // substitution; then K z = W v and zᵀ S⁻¹ z = |v|².
    let mut w = SMatrix::<f64, N_STATES, M>::zeros();
    let mut v = SVector::<f64, M>::zeros();
    for m in 0..M {
        let d = l[(m, m)];
        for i in 0..N_STATES {
            let mut acc = pht[(i, m)];
            for q in 0..m {
                acc -= l[(m, q)] * w[(i, q)];
            }
            w[(i, m)] = acc / d;
        }
        let mut acc = z[m];
        for q in 0..m {
            acc -= l[(m, q)] * v[q];
        }
        v[m] = acc / d;
    }
    let dx = w * v;
    let mahalanobis2 = v.dot(&v);
    // P − W Wᵀ column by column. Entries (i, j) and (j, i) subtract the same products
    // (w_im w_jm = w_jm w_im exactly) in the same order, so a symmetric P stays
    // exactly symmetric (every other operation of the filter keeps it so).
    let w = w.as_slice();
    for (j, col) in p.as_mut_slice().chunks_exact_mut(N_STATES).enumerate() {
        for w_m in w.chunks_exact(N_STATES) {
            let wj = w_m[j];
            for (pij, wim) in col.iter_mut().zip(w_m) {
                *pij -= wim * wj;
            }
        }
    }
    (dx, mahalanobis2)
}

/// `zᵀ S⁻¹ z` with the gate's `S = (H P) Hᵀ + R` (the transpose of `H (P Hᵀ)` term by term).
fn gate_statistic<const M: usize>(
    p: &StateCov,
    z: &SVector<f64, M>,
    h: &SMatrix<f64, M, N_STATES>,
    r: &SMatrix<f64, M, M>,
) -> Result<f64> {
    let support = Support::of(h);
    let (_, hpht) = innovation(p, h, &support);
    let s = hpht.transpose() + r;
    let chol = Cholesky::new(s).ok_or(InsPdrError::SingularInnovation("gate"))?;
    Ok(z.dot(&chol.solve(z)))
}

/// The states a measurement touches: the columns of its `H` with a non-zero entry, in
/// increasing order.
#[derive(Debug, Clone, Copy)]
struct Support {
    cols: [usize; N_STATES],
    len: usize,
}

impl Support {
    fn of<const M: usize>(h: &SMatrix<f64, M, N_STATES>) -> Self {
        let mut out = Self {
            cols: [0; N_STATES],
            len: 0,
        };
        for j in 0..N_STATES {
            if h.column(j).iter().any(|&v| v != 0.0) {
                out.cols[out.len] = j;
                out.len += 1;
            }
        }
        out
    }

    fn cols(&self) -> &[usize] {
        &self.cols[..self.len]
    }
}

/// `P Hᵀ` and `H (P Hᵀ)` (the innovation covariance less `R`), summing over the support
/// of `H` only, `O(n·c·M)`: the other columns of `H` are zero, so the sums are those of
/// the dense products (which add the same terms in the same order, and exact zeros).
fn innovation<const M: usize>(
    p: &StateCov,
    h: &SMatrix<f64, M, N_STATES>,
    support: &Support,
) -> (SMatrix<f64, N_STATES, M>, SMatrix<f64, M, M>) {
    let cols = support.cols();
    let mut pht = SMatrix::<f64, N_STATES, M>::zeros();
    let mut hpht = SMatrix::<f64, M, M>::zeros();
    let Some((&first, rest)) = cols.split_first() else {
        return (pht, hpht);
    };
    for m in 0..M {
        for i in 0..N_STATES {
            pht[(i, m)] = p[(i, first)] * h[(m, first)];
        }
        for &j in rest {
            let hmj = h[(m, j)];
            for i in 0..N_STATES {
                pht[(i, m)] += p[(i, j)] * hmj;
            }
        }
    }
    for b in 0..M {
        for a in 0..M {
            hpht[(a, b)] = h[(a, first)] * pht[(first, b)];
            for &j in rest {
                hpht[(a, b)] += h[(a, j)] * pht[(j, b)];
            }
        }
    }
    (pht, hpht)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::c_nb_from_euler;

    #[test]
    fn sparse_predict_equals_dense() {
        let c = c_nb_from_euler(0.1, 0.2, 0.3);
        let f = Vector3::new(0.3, -0.2, 9.9);
        let mut ekf =
            ErrorEkf::from_sigmas(&InitialSigmas::default(), ImuNoise::default()).unwrap();
        // Make P dense first.
        for _ in 0..50 {
            ekf.predict(&c, &f, 0.01);
        }
        let p0 = *ekf.covariance();
        ekf.predict(&c, &f, 0.013);
        let phi = transition_matrix(&c, &f, 0.013);
        let mut dense = phi * p0 * phi.transpose();
        let n = ImuNoise::default();
        for i in VEL {
            dense[(i, i)] += n.accel_noise_m_s2_sqrt_hz.powi(2) * 0.013;
        }
        for i in ATT {
            dense[(i, i)] += n.gyro_noise_rad_s_sqrt_hz.powi(2) * 0.013;
        }
        for i in BG {
            dense[(i, i)] += n.gyro_bias_rw_rad_s_sqrt_s.powi(2) * 0.013;
        }
        for i in BA {
            dense[(i, i)] += n.accel_bias_rw_m_s2_sqrt_s.powi(2) * 0.013;
        }
        let err = (ekf.covariance() - dense).abs().max();
        assert!(err < 1e-15 * dense.abs().max().max(1.0) * 100.0, "{err}");
    }

    /// A dense, well-conditioned P from a few hundred predicts with turning attitude.
    fn dense_p() -> ErrorEkf {
        let mut ekf =
            ErrorEkf::from_sigmas(&InitialSigmas::default(), ImuNoise::default()).unwrap();
        for k in 0..300 {
            let c = c_nb_from_euler(0.1, 0.2, 0.01 * k as f64);
            ekf.predict(&c, &Vector3::new(0.3, -0.2, 9.9), 0.01);
        }
        ekf
    }

    #[test]
    fn a_consider_update_leaves_the_considered_states_and_their_covariance() {
        // A heading measurement on a dense P (heading correlated with position).
        let mut h = SMatrix::<f64, 1, N_STATES>::zeros();
        h[(0, ATT.start + 2)] = -1.0;
        let z = SVector::<f64, 1>::new(0.02);
        let r = SMatrix::<f64, 1, 1>::new(1e-6);
        let mut full = dense_p();
        let mut none = dense_p();
        let mut cons = dense_p();
        let a = full.update("heading", &z, &h, &r).unwrap();
        let b = none.update_consider("heading", &z, &h, &r, &[]).unwrap();
        let c = cons
            .update_consider("heading", &z, &h, &r, &[POS, VEL])
            .unwrap();
        // No considered state: the optimal update, to the last bit.
        assert_eq!(a.dx, b.dx);
        assert_eq!(full.covariance(), none.covariance());
        // The optimal gain moves the position; the consider update does not, and leaves
        // the position and velocity block of P as it was.
        assert!(a.dx.fixed_rows::<3>(POS.start).norm() > 0.0);
        assert_eq!(c.dx.fixed_rows::<6>(POS.start).norm(), 0.0);
        assert_eq!(a.dx[ATT.start + 2], c.dx[ATT.start + 2]);
        let p0 = *dense_p().covariance();
        let p1 = cons.covariance();
        for i in 0..6 {
            for j in 0..6 {
                assert!((p1[(i, j)] - p0[(i, j)]).abs() <= 1e-12 * p0[(i, j)].abs().max(1e-12));
            }
        }
        // The heading's own variance falls as with the optimal gain.
        let k = ATT.start + 2;
        assert!((p1[(k, k)] - full.covariance()[(k, k)]).abs() < 1e-9);
        // P stays positive definite.
        assert!(Cholesky::new(*p1).is_some());
    }

    /// Epoch `k` of a test sequence: attitude, specific force, interval.
    fn epoch(k: usize) -> (Matrix3<f64>, Vector3<f64>, f64) {
        let x = k as f64;
        (
            c_nb_from_euler(0.1 + 0.02 * x.sin(), -0.15, 0.3 + 0.05 * x),
            Vector3::new(0.5 * x.cos(), -0.3 + 0.1 * x, 9.8 + 0.4 * (0.7 * x).sin()),
            0.01 + 0.002 * (1.3 * x).sin(),
        )
    }

    #[test]
    fn accumulated_transition_equals_the_dense_product() {
        let zero = ImuNoise {
            gyro_noise_rad_s_sqrt_hz: 0.0,
            accel_noise_m_s2_sqrt_hz: 0.0,
            gyro_bias_rw_rad_s_sqrt_s: 0.0,
            accel_bias_rw_m_s2_sqrt_s: 0.0,
        };
        let p0 = *dense_p().covariance();
        let mut ekf = ErrorEkf::new(p0, zero).unwrap();
        let mut phi = StateCov::identity();
        for k in 0..7 {
            let (c, f, dt) = epoch(k);
            ekf.accumulate(&c, &f, dt);
            phi = transition_matrix(&c, &f, dt) * phi;
        }
        assert_eq!(ekf.pending_epochs(), 7);
        // Gates see the current covariance before the flush.
        let current = ekf.current_covariance();
        ekf.flush();
        assert_eq!(ekf.pending_epochs(), 0);
        let dense = phi * p0 * phi.transpose();
        let scale = dense.abs().max();
        assert!((ekf.covariance() - dense).abs().max() < 1e-13 * scale);
        assert!((current - dense).abs().max() < 1e-13 * scale);
    }

    #[test]
    fn accumulated_noise_is_close_to_per_epoch_propagation() {
        let base = dense_p();
        let (mut every, mut lazy) = (base.clone(), base.clone());
        for k in 0..5 {
            let (c, f, dt) = epoch(k);
            every.predict(&c, &f, dt);
            lazy.accumulate(&c, &f, dt);
        }
        lazy.flush();
        let (a, b) = (every.covariance(), lazy.covariance());
        // Relative to each entry's own scale (sqrt of its two variances).
        let mut worst: f64 = 0.0;
        for i in 0..N_STATES {
            for j in 0..N_STATES {
                let s = (a[(i, i)] * a[(j, j)]).sqrt();
                worst = worst.max((a[(i, j)] - b[(i, j)]).abs() / s);
            }
        }
        // 4e-9 when written; the process noise of 5 epochs is what differs.
        assert!(worst < 1e-7, "worst relative difference {worst:e}");
    }

    /// A random symmetric positive definite covariance `L Lᵀ + ε I` with entries of
    /// very different scales (like the filter's states).
    fn random_p(rng: &mut impl rand::Rng) -> StateCov {
        let scale = StateVec::from_fn(|_, _| 10f64.powf(rng.random_range(-3.0..1.0)));
        let l = StateCov::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let d = StateCov::from_diagonal(&scale);
        let p = d * (l * l.transpose() + StateCov::identity() * 1e-3) * d;
        // Exactly symmetric, as the filter keeps it.
        0.5 * (p + p.transpose())
    }

    /// The textbook Joseph form with dense products, as the reference.
    fn dense_update<const M: usize>(
        p: &StateCov,
        z: &SVector<f64, M>,
        h: &SMatrix<f64, M, N_STATES>,
        r: &SMatrix<f64, M, M>,
    ) -> (StateCov, StateVec, f64) {
        let s = h * p * h.transpose() + r;
        let s_inv = s.try_inverse().unwrap();
        let k = p * h.transpose() * s_inv;
        let ikh = StateCov::identity() - k * h;
        let p1 = ikh * p * ikh.transpose() + k * r * k.transpose();
        (p1, k * z, (z.transpose() * s_inv * z)[(0, 0)])
    }

    /// Largest difference of two covariances relative to each entry's scale
    /// (`sqrt(P_ii P_jj)` of the reference).
    fn rel_diff(a: &StateCov, b: &StateCov) -> f64 {
        let mut worst: f64 = 0.0;
        for i in 0..N_STATES {
            for j in 0..N_STATES {
                let s = (b[(i, i)] * b[(j, j)]).sqrt();
                worst = worst.max((a[(i, j)] - b[(i, j)]).abs() / s);
            }
        }
        worst
    }

    /// The update as dense nalgebra products (the implementation before the sparse one).
    fn dense_products_update<const M: usize>(
        p: &StateCov,
        z: &SVector<f64, M>,
        h: &SMatrix<f64, M, N_STATES>,
        r: &SMatrix<f64, M, M>,
    ) -> (StateCov, StateVec, f64, f64) {
        let gate_s = h * p * h.transpose() + r;
        let gate = z.dot(&Cholesky::new(gate_s).unwrap().solve(z));
        let pht = p * h.transpose();
        let s = h * pht + r;
        let chol = Cholesky::new(s).unwrap();
        let k = chol.solve(&pht.transpose()).transpose();
        let kpht = k * pht.transpose();
        let ksk = (k * s) * k.transpose();
        let p1 = p - kpht - kpht.transpose() + ksk;
        (
            0.5 * (p1 + p1.transpose()),
            k * z,
            z.dot(&chol.solve(z)),
            gate,
        )
    }

    fn check_against_dense<const M: usize>(rng: &mut impl rand::Rng, cols: &[usize]) {
        let p0 = random_p(rng);
        let mut h = SMatrix::<f64, M, N_STATES>::zeros();
        for m in 0..M {
            for &j in cols {
                h[(m, j)] = rng.random_range(-2.0..2.0) / p0[(j, j)].sqrt();
            }
        }
        let z = SVector::<f64, M>::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let a = SMatrix::<f64, M, M>::from_fn(|_, _| rng.random_range(-0.5..0.5));
        let r = a * a.transpose() + SMatrix::<f64, M, M>::identity() * 0.1;
        let (p1, dx, d2) = dense_update(&p0, &z, &h, &r);
        let mut ekf = ErrorEkf::new(p0, ImuNoise::default()).unwrap();
        assert_eq!(Support::of(&h).cols(), cols);
        let out = ekf.update("test", &z, &h, &r).unwrap();
        let e = rel_diff(ekf.covariance(), &p1);
        assert!(e < 1e-12, "covariance, columns {cols:?}: {e:e}");
        for i in 0..N_STATES {
            let e = (out.dx[i] - dx[i]).abs() / p1[(i, i)].max(p0[(i, i)]).sqrt();
            assert!(e < 1e-12, "dx[{i}], columns {cols:?}: {e:e}");
        }
        assert!((out.mahalanobis2 - d2).abs() <= 1e-12 * d2.max(1.0));
        let sym = ekf.covariance() - ekf.covariance().transpose();
        assert_eq!(sym.abs().max(), 0.0);
        // The same numbers as the dense products, gate included.
        let (p2, dx2, d2_2, gate) = dense_products_update(&p0, &z, &h, &r);
        assert_eq!(*ekf.covariance(), p2, "columns {cols:?}");
        assert_eq!(out.dx, dx2);
        assert_eq!(out.mahalanobis2, d2_2);
        let fresh = ErrorEkf::new(p0, ImuNoise::default()).unwrap();
        assert_eq!(fresh.mahalanobis2(&z, &h, &r).unwrap(), gate);
        let mut gated = fresh.clone();
        assert!(gated
            .update_gated("test", &z, &h, &r, gate)
            .unwrap()
            .is_some());
        assert_eq!(*gated.covariance(), p2);
        let mut refused = fresh.clone();
        let below = gate - gate.abs() * 1e-15 - f64::MIN_POSITIVE;
        assert!(refused
            .update_gated("test", &z, &h, &r, below)
            .unwrap()
            .is_none());
    }

    #[test]
    fn sparse_update_equals_the_dense_joseph_form() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let all: Vec<usize> = (0..N_STATES).collect();
        for _ in 0..50 {
            check_against_dense::<2>(&mut rng, &[0, 1]);
            check_against_dense::<3>(&mut rng, &[3, 4, 5]);
            check_against_dense::<3>(&mut rng, &[3, 4, 5, 6, 7, 8]);
            check_against_dense::<1>(&mut rng, &[6, 7, 8]);
            check_against_dense::<2>(&mut rng, &[1, 9, 14]);
            check_against_dense::<3>(&mut rng, &all);
        }
    }

    #[test]
    fn gated_update_refuses_without_touching_the_filter() {
        let c = c_nb_from_euler(0.1, 0.2, 0.3);
        let f = Vector3::new(0.3, -0.2, 9.9);
        let mut ekf = dense_p();
        for _ in 0..4 {
            ekf.accumulate(&c, &f, 0.01);
        }
        let before = ekf.clone();
        let h = SMatrix::<f64, 2, N_STATES>::from_fn(|i, j| if i == j { 1.0 } else { 0.0 });
        let r = nalgebra::Matrix2::identity() * 1e-2;
        let z = nalgebra::Vector2::new(3.0, -2.0);
        let d2 = ekf.mahalanobis2(&z, &h, &r).unwrap();
        assert!(ekf
            .update_gated("test", &z, &h, &r, d2 * 0.999)
            .unwrap()
            .is_none());
        assert_eq!(ekf, before);
        // Accepted: the same as flushing, then updating.
        let out = ekf
            .update_gated("test", &z, &h, &r, d2 * 1.001)
            .unwrap()
            .unwrap();
        let mut flushed = before.clone();
        flushed.flush();
        let out2 = flushed.update("test", &z, &h, &r).unwrap();
        assert_eq!(out, out2);
        assert_eq!(ekf, flushed);
        assert_eq!(ekf.pending_epochs(), 0);
        // A NaN gate is no gate, as +∞.
        let mut nan = before.clone();
        let out3 = nan
            .update_gated("test", &z, &h, &r, f64::NAN)
            .unwrap()
            .unwrap();
        assert_eq!(out3, out2);
        assert_eq!(nan, flushed);
    }

    #[test]
    fn a_kept_propagation_gives_the_numbers_of_propagating_again() {
        let c = c_nb_from_euler(0.1, 0.2, 0.3);
        let f = Vector3::new(0.3, -0.2, 9.9);
        let mut plain = dense_p();
        for _ in 0..4 {
            plain.accumulate(&c, &f, 0.01);
        }
        let h = SMatrix::<f64, 2, N_STATES>::from_fn(|i, j| if i == j { 1.0 } else { 0.0 });
        let r = nalgebra::Matrix2::identity() * 1e-2;
        let z = nalgebra::Vector2::new(0.3, -0.2);
        let bits = |e: &ErrorEkf| e.covariance().map(f64::to_bits);
        // Gate then update: the same statistic and the same filter either way.
        let mut kept = plain.clone();
        let d2 = kept.mahalanobis2_keeping(&z, &h, &r).unwrap();
        assert_eq!(
            d2.to_bits(),
            plain.mahalanobis2(&z, &h, &r).unwrap().to_bits()
        );
        assert_eq!(kept.current_covariance(), plain.current_covariance());
        let mut updated = plain.clone();
        let out = updated.update("test", &z, &h, &r).unwrap();
        assert_eq!(kept.update("test", &z, &h, &r).unwrap(), out);
        assert_eq!(bits(&kept), bits(&updated));
        // Gate then flush.
        let mut kept = plain.clone();
        kept.mahalanobis2_keeping(&z, &h, &r).unwrap();
        let mut flushed = plain.clone();
        flushed.flush();
        kept.flush();
        assert_eq!(bits(&kept), bits(&flushed));
        // A further epoch after the gate drops what was kept: the propagation then
        // covers every pending epoch.
        let mut kept = plain.clone();
        kept.mahalanobis2_keeping(&z, &h, &r).unwrap();
        kept.accumulate(&c, &f, 0.01);
        let mut later = plain.clone();
        later.accumulate(&c, &f, 0.01);
        assert_eq!(kept.current_covariance(), later.current_covariance());
        kept.flush();
        later.flush();
        assert_eq!(bits(&kept), bits(&later));
        assert_ne!(bits(&kept), bits(&flushed));
        // A replaced covariance drops it too.
        let mut kept = plain.clone();
        kept.mahalanobis2_keeping(&z, &h, &r).unwrap();
        kept.set_covariance(*plain.covariance());
        let mut set = plain.clone();
        set.set_covariance(*plain.covariance());
        assert_eq!(kept.current_covariance(), set.current_covariance());
    }

    #[test]
    fn update_reduces_variance_and_rejects_singular() {
        let mut ekf =
            ErrorEkf::from_sigmas(&InitialSigmas::default(), ImuNoise::default()).unwrap();
        let mut h = SMatrix::<f64, 3, N_STATES>::zeros();
        h.fixed_view_mut::<3, 3>(0, VEL.start)
            .copy_from(&Matrix3::identity());
        let r = Matrix3::identity() * 1e-4;
        let z = Vector3::new(0.01, 0.0, 0.0);
        let before = ekf.covariance()[(VEL.start, VEL.start)];
        let out = ekf.update("test", &z, &h, &r).unwrap();
        assert!(ekf.covariance()[(VEL.start, VEL.start)] < before);
        assert!(out.dx[VEL.start] > 0.0 && out.mahalanobis2 > 0.0);
        let r0 = Matrix3::zeros();
        let h0 = SMatrix::<f64, 3, N_STATES>::zeros();
        assert!(ekf.update("test", &z, &h0, &r0).is_err());
    }

    fn check_short_against_joseph<const M: usize>(rng: &mut impl rand::Rng, cols: &[usize]) {
        let p0 = random_p(rng);
        let mut h = SMatrix::<f64, M, N_STATES>::zeros();
        for m in 0..M {
            for &j in cols {
                h[(m, j)] = rng.random_range(-2.0..2.0) / p0[(j, j)].sqrt();
            }
        }
        let z = SVector::<f64, M>::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let a = SMatrix::<f64, M, M>::from_fn(|_, _| rng.random_range(-0.5..0.5));
        let r = a * a.transpose() + SMatrix::<f64, M, M>::identity() * 0.1;
        let (p1, dx, d2) = dense_update(&p0, &z, &h, &r);
        let mut short = ErrorEkf::new(p0, ImuNoise::default()).unwrap();
        let out = short
            .update_gated_short("test", &z, &h, &r, f64::INFINITY)
            .unwrap()
            .unwrap();
        let e = rel_diff(short.covariance(), &p1);
        assert!(e < 1e-12, "covariance, columns {cols:?}: {e:e}");
        for i in 0..N_STATES {
            let e = (out.dx[i] - dx[i]).abs() / p1[(i, i)].max(p0[(i, i)]).sqrt();
            assert!(e < 1e-12, "dx[{i}], columns {cols:?}: {e:e}");
        }
        assert!((out.mahalanobis2 - d2).abs() <= 1e-12 * d2.max(1.0));
        let sym = short.covariance() - short.covariance().transpose();
        assert_eq!(sym.abs().max(), 0.0);
        // The Joseph form of this filter agrees as closely.
        let mut joseph = ErrorEkf::new(p0, ImuNoise::default()).unwrap();
        joseph.update("test", &z, &h, &r).unwrap();
        let e = rel_diff(short.covariance(), joseph.covariance());
        assert!(e < 1e-12, "against update, columns {cols:?}: {e:e}");
        // The same gate as `update_gated`: refused just below the statistic, untouched.
        let fresh = ErrorEkf::new(p0, ImuNoise::default()).unwrap();
        let gate = fresh.mahalanobis2(&z, &h, &r).unwrap();
        let mut refused = fresh.clone();
        let below = gate - gate.abs() * 1e-15 - f64::MIN_POSITIVE;
        assert!(refused
            .update_gated_short("test", &z, &h, &r, below)
            .unwrap()
            .is_none());
        assert_eq!(refused, fresh);
        let mut gated = fresh.clone();
        assert!(gated
            .update_gated_short("test", &z, &h, &r, gate)
            .unwrap()
            .is_some());
        assert_eq!(gated, short);
    }

    #[test]
    fn short_update_equals_the_joseph_form() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let all: Vec<usize> = (0..N_STATES).collect();
        for _ in 0..50 {
            check_short_against_joseph::<2>(&mut rng, &[0, 1]);
            check_short_against_joseph::<3>(&mut rng, &[3, 4, 5]);
            check_short_against_joseph::<1>(&mut rng, &[6, 7, 8]);
            check_short_against_joseph::<2>(&mut rng, &[1, 9, 14]);
            check_short_against_joseph::<3>(&mut rng, &all);
        }
    }

    #[test]
    fn short_update_flushes_pending_epochs_as_the_joseph_form() {
        let c = c_nb_from_euler(0.1, 0.2, 0.3);
        let f = Vector3::new(0.3, -0.2, 9.9);
        let mut pending = dense_p();
        for _ in 0..4 {
            pending.accumulate(&c, &f, 0.01);
        }
        let h = SMatrix::<f64, 2, N_STATES>::from_fn(|i, j| if i == j { 1.0 } else { 0.0 });
        let r = nalgebra::Matrix2::identity() * 1e-2;
        let z = nalgebra::Vector2::new(0.3, -0.2);
        let mut flushed = pending.clone();
        flushed.flush();
        let mut a = pending.clone();
        let out_a = a
            .update_gated_short("test", &z, &h, &r, f64::INFINITY)
            .unwrap();
        let out_b = flushed
            .update_gated_short("test", &z, &h, &r, f64::INFINITY)
            .unwrap();
        assert_eq!(out_a, out_b);
        assert_eq!(a, flushed);
        assert_eq!(a.pending_epochs(), 0);
        let mut joseph = pending.clone();
        joseph.update("test", &z, &h, &r).unwrap();
        assert!(rel_diff(a.covariance(), joseph.covariance()) < 1e-12);
        // A singular innovation is an error, as for the Joseph form.
        let h0 = SMatrix::<f64, 2, N_STATES>::zeros();
        let r0 = nalgebra::Matrix2::zeros();
        assert!(a
            .update_gated_short("test", &z, &h0, &r0, f64::INFINITY)
            .is_err());
    }
}
