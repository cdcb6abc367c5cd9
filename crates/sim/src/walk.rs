//! Walking kinematics: a plan of legs becomes a continuous, exact trajectory of the phone.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::path::{dist, wrap, Path, MAX_ROUNDED_TURN_RAD};
use crate::SimError;

/// One leg of a walk.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Leg {
    /// Walk in a straight line to this map-frame point (metres). Consecutive `Walk` legs
    /// are walked without stopping, corners rounded by [`GaitParams::corner_radius_m`].
    Walk {
        /// Target point, metres.
        to_m: [f64; 2],
    },
    /// Stand still for this long. A change of direction across a stand is turned in place.
    Stand {
        /// Duration, seconds.
        duration_s: f64,
    },
}

/// A walk: where it starts and what the walker does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WalkPlan {
    /// Start position, metres.
    pub start_m: [f64; 2],
    /// Initial heading (walking direction, counter-clockwise from east, rad); `None` =
    /// the direction of the first walking leg.
    pub start_heading_rad: Option<f64>,
    /// The legs, in order.
    pub legs: Vec<Leg>,
}

/// How the walker walks and holds the phone.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GaitParams {
    /// Cruise speed, m/s.
    pub speed_m_s: f64,
    /// Step frequency, Hz (one step = one foot).
    pub step_freq_hz: f64,
    /// Time to speed up from standing to cruise (and to slow down), seconds.
    pub ramp_s: f64,
    /// Vertical bounce amplitude of the phone at the step frequency, metres.
    pub bounce_m: f64,
    /// Forward surge amplitude at the step frequency, metres.
    pub surge_m: f64,
    /// Lateral sway amplitude at half the step frequency, metres.
    pub sway_m: f64,
    /// Pitch wobble amplitude at the step frequency, rad.
    pub pitch_wobble_rad: f64,
    /// Roll wobble amplitude at half the step frequency, rad.
    pub roll_wobble_rad: f64,
    /// Yaw wobble amplitude at half the step frequency, rad.
    pub yaw_wobble_rad: f64,
    /// Mean pitch of the phone (top tilted up, rotation about body x), rad.
    pub base_pitch_rad: f64,
    /// Mean roll of the phone (rotation about body y), rad.
    pub base_roll_rad: f64,
    /// Mean yaw of the phone relative to the walking direction, rad.
    pub yaw_offset_rad: f64,
    /// Slow wander of that yaw offset (how a hand-held phone's pointing drifts from the
    /// walking direction): amplitude, rad, of `sin(2 pi t / yaw_offset_period_s)`.
    /// Default 0.
    pub yaw_offset_wander_rad: f64,
    /// Period of the yaw-offset wander, seconds. Default 90.
    pub yaw_offset_period_s: f64,
    /// Height of the phone above the floor, metres.
    pub phone_height_m: f64,
    /// Radius of rounded corners between walking legs, metres.
    pub corner_radius_m: f64,
    /// Turn rate when turning in place during a stand, rad/s.
    pub turn_in_place_rad_s: f64,
}

impl Default for GaitParams {
    fn default() -> Self {
        Self {
            speed_m_s: 1.2,
            step_freq_hz: 1.8,
            ramp_s: 0.8,
            bounce_m: 0.025,
            surge_m: 0.015,
            sway_m: 0.02,
            pitch_wobble_rad: 2.0f64.to_radians(),
            roll_wobble_rad: 2.0f64.to_radians(),
            yaw_wobble_rad: 1.5f64.to_radians(),
            base_pitch_rad: 15.0f64.to_radians(),
            base_roll_rad: 0.0,
            yaw_offset_rad: 0.0,
            yaw_offset_wander_rad: 0.0,
            yaw_offset_period_s: 90.0,
            phone_height_m: 1.2,
            corner_radius_m: 0.6,
            turn_in_place_rad_s: 90.0f64.to_radians(),
        }
    }
}

/// A detected-by-construction step: the instant a foot lands.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepEvent {
    /// Time of the step, seconds.
    pub t_s: f64,
    /// Distance the walker's body travelled since the previous step (or since starting).
    pub length_m: f64,
}

