//! Particle filter on single-point magnetic likelihood (the literature's standard: Solin
//! et al. 2016, Xie et al. 2016), driven by the same INS/PDR as the Gauss-Newton solution.
//!
//! State per particle: position `p = [x, y]` (map frame, m), a heading offset `δψ` (rad)
//! and a step-length (distance) scale `s` relative to the PDR.
//!
//! - **Motion**: between two updates the PDR moved by `Δp` (n-frame, horizontal). Each
//!   particle moves by `s · R(δψ) · Δp` plus white noise of standard deviation
//!   `pos_noise_frac · |Δp|` per axis; `δψ` and `s` take random-walk steps of
//!   `heading_rw_rad_per_sqrt_m · √|Δp|` and `scale_rw_per_sqrt_m · √|Δp|`.
//! - **Update**: every `update_every_m` of PDR travel (default 0.1 m, the spacing of the
//!   GN matcher's sequence, so both see the same measurements), the feature `[m_h, m_v]`
//!   of the latest magnetometer sample is compared with [`MagMap::sample`] at every
//!   particle: `w ← w · exp(−½ |m − M(p)|² / σ²)` with `σ = sigma_ut` (default 2 µT: the
//!   sensor noise, map error and the attitude error inside the feature, inflated because
//!   updates 0.1 m apart are not independent). A particle on an uncovered or off-map cell
//!   gets the floor `exp(−½ uncovered_chi2)` instead of zero, so that a filter that has
//!   wandered off the map does not die.
//! - **Resampling**: systematic, when the effective sample size `1 / Σ w²` falls below
//!   `resample_ess_fraction · N`.
//! - **Estimate**: the weighted mean position (and heading offset, scale), carried
//!   forward by the PDR between updates.
//!
//! The random numbers come from a seeded `ChaCha8Rng`: a run is reproducible.

use mag_map::MagMap;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::BaselineError;

/// Settings of [`ParticleFilter`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PfConfig {
    /// Number of particles. Default 1000.
    pub particles: usize,
    /// Seed of the random number generator. Default 7.
    pub seed: u64,
    /// Measurement update every this much PDR travel, metres. Default 0.1.
    pub update_every_m: f64,
    /// Standard deviation of each feature channel in the likelihood, µT. Default 2.0.
    pub sigma_ut: f64,
    /// χ² given to a particle on an uncovered or off-map cell (its weight factor is
    /// `exp(−½ uncovered_chi2)`). Default 12.
    pub uncovered_chi2: f64,
    /// Resample when the effective sample size drops below this fraction of the
    /// particle count. Default 0.5.
    pub resample_ess_fraction: f64,
    /// Position noise per axis, as a fraction of the distance moved. Default 0.1.
    pub pos_noise_frac: f64,
    /// Heading-offset random walk, rad per √m travelled. Default 0.01 (0.57°/√m).
    pub heading_rw_rad_per_sqrt_m: f64,
    /// Scale random walk per √m travelled. Default 0.005.
    pub scale_rw_per_sqrt_m: f64,
    /// Initial position spread (standard deviation per axis), metres. Default 0.3.
    pub init_pos_sigma_m: f64,
    /// Initial heading-offset spread, rad. Default 0.035 (2°).
    pub init_heading_sigma_rad: f64,
    /// Initial scale spread about 1. Default 0.03.
    pub init_scale_sigma: f64,
}

impl Default for PfConfig {
    fn default() -> Self {
        Self {
            particles: 1000,
            seed: 7,
            update_every_m: 0.1,
            sigma_ut: 2.0,
            uncovered_chi2: 12.0,
            resample_ess_fraction: 0.5,
            pos_noise_frac: 0.1,
            heading_rw_rad_per_sqrt_m: 0.01,
            scale_rw_per_sqrt_m: 0.005,
            init_pos_sigma_m: 0.3,
            init_heading_sigma_rad: 0.035,
            init_scale_sigma: 0.03,
        }
    }
}

