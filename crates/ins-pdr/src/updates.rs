//! Measurement updates, each its own small function: ZUPT (eq. 5), ZARU as heading hold
//! (eq. 6), zero angular rate, step velocity (eqs. 7-9) and external position (eqs.
//! 25-27). Each builds `z`, `H`, `R`, runs [`ErrorEkf::update`] and injects the estimate
//! into the [`Ins`] (error reset).

use nalgebra::{Matrix2, Matrix3, RowVector3, SMatrix, SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::attitude::{heading_jacobian, heading_of, skew, wrap_angle};
use crate::ekf::{
    CovarianceForm, ErrorEkf, StateVec, UpdateOutcome, ATT, BA, BG, N_STATES, POS, VEL,
};
use crate::error::{check_finite, InsPdrError, Result};
use crate::mech::Ins;

fn apply(ins: &mut Ins, out: Result<UpdateOutcome>) -> Result<UpdateOutcome> {
    let out = out?;
    ins.correct(&out.dx);
    Ok(out)
}

/// ZUPT (eq. 5): `z = v̂_n − 0 = δv_n + n_v`, `H = [0 I 0 0 0]`.
pub fn zupt(ins: &mut Ins, ekf: &mut ErrorEkf, sigma_m_s: f64) -> Result<UpdateOutcome> {
    let z = ins.vel_n_m_s();
    let mut h = SMatrix::<f64, 3, N_STATES>::zeros();
    h.fixed_view_mut::<3, 3>(0, VEL.start)
        .copy_from(&Matrix3::identity());
    let r = Matrix3::identity() * sigma_m_s * sigma_m_s;
    let out = ekf.update("ZUPT", &z, &h, &r);
    apply(ins, out)
}

/// ZARU as a heading hold (eq. 6): `z = ψ̂_ins − ψ_store = (∂ψ/∂φ) φ + n_ψ`, with the
/// heading design row from [`heading_jacobian`].
pub fn heading_hold(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    heading_store_rad: f64,
    sigma_rad: f64,
) -> Result<UpdateOutcome> {
    heading_hold_in(
        CovarianceForm::Joseph,
        ins,
        ekf,
        heading_store_rad,
        sigma_rad,
    )
}

/// [`heading_hold`] with the covariance update in `form`.
pub fn heading_hold_in(
    form: CovarianceForm,
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    heading_store_rad: f64,
    sigma_rad: f64,
) -> Result<UpdateOutcome> {
    let (z, h, r) = heading_hold_measurement(ins, heading_store_rad, sigma_rad);
    let out = ekf
        .update_gated_in(form, "heading hold", &z, &h, &r, f64::INFINITY)
        .and_then(|o| o.ok_or(InsPdrError::SingularInnovation("heading hold")));
    apply(ins, out)
}

/// [`heading_hold`] that leaves the states in `consider` uncorrected
/// ([`ErrorEkf::update_consider`]): the hold relates the heading now to the one stored
/// at the static run's start, not to the heading error before it, which the position
/// shares.
pub fn heading_hold_consider(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    heading_store_rad: f64,
    sigma_rad: f64,
    consider: &[std::ops::Range<usize>],
) -> Result<UpdateOutcome> {
    let (z, h, r) = heading_hold_measurement(ins, heading_store_rad, sigma_rad);
    let out = ekf.update_consider("heading hold", &z, &h, &r, consider);
    apply(ins, out)
}

/// The heading hold's innovation, design and noise: `z = ψ − ψ_store`, `H` the heading's
/// attitude Jacobian, `R = σ²`.
fn heading_hold_measurement(
    ins: &Ins,
    heading_store_rad: f64,
    sigma_rad: f64,
) -> (Vector1, SMatrix<f64, 1, N_STATES>, SMatrix<f64, 1, 1>) {
    let c = ins.c_nb();
    let z = Vector1::new(wrap_angle(heading_of(&c) - heading_store_rad));
    let mut h = SMatrix::<f64, 1, N_STATES>::zeros();
    h.fixed_view_mut::<1, 3>(0, ATT.start)
        .copy_from(&heading_jacobian(&c));
    let r = SMatrix::<f64, 1, 1>::new(sigma_rad * sigma_rad);
    (z, h, r)
}

type Vector1 = nalgebra::Vector1<f64>;

/// Zero angular rate: while static the bias-compensated rate `ω̃ − b̂_g` should be zero,
/// `z = ω̃ − b̂_g = −δb_g + n`, `H = [0 0 0 −I 0]`. `gyro_mean_rad_s` is the mean raw gyro
/// over the static window and `sigma_rad_s` its standard deviation.
pub fn zero_rate(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    gyro_mean_rad_s: &Vector3<f64>,
    sigma_rad_s: f64,
) -> Result<UpdateOutcome> {
    let (z, h, r) = zero_rate_measurement(ins, gyro_mean_rad_s, sigma_rad_s);
    let out = ekf.update("zero rate", &z, &h, &r);
    apply(ins, out)
}

/// The squared Mahalanobis distance of the zero-rate update's innovation (χ², 3 dof),
/// with the propagated covariance kept for the update that follows.
pub fn zero_rate_mahalanobis2(
    ins: &Ins,
    ekf: &mut ErrorEkf,
    gyro_mean_rad_s: &Vector3<f64>,
    sigma_rad_s: f64,
) -> Result<f64> {
    let (z, h, r) = zero_rate_measurement(ins, gyro_mean_rad_s, sigma_rad_s);
    ekf.mahalanobis2_keeping(&z, &h, &r)
}

/// The zero-rate update's innovation, design and noise ([`zero_rate`]).
fn zero_rate_measurement(
    ins: &Ins,
    gyro_mean_rad_s: &Vector3<f64>,
    sigma_rad_s: f64,
) -> (Vector3<f64>, SMatrix<f64, 3, N_STATES>, Matrix3<f64>) {
    let z = gyro_mean_rad_s - ins.bias_gyro_rad_s();
    let mut h = SMatrix::<f64, 3, N_STATES>::zeros();
    h.fixed_view_mut::<3, 3>(0, BG.start)
        .copy_from(&(-Matrix3::identity()));
    let r = Matrix3::identity() * sigma_rad_s * sigma_rad_s;
    (z, h, r)
}

/// [`zero_rate`] that leaves the states in `consider` uncorrected
/// ([`ErrorEkf::update_consider`]).
pub fn zero_rate_consider(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    gyro_mean_rad_s: &Vector3<f64>,
    sigma_rad_s: f64,
    consider: &[std::ops::Range<usize>],
) -> Result<UpdateOutcome> {
    let (z, h, r) = zero_rate_measurement(ins, gyro_mean_rad_s, sigma_rad_s);
    let out = ekf.update_consider("zero rate", &z, &h, &r, consider);
    apply(ins, out)
}

/// Zero net vertical rotation over a stand: the mean of the raw gyro along the body-frame
/// up direction over the stand, `w̄ = mean(u_bᵀ ω̃)`, is the mean of `u_bᵀ b_g` if the
/// walker's net rotation about the vertical is zero, so with `ū = mean(u_b)`:
/// `z = ūᵀ b̂_g − w̄ = ūᵀ δb_g + n`, `H = [0 0 0 ūᵀ 0]`.
pub fn stand_vertical_rate(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    mean_up_b: &Vector3<f64>,
    mean_vertical_rate_rad_s: f64,
    sigma_rad_s: f64,
) -> Result<UpdateOutcome> {
    let z = Vector1::new(mean_up_b.dot(&ins.bias_gyro_rad_s()) - mean_vertical_rate_rad_s);
    let mut h = SMatrix::<f64, 1, N_STATES>::zeros();
    h.fixed_view_mut::<1, 3>(0, BG.start)
        .copy_from(&mean_up_b.transpose());
    let r = SMatrix::<f64, 1, 1>::new(sigma_rad_s * sigma_rad_s);
    let out = ekf.update("stand vertical rate", &z, &h, &r);
    apply(ins, out)
}

/// Tilt (roll and pitch) update from an independent gravity direction in the body frame,
/// e.g. a gyro-stabilised low-pass of the specific force: `û = ĉ_bn e_z` against
/// `ũ = g̃_b/|g̃_b|`, `z = û − ũ = −c_bn (e_z×) ψ + n`, `H = [0 0 −c_bn(e_z×) 0 0]`
/// (rank 2: heading is not touched). `sigma_rad` is the per-axis sigma of the measured
/// direction.
pub fn tilt(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    gravity_b_m_s2: &Vector3<f64>,
    sigma_rad: f64,
) -> Result<UpdateOutcome> {
    check_finite(
        "tilt measurement",
        &[gravity_b_m_s2.x, gravity_b_m_s2.y, gravity_b_m_s2.z],
    )?;
    let n = gravity_b_m_s2.norm();
    if !(n > 0.0) {
        return Err(InsPdrError::InvalidInput("tilt measurement is zero".into()));
    }
    let c_bn = ins.c_nb().transpose();
    let e_z = Vector3::z();
    let z = c_bn * e_z - gravity_b_m_s2 / n;
    let mut h = SMatrix::<f64, 3, N_STATES>::zeros();
    h.fixed_view_mut::<3, 3>(0, ATT.start)
        .copy_from(&(-c_bn * skew(&e_z)));
    let r = Matrix3::identity() * sigma_rad * sigma_rad;
    let out = ekf.update("tilt", &z, &h, &r);
    apply(ins, out)
}

/// The frame in which the step-velocity constraint (eqs. 7-9) is applied.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum StepFrame {
    /// The level heading frame: the body frame with roll and pitch removed, axes
    /// `[right, forward, up]` where forward is the heading of body +y. The constraint is
    /// `[0, SL/Δt, 0]`: no lateral and no vertical velocity, whatever the phone's pitch
    /// and roll. Right for a phone held in front, pitched up or down. The default.
    #[default]
    LevelHeading,
    /// The body frame as in the paper (eqs. 7-9), walking along the given body axis
    /// (unit vector; `[0, 1, 0]` for a phone held in front, the paper's `[1, 0, 0]`).
    /// Only right when that axis is horizontal while walking.
    Body {
        /// Forward axis in the body frame.
        forward_b: [f64; 3],
    },
}