/// Exact state of the phone at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KinSample {
    /// Time, seconds.
    pub t_s: f64,
    /// Phone position, ENU metres (z = height above the floor).
    pub pos_n_m: [f64; 3],
    /// Phone velocity, ENU m/s.
    pub vel_n_m_s: [f64; 3],
    /// Phone acceleration, ENU m/s² (gravity not included).
    pub acc_n_m_s2: [f64; 3],
    /// Body-to-navigation rotation matrix, row-major (`v_n = c_nb * v_b`).
    pub c_nb: [[f64; 3]; 3],
    /// Angular rate of the body frame, expressed in the body frame, rad/s.
    pub omega_b_rad_s: [f64; 3],
    /// Walking direction of the walker's body, rad (ENU, counter-clockwise from east).
    pub heading_rad: f64,
    /// Whether the walker is walking (false while standing).
    pub walking: bool,
}

#[derive(Debug, Clone)]
enum Phase {
    Stand {
        t0: f64,
        t1: f64,
        pos: [f64; 2],
        heading_from: f64,
        heading_to: f64,
    },
    Move {
        t0: f64,
        t1: f64,
        path: Path,
        speed: f64,
        ramp: f64,
        /// Added to the path's own heading to keep heading continuous (unwrapped).
        heading_offset: f64,
    },
}

/// A planned walk turned into a continuous trajectory; evaluate it anywhere with
/// [`Walk::state_at`].
#[derive(Debug, Clone)]
pub struct Walk {
    phases: Vec<Phase>,
    gait: GaitParams,
    duration_s: f64,
    steps: Vec<StepEvent>,
}

/// Finite-difference half step for velocity, acceleration and angular rate, seconds.
const FD_H_S: f64 = 1e-3;

impl Walk {
    /// Builds the trajectory of `plan` walked with `gait`.
    pub fn new(plan: &WalkPlan, gait: &GaitParams) -> Result<Self, SimError> {
        validate(plan, gait)?;
        let mut phases = Vec::new();
        let mut t = 0.0;
        let mut pos = plan.start_m;
        let mut pending: Vec<[f64; 2]> = vec![pos];
        // Heading the walker faces now.
        let mut heading = plan.start_heading_rad.unwrap_or_else(|| {
            plan.legs
                .iter()
                .find_map(|l| match l {
                    Leg::Walk { to_m } if dist(*to_m, pos) > 1e-9 => {
                        Some((to_m[1] - pos[1]).atan2(to_m[0] - pos[0]))
                    }
                    _ => None,
                })
                .unwrap_or(0.0)
        });
        let flush = |pending: &mut Vec<[f64; 2]>,
                     phases: &mut Vec<Phase>,
                     t: &mut f64,
                     heading: &mut f64| {
            if pending.len() < 2 {
                return;
            }
            let path = Path::rounded(pending, gait.corner_radius_m);
            let start = *pending.last().expect("non-empty");
            pending.clear();
            pending.push(start);
            let Some((h0, h1)) = path.end_headings() else {
                return;
            };
            // Turn in place first if the path starts in another direction.
            let turn = wrap(h0 - *heading);
            if turn.abs() > 1e-6 {
                let dur = (turn.abs() / gait.turn_in_place_rad_s).max(0.5);
                let p0 = path.at(0.0).pos_m;
                phases.push(Phase::Stand {
                    t0: *t,
                    t1: *t + dur,
                    pos: p0,
                    heading_from: *heading,
                    heading_to: *heading + turn,
                });
                *t += dur;
            }
            let (speed, dur) = move_profile(path.length_m(), gait.speed_m_s, gait.ramp_s);
            // Keep heading continuous (unwrapped) from phase to phase.
            let heading_offset = *heading + turn - h0;
            phases.push(Phase::Move {
                t0: *t,
                t1: *t + dur,
                path,
                speed,
                ramp: gait.ramp_s,
                heading_offset,
            });
            *t += dur;
            *heading += turn + (h1 - h0);
        };
        for leg in &plan.legs {
            match *leg {
                Leg::Walk { to_m } => {
                    // Too sharp to walk round: stop and turn in place.
                    if pending.len() >= 2 {
                        let a = pending[pending.len() - 2];
                        let d_in = (pos[1] - a[1]).atan2(pos[0] - a[0]);
                        let d_out = (to_m[1] - pos[1]).atan2(to_m[0] - pos[0]);
                        if dist(to_m, pos) > 1e-9 && wrap(d_out - d_in).abs() > MAX_ROUNDED_TURN_RAD
                        {
                            flush(&mut pending, &mut phases, &mut t, &mut heading);
                        }
                    }
                    if dist(to_m, pos) > 1e-9 {
                        pending.push(to_m);
                        pos = to_m;
                    }
                }
                Leg::Stand { duration_s } => {
                    flush(&mut pending, &mut phases, &mut t, &mut heading);
                    if duration_s > 0.0 {
                        phases.push(Phase::Stand {
                            t0: t,
                            t1: t + duration_s,
                            pos,
                            heading_from: heading,
                            heading_to: heading,
                        });
                        t += duration_s;
                    }
                }
            }
        }
        flush(&mut pending, &mut phases, &mut t, &mut heading);
        if phases.is_empty() {
            return Err(SimError::InvalidPlan(
                "the plan neither walks nor stands".into(),
            ));
        }
        let mut walk = Walk {
            phases,
            gait: *gait,
            duration_s: t,
            steps: Vec::new(),
        };
        walk.steps = walk.compute_steps();
        Ok(walk)
    }