impl PfConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), BaselineError> {
        crate::check_settings(
            "pf",
            &[
                ("update_every_m", self.update_every_m),
                ("sigma_ut", self.sigma_ut),
            ],
            &[
                ("uncovered_chi2", self.uncovered_chi2),
                ("pos_noise_frac", self.pos_noise_frac),
                ("heading_rw_rad_per_sqrt_m", self.heading_rw_rad_per_sqrt_m),
                ("scale_rw_per_sqrt_m", self.scale_rw_per_sqrt_m),
                ("init_pos_sigma_m", self.init_pos_sigma_m),
                ("init_heading_sigma_rad", self.init_heading_sigma_rad),
                ("init_scale_sigma", self.init_scale_sigma),
            ],
        )?;
        if self.particles == 0 {
            return Err(BaselineError::InvalidConfig(
                "pf.particles must be at least 1".into(),
            ));
        }
        if !(self.resample_ess_fraction >= 0.0 && self.resample_ess_fraction <= 1.0) {
            return Err(BaselineError::InvalidConfig(format!(
                "pf.resample_ess_fraction must be in [0, 1], got {}",
                self.resample_ess_fraction
            )));
        }
        Ok(())
    }
}

/// One particle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Particle {
    /// Map-frame position, metres.
    pub pos_m: [f64; 2],
    /// Heading offset added to the PDR's heading, rad.
    pub heading_offset_rad: f64,
    /// Distance scale applied to the PDR's displacement.
    pub scale: f64,
}

/// Weighted mean of the particles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PfEstimate {
    /// Position, metres.
    pub pos_m: [f64; 2],
    /// Heading offset, rad.
    pub heading_offset_rad: f64,
    /// Distance scale.
    pub scale: f64,
}

/// The particle filter (see the module docs). Allocates only in [`ParticleFilter::new`].
#[derive(Debug, Clone)]
pub struct ParticleFilter {
    cfg: PfConfig,
    particles: Vec<Particle>,
    weights: Vec<f64>,
    scratch: Vec<Particle>,
    rng: ChaCha8Rng,
    estimate: PfEstimate,
    resamples: usize,
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample::<f64, _>(StandardNormal)
}