/// Standard deviations of the step-velocity measurement, m/s, in the chosen frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StepVelocitySigmas {
    /// Along the walking direction. Default 0.15 m/s (step-length model error).
    pub forward_m_s: f64,
    /// Across the walking direction. Default 0.1 m/s (sway, phone yaw offset).
    pub lateral_m_s: f64,
    /// Vertical (the third axis). Default 0.05 m/s.
    pub vertical_m_s: f64,
}

impl Default for StepVelocitySigmas {
    fn default() -> Self {
        Self {
            forward_m_s: 0.15,
            lateral_m_s: 0.1,
            vertical_m_s: 0.05,
        }
    }
}

/// Accumulates the INS velocity in the step-constraint frame, and its design matrix,
/// over one step: the paper's "computed velocity between the adjacent two steps".
///
/// At every epoch `k` the velocity is expressed in that epoch's constraint frame,
/// `v_k^c = R_k v_k` (`R_k` = [right; forward; up] of the level heading frame, or `c_bn`),
/// and the linearisation `δv_k^c = H_k [δv; ψ]` is taken at that epoch; both are averaged
/// over the step. Averaging in the rotating frame keeps a turn within a step from showing
/// up as lateral velocity, and averaging over the whole step removes the gait's forward
/// surge, whose phase is locked to the step peaks. The errors `δv`, `ψ` are assumed
/// constant over the step (they change slowly); corrections applied mid-step are removed
/// from the running mean by [`StepVelocityAccumulator::absorb`].
///
/// With the transition ([`StepVelocityAccumulator::set_transition`]) the errors are not
/// taken constant: each epoch's design block is mapped to the error state at the update
/// time through the error model's transition, to first order in `F`:
/// `δx(t_k) ≈ (I − ∫_{t_k}^{t_end} F dτ) δx(t_end)`, with the blocks of `F`
/// (see [`crate::ekf::transition_matrix`]) `F[VEL,ATT] = (f_n×)`, `F[VEL,BA] = −c_nb`,
/// `F[ATT,BG] = c_nb`. With `S(t) = ∫ f_n dτ` and `C(t) = ∫ c_nb dτ` since the stride's
/// start, `H_v`, `H_ψ` an epoch's velocity and attitude columns:
/// `H̄_ψ = ∫H_ψ − (∫H_v · (S_end×) − ∫H_v (S×))`, `H̄_ba = ∫H_v · C_end − ∫H_v C`,
/// `H̄_bg = −(∫H_ψ · C_end − ∫H_ψ C)` (all over the stride, `dt`). While the walker
/// accelerates (from a stand) the velocity error grows with the heading error as
/// `δv̇ = f_n × ψ`, exactly so that the heading-frame velocity does not see the heading
/// error; taken constant, the stride mean of `H_ψ ∝ v` differs from the `v_end` the
/// error has grown to, and the update reads heading out of an acceleration.
///
/// With [`StepVelocityAccumulator::set_transition_second_order`] the BG columns also take
/// the second-order term of the transition, the gyro bias reaching the velocity through
/// the attitude (`δb_g → ψ → δv` by `F[ATT,BG]` then `F[VEL,ATT]`):
/// `δv(t_k) ∋ M_k δb_g`, `M_k = ∫_{t_k}^{t_end} (f_n×) (C_end − C(τ)) dτ
/// = (S_end − S_k)× C_end − (Q_end − Q_k)`, `Q(t) = ∫ (f_n×) C dτ`, so
/// `H̄_bg += (∫H_v · (S_end×) − ∫H_v (S×)) C_end − ∫H_v · Q_end + ∫H_v Q`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepVelocityAccumulator {
    frame: StepFrame,
    v_int: Vector3<f64>,
    /// ∫ H_k dt, columns VEL then ATT.
    h_int: SMatrix<f64, 3, 6>,
    t_int_s: f64,
    /// Walking direction relative to the frame's forward axis, rad CCW (0 = along it).
    walk_angle_rad: f64,
    /// Whether the design is mapped to the update time (see above). Default false.
    transition: bool,
    /// With `transition`: also the bias columns (`F[VEL,BA]`, `F[ATT,BG]`). Default true.
    transition_biases: bool,
    /// With `transition`: the attitude columns through `F[VEL,ATT]`. Default true.
    transition_attitude: bool,
    /// With `transition` (and its attitude and bias columns): the second-order term of
    /// the BG columns (see the type's docs). Default false.
    transition_second_order: bool,
    /// `S(t) = ∫ f_n dt` since the stride's start.
    s_int: Vector3<f64>,
    /// `C(t) = ∫ c_nb dt` since the stride's start.
    c_int: Matrix3<f64>,
    /// `∫ H_v (S×) dt`.
    hv_s: Matrix3<f64>,
    /// `∫ H_v C dt`.
    hv_c: Matrix3<f64>,
    /// `∫ H_ψ C dt`.
    hpsi_c: Matrix3<f64>,
    /// `Q(t) = ∫ (f_n×) C dt` since the stride's start.
    q_int: Matrix3<f64>,
    /// `∫ H_v Q dt`.
    hv_q: Matrix3<f64>,
}