    /// Total duration, seconds (the walk runs from t = 0).
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// The gait this walk was built with.
    pub fn gait(&self) -> &GaitParams {
        &self.gait
    }

    /// Steps by construction: one per gait cycle half (foot landing) while walking.
    pub fn steps(&self) -> &[StepEvent] {
        &self.steps
    }

    /// Total distance the walker's body travels, metres.
    pub fn distance_m(&self) -> f64 {
        self.phases
            .iter()
            .map(|p| match p {
                Phase::Move { path, .. } => path.length_m(),
                Phase::Stand { .. } => 0.0,
            })
            .sum()
    }

    fn phase_index(&self, t: f64) -> usize {
        let i = self.phases.partition_point(|p| phase_t0(p) <= t);
        i.saturating_sub(1)
    }

    /// Walker's body position (2D), walking direction, speed, step phase (cycles since the
    /// phase started, per foot) and gait amplitude envelope at `t`.
    fn body_at(&self, t: f64) -> BodyState {
        let t = t.clamp(0.0, self.duration_s);
        match &self.phases[self.phase_index(t)] {
            Phase::Stand {
                t0,
                t1,
                pos,
                heading_from,
                heading_to,
            } => {
                let x = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
                let w = 0.5 - 0.5 * (PI * x.clamp(0.0, 1.0)).cos();
                BodyState {
                    pos: *pos,
                    heading: heading_from + w * (heading_to - heading_from),
                    step_phase: 0.0,
                    envelope: 0.0,
                    walking: false,
                }
            }
            Phase::Move {
                t0,
                t1,
                path,
                speed,
                ramp,
                heading_offset,
            } => {
                let tau = t - t0;
                let (s, v) = move_distance(tau, t1 - t0, path.length_m(), *speed, *ramp);
                let pp = path.at(s);
                let unwrapped = heading_offset + pp.heading_rad;
                let e = (v / self.gait.speed_m_s).clamp(0.0, 1.0);
                BodyState {
                    pos: pp.pos_m,
                    heading: unwrapped,
                    step_phase: self.gait.step_freq_hz * tau,
                    envelope: e * e,
                    walking: true,
                }
            }
        }
    }