impl ParticleFilter {
    /// Particles spread about `pos_m` (heading offset 0, scale 1) by the configured
    /// initial sigmas.
    pub fn new(cfg: PfConfig, pos_m: [f64; 2]) -> Result<Self, BaselineError> {
        cfg.validate()?;
        if !pos_m.iter().all(|v| v.is_finite()) {
            return Err(BaselineError::InvalidInput("start not finite".into()));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let n = cfg.particles;
        let mut particles = Vec::with_capacity(n);
        for _ in 0..n {
            particles.push(Particle {
                pos_m: [
                    pos_m[0] + cfg.init_pos_sigma_m * normal(&mut rng),
                    pos_m[1] + cfg.init_pos_sigma_m * normal(&mut rng),
                ],
                heading_offset_rad: cfg.init_heading_sigma_rad * normal(&mut rng),
                scale: 1.0 + cfg.init_scale_sigma * normal(&mut rng),
            });
        }
        let mut pf = Self {
            cfg,
            weights: vec![1.0 / n as f64; n],
            scratch: particles.clone(),
            particles,
            rng,
            estimate: PfEstimate {
                pos_m,
                heading_offset_rad: 0.0,
                scale: 1.0,
            },
            resamples: 0,
        };
        pf.update_estimate();
        Ok(pf)
    }

    /// The configuration.
    pub fn config(&self) -> &PfConfig {
        &self.cfg
    }

    /// The particles.
    pub fn particles(&self) -> &[Particle] {
        &self.particles
    }

    /// Normalised weights, in particle order.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Weighted mean after the latest step.
    pub fn estimate(&self) -> PfEstimate {
        self.estimate
    }

    /// How many times the filter resampled.
    pub fn resamples(&self) -> usize {
        self.resamples
    }

    /// Effective sample size `1 / Σ w²`.
    pub fn effective_sample_size(&self) -> f64 {
        let s: f64 = self.weights.iter().map(|w| w * w).sum();
        if s > 0.0 {
            1.0 / s
        } else {
            0.0
        }
    }

    /// Where the estimate is after the PDR moved by `delta_n_m` since the latest step
    /// (the mean particle carried by the mean heading offset and scale).
    pub fn carry(&self, delta_n_m: [f64; 2]) -> [f64; 2] {
        let e = &self.estimate;
        let (s, c) = e.heading_offset_rad.sin_cos();
        [
            e.pos_m[0] + e.scale * (c * delta_n_m[0] - s * delta_n_m[1]),
            e.pos_m[1] + e.scale * (s * delta_n_m[0] + c * delta_n_m[1]),
        ]
    }

    /// Motion step: the PDR moved by `delta_n_m` (horizontal, n-frame).
    pub fn predict(&mut self, delta_n_m: [f64; 2]) {
        let d = delta_n_m[0].hypot(delta_n_m[1]);
        if !d.is_finite() {
            return;
        }
        let sd_pos = self.cfg.pos_noise_frac * d;
        let sd_psi = self.cfg.heading_rw_rad_per_sqrt_m * d.sqrt();
        let sd_scale = self.cfg.scale_rw_per_sqrt_m * d.sqrt();
        for p in &mut self.particles {
            let (s, c) = p.heading_offset_rad.sin_cos();
            p.pos_m[0] +=
                p.scale * (c * delta_n_m[0] - s * delta_n_m[1]) + sd_pos * normal(&mut self.rng);
            p.pos_m[1] +=
                p.scale * (s * delta_n_m[0] + c * delta_n_m[1]) + sd_pos * normal(&mut self.rng);
            p.heading_offset_rad += sd_psi * normal(&mut self.rng);
            p.scale += sd_scale * normal(&mut self.rng);
        }
    }

    /// Measurement step with the feature `[m_h, m_v]` (µT) at the current position;
    /// resamples if the effective sample size is low. Returns `false` (and changes
    /// nothing) for a non-finite feature.
    pub fn update(&mut self, map: &MagMap, feature_ut: [f64; 2]) -> bool {
        if !feature_ut.iter().all(|v| v.is_finite()) {
            return false;
        }
        let inv_var = 1.0 / (self.cfg.sigma_ut * self.cfg.sigma_ut);
        // In log space relative to the largest term, so that nothing underflows: first
        // `weights` holds ln w − ½ χ², then w · exp(−½ χ²) / max.
        let mut log_max = f64::NEG_INFINITY;
        for (p, w) in self.particles.iter().zip(self.weights.iter_mut()) {
            let chi2 = match map.sample(p.pos_m[0], p.pos_m[1]) {
                Some(s) => {
                    let r0 = feature_ut[0] - f64::from(s.value[0]);
                    let r1 = feature_ut[1] - f64::from(s.value[1]);
                    (r0 * r0 + r1 * r1) * inv_var
                }
                None => self.cfg.uncovered_chi2,
            };
            *w = w.ln() - 0.5 * chi2;
            log_max = log_max.max(*w);
        }
        let mut sum = 0.0;
        for w in &mut self.weights {
            *w = (*w - log_max).exp();
            sum += *w;
        }
        if sum > 0.0 && sum.is_finite() {
            for w in &mut self.weights {
                *w /= sum;
            }
        } else {
            let n = self.weights.len() as f64;
            self.weights.iter_mut().for_each(|w| *w = 1.0 / n);
        }
        self.update_estimate();
        if self.effective_sample_size() < self.cfg.resample_ess_fraction * self.weights.len() as f64
        {
            self.resample();
        }
        true
    }

    /// Systematic resampling: one uniform offset, `N` equally spaced pointers into the
    /// cumulative weights.
    pub fn resample(&mut self) {
        let n = self.particles.len();
        let step = 1.0 / n as f64;
        let mut u = self.rng.random::<f64>() * step;
        let mut cum = self.weights[0];
        let mut i = 0;
        for k in 0..n {
            while u > cum && i + 1 < n {
                i += 1;
                cum += self.weights[i];
            }
            self.scratch[k] = self.particles[i];
            u += step;
        }
        std::mem::swap(&mut self.particles, &mut self.scratch);
        self.weights.iter_mut().for_each(|w| *w = step);
        self.resamples += 1;
    }

    fn update_estimate(&mut self) {
        let (mut x, mut y, mut sn, mut cs, mut sc) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (p, &w) in self.particles.iter().zip(&self.weights) {
            x += w * p.pos_m[0];
            y += w * p.pos_m[1];
            let (s, c) = p.heading_offset_rad.sin_cos();
            sn += w * s;
            cs += w * c;
            sc += w * p.scale;
        }
        self.estimate = PfEstimate {
            pos_m: [x, y],
            heading_offset_rad: sn.atan2(cs),
            scale: sc,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp_map() -> MagMap {
        // m_h rises 2 µT/m east, m_v 2 µT/m north: one point fixes the position.
        MagMap::from_fn(0.0, 0.0, 0.1, 101, 101, |x, y| {
            [(20.0 + 2.0 * x) as f32, (-40.0 + 2.0 * y) as f32]
        })
        .unwrap()
    }

    #[test]
    fn weights_pull_the_estimate_to_the_measured_field() {
        let map = ramp_map();
        let cfg = PfConfig {
            particles: 400,
            init_pos_sigma_m: 1.0,
            ..PfConfig::default()
        };
        let mut pf = ParticleFilter::new(cfg, [5.0, 5.0]).unwrap();
        // The field of (5.6, 4.7): the filter must move toward it.
        let truth = [5.6, 4.7];
        for _ in 0..5 {
            pf.predict([0.0, 0.0]);
            assert!(pf.update(&map, [20.0 + 2.0 * truth[0], -40.0 + 2.0 * truth[1]]));
        }
        let e = pf.estimate().pos_m;
        assert!(
            (e[0] - truth[0]).hypot(e[1] - truth[1]) < 0.25,
            "estimate {e:?}"
        );
        assert!(pf.resamples() > 0);
        let sum: f64 = pf.weights().iter().sum();
        assert!((sum - 1.0).abs() < 1e-9);
    }

    #[test]
    fn motion_follows_the_pdr_rotated_by_the_offset() {
        let cfg = PfConfig {
            particles: 10,
            pos_noise_frac: 0.0,
            heading_rw_rad_per_sqrt_m: 0.0,
            scale_rw_per_sqrt_m: 0.0,
            init_pos_sigma_m: 0.0,
            init_heading_sigma_rad: 0.0,
            init_scale_sigma: 0.0,
            ..PfConfig::default()
        };
        let mut pf = ParticleFilter::new(cfg, [1.0, 2.0]).unwrap();
        for p in &mut pf.particles {
            p.heading_offset_rad = std::f64::consts::FRAC_PI_2;
            p.scale = 2.0;
        }
        pf.predict([1.0, 0.0]);
        for p in pf.particles() {
            assert!((p.pos_m[0] - 1.0).abs() < 1e-12 && (p.pos_m[1] - 4.0).abs() < 1e-12);
        }
    }

    #[test]
    fn uncovered_particles_keep_a_floor_weight_and_bad_input_is_refused() {
        // Every particle off the map: all equal floor weights, nothing dies.
        let map = ramp_map();
        let mut pf = ParticleFilter::new(PfConfig::default(), [500.0, 500.0]).unwrap();
        assert!(pf.update(&map, [20.0, -40.0]));
        let w0 = pf.weights()[0];
        assert!(pf
            .weights()
            .iter()
            .all(|w| (w - w0).abs() < 1e-15 && *w > 0.0));
        assert!(!pf.update(&map, [f64::NAN, 0.0]));
        assert!(ParticleFilter::new(PfConfig::default(), [f64::NAN, 0.0]).is_err());
        let bad = PfConfig {
            particles: 0,
            ..PfConfig::default()
        };
        assert!(ParticleFilter::new(bad, [0.0, 0.0]).is_err());
    }

    #[test]
    fn systematic_resampling_keeps_heavy_particles() {
        let mut pf = ParticleFilter::new(
            PfConfig {
                particles: 4,
                ..PfConfig::default()
            },
            [0.0, 0.0],
        )
        .unwrap();
        pf.weights = vec![0.0, 0.7, 0.3, 0.0];
        let keep = [pf.particles[1], pf.particles[2]];
        pf.resample();
        let n1 = pf.particles.iter().filter(|p| **p == keep[0]).count();
        let n2 = pf.particles.iter().filter(|p| **p == keep[1]).count();
        assert_eq!(n1 + n2, 4);
        assert!((2..=3).contains(&n1), "{n1}");
    }
}