impl StepVelocityAccumulator {
    /// An empty accumulator for the given frame.
    pub fn new(frame: StepFrame) -> Self {
        Self {
            frame,
            v_int: Vector3::zeros(),
            h_int: SMatrix::zeros(),
            t_int_s: 0.0,
            walk_angle_rad: 0.0,
            transition: false,
            transition_biases: true,
            transition_attitude: true,
            transition_second_order: false,
            s_int: Vector3::zeros(),
            c_int: Matrix3::zeros(),
            hv_s: Matrix3::zeros(),
            hv_c: Matrix3::zeros(),
            hpsi_c: Matrix3::zeros(),
            q_int: Matrix3::zeros(),
            hv_q: Matrix3::zeros(),
        }
    }

    /// Maps the design to the error state at the update time through the transition
    /// (see the type's docs) instead of taking the errors constant over the stride.
    pub fn set_transition(&mut self, on: bool) {
        self.transition = on;
    }

    /// With the transition: whether the bias blocks of `F` are mapped too (the BA and BG
    /// columns of the design); false keeps `F[VEL,ATT]` alone. Default true.
    pub fn set_transition_biases(&mut self, on: bool) {
        self.transition_biases = on;
    }

    /// With the transition: whether the attitude columns are mapped (`F[VEL,ATT]`);
    /// false keeps them as without the transition (a diagnostic). Default true.
    pub fn set_transition_attitude(&mut self, on: bool) {
        self.transition_attitude = on;
    }

    /// With the transition and its attitude and bias columns: also the second-order
    /// term of the BG columns, `δb_g → ψ → δv` (see the type's docs). Default false.
    pub fn set_transition_second_order(&mut self, on: bool) {
        self.transition_second_order = on;
    }

    /// See [`StepVelocityAccumulator::set_transition`].
    pub fn transition(&self) -> bool {
        self.transition
    }

    /// Sets the walking direction relative to the frame's forward axis, rad CCW about
    /// up (the phone's misalignment, see [`crate::walk_axis`]); kept across strides.
    /// The step velocity is then `SL/Δt · [−sin α, cos α, 0]` in the level heading frame
    /// (the forward axis turned by `α` about body z in the body frame).
    pub fn set_walk_angle_rad(&mut self, angle_rad: f64) {
        self.walk_angle_rad = angle_rad;
    }

    /// See [`StepVelocityAccumulator::set_walk_angle_rad`].
    pub fn walk_angle_rad(&self) -> f64 {
        self.walk_angle_rad
    }

    /// Adds the epoch that just ended, of length `dt_s`.
    pub fn add(&mut self, ins: &Ins, dt_s: f64) {
        let c = ins.c_nb();
        let v = ins.vel_n_m_s();
        let (v_c, h) = frame_velocity(self.frame, &c, &v);
        self.v_int += v_c * dt_s;
        self.h_int += h * dt_s;
        self.t_int_s += dt_s;
        if self.transition {
            // The epoch's state is at its end: S and C include the epoch.
            let f_n = ins.f_n_m_s2();
            self.s_int += f_n * dt_s;
            self.c_int += c * dt_s;
            let hv = h.fixed_columns::<3>(0).into_owned();
            let hpsi = h.fixed_columns::<3>(3).into_owned();
            self.hv_s += hv * skew(&self.s_int) * dt_s;
            self.hv_c += hv * self.c_int * dt_s;
            self.hpsi_c += hpsi * self.c_int * dt_s;
            if self.transition_second_order {
                self.q_int += skew(&f_n) * self.c_int * dt_s;
                self.hv_q += hv * self.q_int * dt_s;
            }
        }
    }