    /// Phone position (ENU, metres) and attitude at `t`, exact.
    fn pose_at(&self, t: f64) -> ([f64; 3], [[f64; 3]; 3], BodyState) {
        let b = self.body_at(t);
        let g = &self.gait;
        let phi = b.step_phase;
        let e = b.envelope;
        let (c, s) = (b.heading.cos(), b.heading.sin());
        let surge = g.surge_m * e * (2.0 * PI * phi).sin();
        let sway = g.sway_m * e * (PI * phi).sin();
        // Lowest point at each foot landing (integer phase).
        let bounce = -g.bounce_m * e * (2.0 * PI * phi).cos();
        // Forward (c, s), right (s, -c).
        let pos = [
            b.pos[0] + c * surge + s * sway,
            b.pos[1] + s * surge - c * sway,
            g.phone_height_m + bounce,
        ];
        let wander = if g.yaw_offset_period_s > 0.0 {
            g.yaw_offset_wander_rad * (2.0 * PI * t / g.yaw_offset_period_s).sin()
        } else {
            0.0
        };
        let yaw =
            b.heading + g.yaw_offset_rad + wander + g.yaw_wobble_rad * e * (PI * phi + 0.3).sin();
        let pitch = g.base_pitch_rad + g.pitch_wobble_rad * e * (2.0 * PI * phi + 0.5).sin();
        let roll = g.base_roll_rad + g.roll_wobble_rad * e * (PI * phi + 1.0).sin();
        (pos, c_nb_from_euler(yaw, pitch, roll), b)
    }

    /// Exact kinematic state at `t` (velocity, acceleration and angular rate by central
    /// differences of the exact pose with a 1 ms half step).
    pub fn state_at(&self, t_s: f64) -> KinSample {
        let h = FD_H_S;
        let (p0, c0, b) = self.pose_at(t_s);
        let (pm, cm, _) = self.pose_at(t_s - h);
        let (pp, cp, _) = self.pose_at(t_s + h);
        let mut vel = [0.0; 3];
        let mut acc = [0.0; 3];
        for k in 0..3 {
            vel[k] = (pp[k] - pm[k]) / (2.0 * h);
            acc[k] = (pp[k] - 2.0 * p0[k] + pm[k]) / (h * h);
        }
        // c_m^T c_p = exp([w x] 2h), w in body axes.
        let r = mat_mul(&transpose(&cm), &cp);
        let omega = so3_log(&r).map(|w| w / (2.0 * h));
        KinSample {
            t_s,
            pos_n_m: p0,
            vel_n_m_s: vel,
            acc_n_m_s2: acc,
            c_nb: c0,
            omega_b_rad_s: omega,
            heading_rad: b.heading,
            walking: b.walking,
        }
    }

    fn compute_steps(&self) -> Vec<StepEvent> {
        let mut steps = Vec::new();
        let mut travelled = 0.0;
        for p in &self.phases {
            if let Phase::Move {
                t0,
                t1,
                path,
                speed,
                ramp,
                ..
            } = p
            {
                let n = ((t1 - t0) * self.gait.step_freq_hz).floor() as usize;
                let mut prev = 0.0;
                for k in 1..=n {
                    let tau = k as f64 / self.gait.step_freq_hz;
                    let (s, _) = move_distance(tau, t1 - t0, path.length_m(), *speed, *ramp);
                    let length = travelled + s - prev;
                    prev = s;
                    travelled = 0.0;
                    steps.push(StepEvent {
                        t_s: t0 + tau,
                        length_m: length,
                    });
                }
                // Distance after the last full step carries into the next phase's first step.
                travelled += path.length_m() - prev;
            }
        }
        steps
    }
}

#[derive(Debug, Clone, Copy)]
struct BodyState {
    pos: [f64; 2],
    heading: f64,
    step_phase: f64,
    envelope: f64,
    walking: bool,
}

fn phase_t0(p: &Phase) -> f64 {
    match p {
        Phase::Stand { t0, .. } | Phase::Move { t0, .. } => *t0,
    }
}

/// Cruise speed and duration of a move of `length` with cosine speed ramps.
fn move_profile(length: f64, speed: f64, ramp: f64) -> (f64, f64) {
    // Each ramp covers speed * ramp / 2.
    if speed * ramp >= length {
        let v = length / ramp;
        (v, 2.0 * ramp)
    } else {
        (speed, 2.0 * ramp + (length - speed * ramp) / speed)
    }
}