    /// Removes an injected correction `dx` from the running mean.
    pub fn absorb(&mut self, dx: &StateVec) {
        if self.transition {
            // The epochs so far map to the state now through the transition so far.
            self.v_int -= self.design_int() * dx;
            return;
        }
        let mut e = SVector::<f64, 6>::zeros();
        e.fixed_rows_mut::<3>(0)
            .copy_from(&dx.fixed_rows::<3>(VEL.start));
        e.fixed_rows_mut::<3>(3)
            .copy_from(&dx.fixed_rows::<3>(ATT.start));
        self.v_int -= self.h_int * e;
    }

    /// `∫ H dt` over the stride so far against the full error state now (3 × 15): the
    /// VEL and ATT columns, and with the transition the ATT columns mapped to now and
    /// the BA and BG columns (see the type's docs).
    pub fn design_int(&self) -> SMatrix<f64, 3, N_STATES> {
        let mut h = SMatrix::<f64, 3, N_STATES>::zeros();
        let hv = self.h_int.fixed_columns::<3>(0).into_owned();
        let hpsi = self.h_int.fixed_columns::<3>(3).into_owned();
        h.fixed_view_mut::<3, 3>(0, VEL.start).copy_from(&hv);
        // `∫H_v · (S_end×) − ∫H_v (S×)`: the tilt's and heading's reach into the velocity.
        let hv_sx = hv * skew(&self.s_int) - self.hv_s;
        if self.transition && self.transition_attitude {
            let att = hpsi - hv_sx;
            h.fixed_view_mut::<3, 3>(0, ATT.start).copy_from(&att);
        } else {
            h.fixed_view_mut::<3, 3>(0, ATT.start).copy_from(&hpsi);
        }
        if self.transition && self.transition_biases {
            h.fixed_view_mut::<3, 3>(0, BA.start)
                .copy_from(&(hv * self.c_int - self.hv_c));
            let mut bg = -(hpsi * self.c_int - self.hpsi_c);
            if self.transition_second_order && self.transition_attitude {
                bg += hv_sx * self.c_int - hv * self.q_int + self.hv_q;
            }
            h.fixed_view_mut::<3, 3>(0, BG.start).copy_from(&bg);
        }
        h
    }

    /// Starts a new step.
    pub fn reset(&mut self) {
        self.v_int = Vector3::zeros();
        self.h_int = SMatrix::zeros();
        self.t_int_s = 0.0;
        self.s_int = Vector3::zeros();
        self.c_int = Matrix3::zeros();
        self.hv_s = Matrix3::zeros();
        self.hv_c = Matrix3::zeros();
        self.hpsi_c = Matrix3::zeros();
        self.q_int = Matrix3::zeros();
        self.hv_q = Matrix3::zeros();
    }

    /// Time accumulated, s.
    pub fn duration_s(&self) -> f64 {
        self.t_int_s
    }

    /// Mean velocity in the constraint frame, m/s (zero when empty).
    pub fn mean_velocity_m_s(&self) -> Vector3<f64> {
        if self.t_int_s > 0.0 {
            self.v_int / self.t_int_s
        } else {
            Vector3::zeros()
        }
    }

    /// The frame.
    pub fn frame(&self) -> StepFrame {
        self.frame
    }
}

/// Velocity in the constraint frame and its design block `[∂/∂δv, ∂/∂ψ]` (3 x 6).
///
/// `LevelHeading`: with `u = [cos ψ, sin ψ, 0]` (forward), `r = [sin ψ, −cos ψ, 0]`
/// (right), `ψ` the heading of [`heading_of`] and `h_ψ` the heading design row of eq. 6:
/// `v^c = [r·v, u·v, v_z]`, `∂/∂δv = [rᵀ; uᵀ; e_zᵀ]`,
/// `∂/∂ψ = [(u·v) h_ψ; −(r·v) h_ψ; 0]`.
///
/// `Body` (eq. 8): `v^c = ĉ_bn v`, `∂/∂δv = c_bn`, `∂/∂ψ = −c_bn (v×)`.
fn frame_velocity(
    frame: StepFrame,
    c_nb: &Matrix3<f64>,
    v: &Vector3<f64>,
) -> (Vector3<f64>, SMatrix<f64, 3, 6>) {
    let mut h = SMatrix::<f64, 3, 6>::zeros();
    match frame {
        StepFrame::LevelHeading => {
            let psi = heading_of(c_nb);
            let (s, co) = psi.sin_cos();
            let u = Vector3::new(co, s, 0.0);
            let rt = Vector3::new(s, -co, 0.0);
            let h_psi = heading_jacobian(c_nb);
            h.fixed_view_mut::<1, 3>(0, 0).copy_from(&rt.transpose());
            h.fixed_view_mut::<1, 3>(1, 0).copy_from(&u.transpose());
            h.fixed_view_mut::<1, 3>(2, 0)
                .copy_from(&RowVector3::new(0.0, 0.0, 1.0));
            h.fixed_view_mut::<1, 3>(0, 3)
                .copy_from(&(h_psi * u.dot(v)));
            h.fixed_view_mut::<1, 3>(1, 3)
                .copy_from(&(h_psi * -rt.dot(v)));
            (Vector3::new(rt.dot(v), u.dot(v), v.z), h)
        }
        StepFrame::Body { .. } => {
            let c_bn = c_nb.transpose();
            h.fixed_view_mut::<3, 3>(0, 0).copy_from(&c_bn);
            h.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-c_bn * skew(v)));
            (c_bn * v, h)
        }
    }
}