/// Distance and speed `tau` seconds into a move of duration `dur`.
fn move_distance(tau: f64, dur: f64, length: f64, v: f64, ramp: f64) -> (f64, f64) {
    let up = |x: f64| -> (f64, f64) {
        let x = x.clamp(0.0, ramp);
        let s = 0.5 * v * (x - ramp / PI * (PI * x / ramp).sin());
        let sp = 0.5 * v * (1.0 - (PI * x / ramp).cos());
        (s, sp)
    };
    let tau = tau.clamp(0.0, dur);
    if tau <= ramp {
        up(tau)
    } else if tau >= dur - ramp {
        let (s, sp) = up(dur - tau);
        (length - s, sp)
    } else {
        (0.5 * v * ramp + v * (tau - ramp), v)
    }
}

/// Body-to-ENU rotation for a phone whose top (body +y) points at `yaw` (ENU angle of the
/// walking direction), tilted up by `pitch` (about body x) and rolled by `roll` (about
/// body y): `c_nb = Rz(yaw - pi/2) Rx(pitch) Ry(roll)`.
pub fn c_nb_from_euler(yaw: f64, pitch: f64, roll: f64) -> [[f64; 3]; 3] {
    let rz = rot_z(yaw - PI / 2.0);
    let (cp, sp) = (pitch.cos(), pitch.sin());
    let rx = [[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]];
    let (cr, sr) = (roll.cos(), roll.sin());
    let ry = [[cr, 0.0, sr], [0.0, 1.0, 0.0], [-sr, 0.0, cr]];
    mat_mul(&mat_mul(&rz, &rx), &ry)
}

fn rot_z(a: f64) -> [[f64; 3]; 3] {
    let (c, s) = (a.cos(), a.sin());
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

pub(crate) fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

pub(crate) fn transpose(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = a[j][i];
        }
    }
    m
}

pub(crate) fn mat_vec(a: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [
        a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
        a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
        a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2],
    ]
}

/// Rotation vector of a rotation matrix (the inverse of the exponential map).
pub(crate) fn so3_log(r: &[[f64; 3]; 3]) -> [f64; 3] {
    let skew = [r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]];
    let sin2 = (skew[0] * skew[0] + skew[1] * skew[1] + skew[2] * skew[2]).sqrt(); // 2 sin(angle)
    let cos2 = r[0][0] + r[1][1] + r[2][2] - 1.0; // 2 cos(angle)
    let angle = sin2.atan2(cos2);
    let k = if sin2 < 1e-12 { 0.5 } else { angle / sin2 };
    skew.map(|x| x * k)
}