/// Step velocity update (eqs. 7-9): the walking velocity `ṽ^c = SL/Δt · e_fwd` against
/// the INS velocity averaged over the step in the constraint frame (`acc`):
/// `z = v̄^c − ṽ^c = H̄ [δv; ψ] + n`, `H̄` the step mean of the per-epoch design blocks
/// (see [`StepVelocityAccumulator`]). For `LevelHeading`, `e_fwd` is the second axis and
/// the lateral (first) and vertical (third) components are constrained to zero; for
/// `Body`, `e_fwd` is the configured body axis (eq. 7 with the paper's `[1, 0, 0]`).
pub fn step_velocity(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    acc: &StepVelocityAccumulator,
    speed_m_s: f64,
    sigmas: &StepVelocitySigmas,
) -> Result<UpdateOutcome> {
    let (z, h, r) = step_velocity_misclosure(acc, speed_m_s, sigmas)?;
    let out = ekf.update("step velocity", &z, &h, &r);
    apply(ins, out)
}

/// [`step_velocity`] that first checks the innovation against the filter's own
/// covariance: if its Mahalanobis² exceeds `max_mahalanobis2`, the filter's velocity is
/// known to be worse than `P` says (a phone in the hand: lever arm, scale errors,
/// unmodelled hand motion), so `P_vel` is inflated by `|z|² I` (a PSD addition: the
/// velocity error is now believed to be of the size of the misclosure, at most 2 m/s)
/// before the
/// update. One bad step then resets the velocity towards the step velocity instead of
/// nudging it, and the position and attitude, whose cross-covariances are untouched, are
/// not dragged by an overconfident gain. Returns the update and the Mahalanobis² before
/// any inflation.
pub fn step_velocity_robust(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    acc: &StepVelocityAccumulator,
    speed_m_s: f64,
    sigmas: &StepVelocitySigmas,
    max_mahalanobis2: f64,
) -> Result<(UpdateOutcome, f64)> {
    let (z, h, r) = step_velocity_misclosure(acc, speed_m_s, sigmas)?;
    ekf.flush();
    let d2 = inflate_velocity_on_outlier(ekf, &z, &h, &r, max_mahalanobis2)?;
    let out = ekf.update("step velocity", &z, &h, &r);
    Ok((apply(ins, out)?, d2))
}

/// [`step_velocity_robust`] on the velocity alone: the velocity is decorrelated from the
/// other states and `H` keeps only its velocity columns, so the update moves neither
/// attitude, biases nor position. For samples that cannot teach those (a clipped IMU):
/// the steps still hold the speed. Returns the update and the Mahalanobis² (of the
/// velocity-only update, before any inflation).
pub fn step_velocity_only(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    acc: &StepVelocityAccumulator,
    speed_m_s: f64,
    sigmas: &StepVelocitySigmas,
    max_mahalanobis2: f64,
) -> Result<(UpdateOutcome, f64)> {
    let (z, mut h, r) = step_velocity_misclosure(acc, speed_m_s, sigmas)?;
    h.fixed_view_mut::<3, 3>(0, ATT.start).fill(0.0);
    h.fixed_view_mut::<3, 3>(0, BA.start).fill(0.0);
    h.fixed_view_mut::<3, 3>(0, BG.start).fill(0.0);
    ekf.modify_each(|p, _| {
        for k in VEL.clone() {
            for j in 0..N_STATES {
                if !VEL.contains(&j) {
                    p[(k, j)] = 0.0;
                    p[(j, k)] = 0.0;
                }
            }
        }
    });
    let d2 = inflate_velocity_on_outlier(ekf, &z, &h, &r, max_mahalanobis2)?;
    let out = ekf.update("step velocity (velocity only)", &z, &h, &r);
    Ok((apply(ins, out)?, d2))
}

/// The Mahalanobis² of a step velocity update; above `max_mahalanobis2` the velocity
/// variance is first grown by the misclosure's square (the walker changed speed or
/// direction faster than the filter believes), so the update takes it instead of
/// pulling attitude and biases.
fn inflate_velocity_on_outlier<const M: usize>(
    ekf: &mut ErrorEkf,
    z: &SVector<f64, M>,
    h: &SMatrix<f64, M, N_STATES>,
    r: &SMatrix<f64, M, M>,
    max_mahalanobis2: f64,
) -> Result<f64> {
    let d2 = ekf.mahalanobis2(z, h, r)?;
    if d2 > max_mahalanobis2 {
        let mut p = *ekf.covariance();
        let mut block = p.fixed_view_mut::<3, 3>(VEL.start, VEL.start);
        // Capped at (2 m/s)²: a walker is never off by more, and a larger jump in P
        // costs precision in the Joseph update.
        block += Matrix3::identity() * z.norm_squared().min(4.0);
        ekf.set_covariance(p);
    }
    Ok(d2)
}

/// The step velocity update's innovation split by axis, before the update: per axis
/// (forward, lateral) the innovation's square `ν²` and the filter's share of its
/// variance `H P Hᵀ`, each per degree of freedom (the lateral axis of a
/// [`StepFrame::Body`] has two), with the current covariance (pending transitions
/// included). Their expectation under the model is `ν² = H P Hᵀ + σ²`, so
/// `ν² − H P Hᵀ` estimates the axis's measurement variance (covariance matching; the
/// adaptive step sigma of `PdrConfig::step_sigma_adapt_strides`).
pub fn step_velocity_axis_moments(
    ekf: &ErrorEkf,
    acc: &StepVelocityAccumulator,
    speed_m_s: f64,
    sigmas: &StepVelocitySigmas,
) -> Result<[StepAxisMoment; 2]> {
    let (z, h, _) = step_velocity_misclosure(acc, speed_m_s, sigmas)?;
    let p = ekf.current_covariance();
    let hph = h * p * h.transpose();
    let (sa, ca) = acc.walk_angle_rad.sin_cos();
    let (fwd, lat, dof_lat) = match acc.frame {
        StepFrame::LevelHeading => {
            let d = Vector3::new(-sa, ca, 0.0);
            let l = Vector3::new(ca, sa, 0.0);
            (d * d.transpose(), l * l.transpose(), 1.0)
        }
        StepFrame::Body { forward_b } => {
            let u = Vector3::from(forward_b).normalize();
            let u = Vector3::new(ca * u.x - sa * u.y, sa * u.x + ca * u.y, u.z);
            let pf = u * u.transpose();
            (pf, Matrix3::identity() - pf, 2.0)
        }
    };
    let moment = |proj: &Matrix3<f64>, dof: f64| StepAxisMoment {
        innovation2: (z.transpose() * proj * z)[(0, 0)] / dof,
        filter_var: (proj * hph * proj).trace() / dof,
    };
    Ok([moment(&fwd, 1.0), moment(&lat, dof_lat)])
}

/// One axis of [`step_velocity_axis_moments`], per degree of freedom, (m/s)².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepAxisMoment {
    /// The innovation's square along the axis.
    pub innovation2: f64,
    /// `H P Hᵀ` along the axis.
    pub filter_var: f64,
}

/// `z`, `H`, `R` of the step velocity update (see [`step_velocity`]).
fn step_velocity_misclosure(
    acc: &StepVelocityAccumulator,
    speed_m_s: f64,
    sigmas: &StepVelocitySigmas,
) -> Result<(Vector3<f64>, SMatrix<f64, 3, N_STATES>, Matrix3<f64>)> {
    check_finite("step speed", &[speed_m_s, acc.walk_angle_rad])?;
    let (sa, ca) = acc.walk_angle_rad.sin_cos();
    if acc.t_int_s <= 0.0 {
        return Err(InsPdrError::InvalidInput(
            "step velocity: empty step".into(),
        ));
    }
    let h = acc.design_int() / acc.t_int_s;
    let v = acc.mean_velocity_m_s();
    let (z, r) = match acc.frame {
        // Eq. 9 with the walking direction turned by the misalignment (0 by default).
        StepFrame::LevelHeading => (v - Vector3::new(-sa, ca, 0.0) * speed_m_s, {
            // The forward and lateral sigmas along the turned axes.
            let (d, l) = (Vector3::new(-sa, ca, 0.0), Vector3::new(ca, sa, 0.0));
            d * d.transpose() * sigmas.forward_m_s.powi(2)
                + l * l.transpose() * sigmas.lateral_m_s.powi(2)
                + Vector3::z() * Vector3::z().transpose() * sigmas.vertical_m_s.powi(2)
        }),
        StepFrame::Body { forward_b } => {
            check_finite("step forward axis", &forward_b)?;
            let fwd = Vector3::from(forward_b);
            let n = fwd.norm();
            if n < 1e-9 {
                return Err(InsPdrError::InvalidInput(
                    "step forward axis is zero".into(),
                ));
            }
            let u = fwd / n;
            let u = Vector3::new(ca * u.x - sa * u.y, sa * u.x + ca * u.y, u.z);
            let pf = u * u.transpose();
            // Forward sigma along the axis, the lateral one across it (body axes do not
            // separate lateral from vertical).
            let r = pf * sigmas.forward_m_s.powi(2)
                + (Matrix3::identity() - pf) * sigmas.lateral_m_s.powi(2);
            (v - u * speed_m_s, r)
        }
    };
    Ok((z, h, r))
}

/// Design matrix of the horizontal position measurement (eq. 27, first two rows).
fn h_pos2() -> SMatrix<f64, 2, N_STATES> {
    let mut h = SMatrix::<f64, 2, N_STATES>::zeros();
    h.fixed_view_mut::<2, 2>(0, POS.start)
        .copy_from(&Matrix2::identity());
    h
}

/// Design matrix of the 3-D position measurement `H = [I 0]` (eq. 27).
fn h_pos3() -> SMatrix<f64, 3, N_STATES> {
    let mut h = SMatrix::<f64, 3, N_STATES>::zeros();
    h.fixed_view_mut::<3, 3>(0, POS.start)
        .copy_from(&Matrix3::identity());
    h
}

/// Squared Mahalanobis distance of a horizontal position measurement (gate statistic,
/// χ² with 2 degrees of freedom).
pub fn position2_mahalanobis2(
    ins: &Ins,
    ekf: &ErrorEkf,
    pos_m: [f64; 2],
    cov_m2: [[f64; 2]; 2],
) -> Result<f64> {
    let (z, r) = pos2_misclosure(ins, pos_m, cov_m2)?;
    ekf.mahalanobis2(&z, &h_pos2(), &r)
}

/// [`position2_mahalanobis2`] keeping the propagated covariance for the update that may
/// follow ([`ErrorEkf::mahalanobis2_keeping`]).
pub fn position2_mahalanobis2_keeping(
    ins: &Ins,
    ekf: &mut ErrorEkf,
    pos_m: [f64; 2],
    cov_m2: [[f64; 2]; 2],
) -> Result<f64> {
    let (z, r) = pos2_misclosure(ins, pos_m, cov_m2)?;
    ekf.mahalanobis2_keeping(&z, &h_pos2(), &r)
}

/// [`position2_mahalanobis2`] with the shadow covariance
/// ([`ErrorEkf::shadow_mahalanobis2`]); `None` when the filter keeps none.
pub fn position2_mahalanobis2_shadow(
    ins: &Ins,
    ekf: &ErrorEkf,
    pos_m: [f64; 2],
    cov_m2: [[f64; 2]; 2],
) -> Result<Option<f64>> {
    let (z, r) = pos2_misclosure(ins, pos_m, cov_m2)?;
    ekf.shadow_mahalanobis2(&z, &h_pos2(), &r).transpose()
}

fn pos2_misclosure(
    ins: &Ins,
    pos_m: [f64; 2],
    cov: [[f64; 2]; 2],
) -> Result<(Vector2<f64>, Matrix2<f64>)> {
    check_finite("position measurement", &pos_m)?;
    check_finite(
        "position covariance",
        &[cov[0][0], cov[0][1], cov[1][0], cov[1][1]],
    )?;
    let p = ins.pos_n_m();
    // Eq. 25: δz = p̂_ins − p̃.
    let z = Vector2::new(p.x - pos_m[0], p.y - pos_m[1]);
    let r = Matrix2::new(cov[0][0], cov[0][1], cov[1][0], cov[1][1]);
    Ok((z, 0.5 * (r + r.transpose())))
}

/// Horizontal position update (eqs. 25-27 with the first two rows of `H`): what
/// magnetic matching feeds back. `cov_m2` is the measurement covariance, m².
pub fn position2(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    pos_m: [f64; 2],
    cov_m2: [[f64; 2]; 2],
) -> Result<UpdateOutcome> {
    position2_in(CovarianceForm::Joseph, ins, ekf, pos_m, cov_m2)
}