fn validate(plan: &WalkPlan, gait: &GaitParams) -> Result<(), SimError> {
    let finite = |x: f64| x.is_finite();
    if !plan.start_m.iter().all(|&x| finite(x)) {
        return Err(SimError::InvalidPlan("start is not finite".into()));
    }
    for (k, leg) in plan.legs.iter().enumerate() {
        match leg {
            Leg::Walk { to_m } if !to_m.iter().all(|&x| finite(x)) => {
                return Err(SimError::InvalidPlan(format!("leg {k}: target not finite")));
            }
            Leg::Stand { duration_s } if !(finite(*duration_s) && *duration_s >= 0.0) => {
                return Err(SimError::InvalidPlan(format!(
                    "leg {k}: stand duration {duration_s}"
                )));
            }
            _ => {}
        }
    }
    let positive = [
        gait.speed_m_s,
        gait.step_freq_hz,
        gait.ramp_s,
        gait.corner_radius_m,
        gait.turn_in_place_rad_s,
    ];
    if !positive.iter().all(|&x| finite(x) && x > 0.0) {
        return Err(SimError::InvalidGait(
            "speed, step frequency, ramp, corner radius and turn rate must be positive".into(),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> WalkPlan {
        WalkPlan {
            start_m: [0.0, 0.0],
            start_heading_rad: None,
            legs: vec![
                Leg::Stand { duration_s: 2.0 },
                Leg::Walk { to_m: [10.0, 0.0] },
                Leg::Walk { to_m: [10.0, 10.0] },
                Leg::Stand { duration_s: 1.0 },
                Leg::Walk { to_m: [0.0, 10.0] },
                Leg::Walk { to_m: [0.0, 0.0] },
                Leg::Stand { duration_s: 2.0 },
            ],
        }
    }

    #[test]
    fn velocity_integrates_to_position_and_heading_is_continuous() {
        let walk = Walk::new(&square(), &GaitParams::default()).unwrap();
        let dt = 0.002;
        let n = (walk.duration_s() / dt) as usize;
        let mut p = walk.state_at(0.0).pos_n_m;
        let mut v = walk.state_at(0.0).vel_n_m_s;
        let mut prev_heading = walk.state_at(0.0).heading_rad;
        for k in 0..n {
            let a0 = walk.state_at(k as f64 * dt);
            let a1 = walk.state_at((k + 1) as f64 * dt);
            for i in 0..3 {
                let vn = v[i] + 0.5 * (a0.acc_n_m_s2[i] + a1.acc_n_m_s2[i]) * dt;
                p[i] += 0.5 * (v[i] + vn) * dt;
                v[i] = vn;
            }
            assert!(
                (a1.heading_rad - prev_heading).abs() < 0.05,
                "heading jump at {k}"
            );
            prev_heading = a1.heading_rad;
        }
        let end = walk.state_at(n as f64 * dt);
        let err = dist([p[0], p[1]], [end.pos_n_m[0], end.pos_n_m[1]]);
        assert!(err < 0.005, "double-integrated acceleration drifts {err} m");
        // Four left turns.
        let turned = end.heading_rad - walk.state_at(0.0).heading_rad;
        assert!((turned - 1.5 * PI).abs() < 1e-6, "turned {turned}");
        assert!(dist([end.pos_n_m[0], end.pos_n_m[1]], [0.0, 0.0]) < 1e-6);
    }

    #[test]
    fn steps_cover_the_distance() {
        let walk = Walk::new(&square(), &GaitParams::default()).unwrap();
        let total: f64 = walk.steps().iter().map(|s| s.length_m).sum();
        assert!(
            (total - walk.distance_m()).abs() < 1.0,
            "{total} vs {}",
            walk.distance_m()
        );
        let expected = walk.distance_m() / (1.2 / 1.8);
        let n = walk.steps().len() as f64;
        assert!(
            (n - expected).abs() / expected < 0.1,
            "{n} steps vs {expected}"
        );
    }

    #[test]
    fn omega_integrates_to_attitude() {
        let walk = Walk::new(&square(), &GaitParams::default()).unwrap();
        let dt = 0.005;
        let n = (walk.duration_s() / dt) as usize;
        let mut c = walk.state_at(0.0).c_nb;
        for k in 0..n {
            let w0 = walk.state_at(k as f64 * dt).omega_b_rad_s;
            let w1 = walk.state_at((k + 1) as f64 * dt).omega_b_rad_s;
            let w = [0, 1, 2].map(|i| 0.5 * (w0[i] + w1[i]) * dt);
            c = mat_mul(&c, &so3_exp(w));
        }
        let truth = walk.state_at(n as f64 * dt).c_nb;
        let r = mat_mul(&transpose(&c), &truth);
        let e = so3_log(&r);
        let err = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
        assert!(err < 0.5f64.to_radians(), "attitude error {err} rad");
    }

    fn so3_exp(w: [f64; 3]) -> [[f64; 3]; 3] {
        let th = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        let k = [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]];
        let (a, b) = if th < 1e-9 {
            (1.0, 0.5)
        } else {
            (th.sin() / th, (1.0 - th.cos()) / (th * th))
        };
        let k2 = mat_mul(&k, &k);
        let mut m = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = if i == j { 1.0 } else { 0.0 } + a * k[i][j] + b * k2[i][j];
            }
        }
        m
    }
}