/// [`position2`] with the covariance update in `form`.
pub fn position2_in(
    form: CovarianceForm,
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    pos_m: [f64; 2],
    cov_m2: [[f64; 2]; 2],
) -> Result<UpdateOutcome> {
    let (z, r) = pos2_misclosure(ins, pos_m, cov_m2)?;
    let out = ekf
        .update_gated_in(form, "position", &z, &h_pos2(), &r, f64::INFINITY)
        .and_then(|o| o.ok_or(InsPdrError::SingularInnovation("position")));
    apply(ins, out)
}

/// [`position2`] only if the innovation's Mahalanobis² is at most `max_mahalanobis2`
/// (`Ok(None)` otherwise, nothing changed).
pub fn position2_gated(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    pos_m: [f64; 2],
    cov_m2: [[f64; 2]; 2],
    max_mahalanobis2: f64,
) -> Result<Option<UpdateOutcome>> {
    let (z, r) = pos2_misclosure(ins, pos_m, cov_m2)?;
    match ekf.update_gated("position", &z, &h_pos2(), &r, max_mahalanobis2)? {
        Some(out) => apply(ins, Ok(out)).map(Some),
        None => Ok(None),
    }
}

/// A measurement linear in the horizontal position error: misclosure
/// `z = h(x̂) − z̃ ≈ G δr_xy + n`, `n ~ N(0, R)`, with `g[i] = [∂h_i/∂x, ∂h_i/∂y]`
/// (e.g. a map value at the estimated position against the measured one, with the map's
/// gradient). Returns `None`, without updating, when the innovation's Mahalanobis²
/// exceeds `max_mahalanobis2`.
pub fn position2_linear(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    misclosure: [f64; 2],
    g: [[f64; 2]; 2],
    cov: [[f64; 2]; 2],
    max_mahalanobis2: f64,
) -> Result<Option<UpdateOutcome>> {
    let form = CovarianceForm::Joseph;
    position2_linear_in(form, ins, ekf, misclosure, g, cov, max_mahalanobis2)
}

/// [`position2_linear`] with the covariance update in `form`.
pub fn position2_linear_in(
    form: CovarianceForm,
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    misclosure: [f64; 2],
    g: [[f64; 2]; 2],
    cov: [[f64; 2]; 2],
    max_mahalanobis2: f64,
) -> Result<Option<UpdateOutcome>> {
    check_finite("linear position measurement", &misclosure)?;
    let z = Vector2::new(misclosure[0], misclosure[1]);
    let mut h = SMatrix::<f64, 2, N_STATES>::zeros();
    h.fixed_view_mut::<2, 2>(0, POS.start)
        .copy_from(&Matrix2::new(g[0][0], g[0][1], g[1][0], g[1][1]));
    let r = Matrix2::new(cov[0][0], cov[0][1], cov[1][0], cov[1][1]);
    let r = 0.5 * (r + r.transpose());
    match ekf.update_gated_in(form, "linear position", &z, &h, &r, max_mahalanobis2)? {
        Some(out) => apply(ins, Ok(out)).map(Some),
        None => Ok(None),
    }
}

/// 3-D position update (eqs. 25-27), `H = [I 0]`.
pub fn position3(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    pos_m: [f64; 3],
    cov_m2: [[f64; 3]; 3],
) -> Result<UpdateOutcome> {
    check_finite("position measurement", &pos_m)?;
    for row in &cov_m2 {
        check_finite("position covariance", row)?;
    }
    let z = ins.pos_n_m() - Vector3::from(pos_m);
    let r = Matrix3::from_fn(|i, j| cov_m2[i][j]);
    let out = ekf.update("position", &z, &h_pos3(), &(0.5 * (r + r.transpose())));
    apply(ins, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ekf::{ImuNoise, InitialSigmas};
    use crate::types::ImuSample;

    const DT: f64 = 0.01;

    /// A stride from rest: forward (body +y) acceleration `a` for `n` epochs, turning at
    /// `w` rad/s about body z.
    fn samples(n: usize, a: f64, w: f64) -> Vec<ImuSample> {
        (1..=n)
            .map(|k| ImuSample {
                t_s: k as f64 * DT,
                gyro_rad_s: [0.0, 0.0, w],
                accel_m_s2: [0.0, a, 9.80665],
            })
            .collect()
    }

    /// The error state of `est` against `truth` (estimate minus truth, `ĉ = (I − ψ×) c`;
    /// the truth's bias estimates are zero, the sensor's biases too).
    fn error_state(est: &Ins, truth: &Ins) -> StateVec {
        let mut dx = StateVec::zeros();
        dx.fixed_rows_mut::<3>(POS.start)
            .copy_from(&(est.pos_n_m() - truth.pos_n_m()));
        dx.fixed_rows_mut::<3>(VEL.start)
            .copy_from(&(est.vel_n_m_s() - truth.vel_n_m_s()));
        let a = Matrix3::identity() - est.c_nb() * truth.c_nb().transpose();
        let s = 0.5 * (a - a.transpose());
        dx.fixed_rows_mut::<3>(ATT.start)
            .copy_from(&Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)]));
        dx.fixed_rows_mut::<3>(BG.start)
            .copy_from(&est.bias_gyro_rad_s());
        dx.fixed_rows_mut::<3>(BA.start)
            .copy_from(&est.bias_accel_m_s2());
        dx
    }

    /// The stride-mean velocity of `ins` in the level heading frame over `samples`, and
    /// the accumulator.
    fn stride(
        mut ins: Ins,
        samples: &[ImuSample],
        transition: bool,
    ) -> (Ins, StepVelocityAccumulator) {
        let mut acc = StepVelocityAccumulator::new(StepFrame::LevelHeading);
        acc.set_transition(transition);
        for s in samples {
            let dt = ins.propagate(s).unwrap();
            acc.add(&ins, dt);
        }
        (ins, acc)
    }

    /// A heading error alone, from rest: the heading-frame velocity is the truth's
    /// exactly (the INS integrates the same accelerations in a turned frame), so the
    /// stride's misclosure is zero. The design mapped through the transition predicts
    /// that (to second order); the constant-error design predicts `ψ (v_end − v̄)`.
    #[test]
    fn a_heading_error_from_rest_is_not_seen_with_the_transition() {
        let s = samples(60, 2.0, 0.0);
        let truth = Ins::new(0.0, [0.0; 3], [0.0; 3], 0.0, 0.0, 0.4).unwrap();
        let est = Ins::new(0.0, [0.0; 3], [0.0; 3], 0.0, 0.0, 0.4 + 0.02).unwrap();
        let (t_end, a_t) = stride(truth, &s, false);
        for transition in [false, true] {
            let (e_end, a_e) = stride(est, &s, transition);
            let actual = a_e.mean_velocity_m_s() - a_t.mean_velocity_m_s();
            assert!(actual.norm() < 1e-12, "{actual}");
            let dx = error_state(&e_end, &t_end);
            let pred = a_e.design_int() / a_e.duration_s() * dx;
            if transition {
                // Second order: v_end (1 − cos ψ) ≈ 2.4e-4 m/s.
                assert!(pred.norm() < 3e-4, "{pred}");
            } else {
                // v_end 1.2, v̄ ≈ 0.6 m/s: ψ (v_end − v̄) ≈ 0.012 m/s.
                assert!((pred.norm() - 0.012).abs() < 0.001, "{pred}");
            }
        }
    }

    /// Every error at once (velocity, tilt, heading, both biases) over a turning,
    /// accelerating stride: the transition's design predicts the misclosure to a small
    /// fraction of what the constant-error design misses.
    #[test]
    fn the_transition_predicts_the_misclosure_of_an_accelerating_stride() {
        let s = samples(60, 2.0, 0.3);
        let truth = Ins::new(0.0, [0.0; 3], [0.0; 3], 0.0, 0.0, 0.4).unwrap();
        let est = Ins::new(0.0, [0.0; 3], [0.01, -0.02, 0.0], 0.004, -0.003, 0.41)
            .unwrap()
            .with_biases([0.002, -0.001, 0.003], [0.05, -0.04, 0.02]);
        let (t_end, a_t) = stride(truth, &s, false);
        let mut miss = [0.0; 2];
        for (i, transition) in [false, true].into_iter().enumerate() {
            let (e_end, a_e) = stride(est, &s, transition);
            let actual = a_e.mean_velocity_m_s() - a_t.mean_velocity_m_s();
            let dx = error_state(&e_end, &t_end);
            let pred = a_e.design_int() / a_e.duration_s() * dx;
            miss[i] = (pred - actual).norm();
        }
        assert!(miss[0] > 0.01, "{miss:?}");
        assert!(miss[1] < 0.1 * miss[0], "{miss:?}");
    }

    /// Gyro bias errors alone over a turning, accelerating stride: they reach the
    /// velocity only through the attitude they turn (`δb_g → ψ → δv`, second order in
    /// the transition), so the first-order design misses that part of the misclosure;
    /// with the second-order term the prediction is several times closer.
    #[test]
    fn the_second_order_term_predicts_a_gyro_bias_misclosure() {
        let s = samples(100, 2.0, 0.3);
        let truth = Ins::new(0.0, [0.0; 3], [0.0; 3], 0.0, 0.0, 0.4).unwrap();
        let est = Ins::new(0.0, [0.0; 3], [0.0; 3], 0.0, 0.0, 0.4)
            .unwrap()
            .with_biases([0.02, -0.015, 0.01], [0.0; 3]);
        let (t_end, a_t) = stride(truth, &s, false);
        let mut miss = [0.0; 2];
        for (i, second) in [false, true].into_iter().enumerate() {
            let mut acc = StepVelocityAccumulator::new(StepFrame::LevelHeading);
            acc.set_transition(true);
            acc.set_transition_second_order(second);
            let mut e = est;
            for smp in &s {
                let dt = e.propagate(smp).unwrap();
                acc.add(&e, dt);
            }
            let actual = acc.mean_velocity_m_s() - a_t.mean_velocity_m_s();
            let dx = error_state(&e, &t_end);
            let pred = acc.design_int() / acc.duration_s() * dx;
            miss[i] = (pred - actual).norm();
            if second {
                assert!(actual.norm() > 0.01, "{actual}");
            }
        }
        assert!(miss[0] > 0.005, "{miss:?}");
        assert!(miss[1] < 0.2 * miss[0], "{miss:?}");
    }

    /// A walker starting from rest with a heading sigma of 20° and a small velocity
    /// sigma (after a stand's ZUPTs): the first stride update keeps the heading sigma
    /// with the transition (20.0°); taken constant, the errors make the acceleration read
    /// as a heading observation and the sigma falls (to 14.9° in this one 0.6 s stride).
    #[test]
    fn the_first_stride_from_rest_keeps_the_heading_variance_with_the_transition() {
        let s = samples(60, 2.0, 0.0);
        let sig = InitialSigmas {
            heading_rad: 20f64.to_radians(),
            vel_m_s: 0.02,
            ..InitialSigmas::default()
        };
        let mut after = [0.0; 2];
        for (i, transition) in [false, true].into_iter().enumerate() {
            let mut ekf = ErrorEkf::from_sigmas(&sig, ImuNoise::default()).unwrap();
            let mut ins = Ins::new(0.0, [0.0; 3], [0.0; 3], 0.0, 0.0, 0.4).unwrap();
            let mut acc = StepVelocityAccumulator::new(StepFrame::LevelHeading);
            acc.set_transition(transition);
            for smp in &s {
                let dt = ins.propagate(smp).unwrap();
                ekf.predict(&ins.c_nb(), &ins.f_n_m_s2(), dt);
                acc.add(&ins, dt);
            }
            let speed = acc.mean_velocity_m_s().y;
            step_velocity(
                &mut ins,
                &mut ekf,
                &acc,
                speed,
                &StepVelocitySigmas::default(),
            )
            .unwrap();
            after[i] = ekf.covariance()[(ATT.start + 2, ATT.start + 2)]
                .sqrt()
                .to_degrees();
        }
        assert!(after[0] < 16.0, "{after:?}");
        assert!(after[1] > 19.9, "{after:?}");
    }
}
