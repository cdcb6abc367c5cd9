//! Heading hold on the building's dominant axis ([`crate::IntegrationConfig::axis_hold_sigma_deg`],
//! beyond the paper): heuristic drift elimination (Borenstein et al. 2009) with the axis
//! taken from the survey map's covered area ([`mag_map::MagMap::coverage_axes`]: one per
//! wing of the building). When the last few steps were straight and their mean heading
//! lies within the capture angle of `axis + k·90°` of the nearest axis, the walker is
//! taken to follow a corridor along that direction and the heading is pulled towards it.

use std::collections::VecDeque;
use std::f64::consts::{FRAC_PI_2, PI};

use crate::IntegrationConfig;

/// `a` wrapped into [-π, π).
fn wrap_pi(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// The step headings of the closed loop and the axes they are held to.
#[derive(Debug, Clone)]
pub(crate) struct AxisHold {
    /// The building's axes, rad (any of each one's four directions); not empty.
    axes_rad: Vec<f64>,
    /// Headings at the last steps, rad, oldest first.
    recent_rad: VecDeque<f64>,
}

impl AxisHold {
    /// `None` when `axes_rad` is empty.
    pub(crate) fn new(axes_rad: Vec<f64>) -> Option<Self> {
        (!axes_rad.is_empty()).then(|| AxisHold {
            axes_rad,
            recent_rad: VecDeque::new(),
        })
    }

    /// A hold whose axes are chosen at each step from the building's `axes_rad` (which
    /// may be empty; [`AxisHold::on_step_with`]): the local axes of
    /// [`crate::IntegrationConfig::axis_local_radius_m`].
    pub(crate) fn local(axes_rad: Vec<f64>) -> Self {
        AxisHold {
            axes_rad,
            recent_rad: VecDeque::new(),
        }
    }

    /// Forgets the recent steps (a pose reset).
    pub(crate) fn clear(&mut self) {
        self.recent_rad.clear();
    }

    /// Takes the heading at a step, rad; returns the heading to hold, rad, when the last
    /// [`IntegrationConfig::axis_hold_steps`] steps (this one included) all lie within
    /// [`IntegrationConfig::axis_hold_straight_deg`] of their mean and that mean within
    /// [`IntegrationConfig::axis_hold_capture_deg`] of the nearest axis direction: this
    /// heading turned by the mean's offset from that direction.
    pub(crate) fn on_step(&mut self, heading_rad: f64, ic: &IntegrationConfig) -> Option<f64> {
        let mean = self.straight_mean(heading_rad, ic)?;
        hold_target(heading_rad, mean, &self.axes_rad, ic)
    }

    /// [`AxisHold::on_step`] with the axes `axes` returns from the hold's own (e.g. those
    /// that fit where the walker is); `axes` is only asked when the last steps were
    /// straight.
    pub(crate) fn on_step_with(
        &mut self,
        heading_rad: f64,
        ic: &IntegrationConfig,
        axes: impl FnOnce(&[f64]) -> Vec<f64>,
    ) -> Option<f64> {
        let mean = self.straight_mean(heading_rad, ic)?;
        hold_target(heading_rad, mean, &axes(&self.axes_rad), ic)
    }

    /// Takes the heading at a step; the mean heading of the last
    /// [`IntegrationConfig::axis_hold_steps`] steps when they all lie within
    /// [`IntegrationConfig::axis_hold_straight_deg`] of it.
    fn straight_mean(&mut self, heading_rad: f64, ic: &IntegrationConfig) -> Option<f64> {
        let n = ic.axis_hold_steps.max(1);
        self.recent_rad.push_back(heading_rad);
        while self.recent_rad.len() > n {
            self.recent_rad.pop_front();
        }
        if self.recent_rad.len() < n {
            return None;
        }
        let first = self.recent_rad[0];
        let mean = first
            + self
                .recent_rad
                .iter()
                .map(|&h| wrap_pi(h - first))
                .sum::<f64>()
                / n as f64;
        let straight = ic.axis_hold_straight_deg.to_radians();
        (!self
            .recent_rad
            .iter()
            .any(|&h| wrap_pi(h - mean).abs() > straight))
        .then_some(mean)
    }
}

/// The offset of direction `dir_rad` from the nearest of `axis_rad + k·90°`, rad, in
/// [-45°, 45°).
pub(crate) fn axis_offset_rad(dir_rad: f64, axis_rad: f64) -> f64 {
    (dir_rad - axis_rad + FRAC_PI_2 / 2.0).rem_euclid(FRAC_PI_2) - FRAC_PI_2 / 2.0
}

/// The heading to hold after a straight run of mean heading `mean_rad` ending at
/// `heading_rad`: turned by the mean's offset from the nearest direction of `axes_rad`,
/// when that is within [`IntegrationConfig::axis_hold_capture_deg`].
fn hold_target(
    heading_rad: f64,
    mean_rad: f64,
    axes_rad: &[f64],
    ic: &IntegrationConfig,
) -> Option<f64> {
    let off = axes_rad
        .iter()
        .map(|&a| axis_offset_rad(mean_rad, a))
        .min_by(|a, b| a.abs().total_cmp(&b.abs()))?;
    (off.abs() < ic.axis_hold_capture_deg.to_radians()).then_some(heading_rad - off)
}

/// Spacing of the samples of [`corridor_along`], metres.
const CORRIDOR_STEP_M: f64 = 0.25;

/// How far the covered area reaches from a point along a unit direction, in samples of
/// [`CORRIDOR_STEP_M`]: the first sample after the last covered one before a run of more
/// than `gap_steps` uncovered samples (with `gap_steps` 0: the first uncovered sample);
/// `None` when the covered samples reach `limit_steps`.
fn reach_steps(
    covered: &impl Fn(f64, f64) -> bool,
    from: [f64; 2],
    unit: [f64; 2],
    limit_steps: usize,
    gap_steps: usize,
) -> Option<usize> {
    let mut last = 0usize;
    let mut k = 1usize;
    loop {
        let d = CORRIDOR_STEP_M * k as f64;
        if covered(from[0] + d * unit[0], from[1] + d * unit[1]) {
            last = k;
            if last >= limit_steps {
                return None;
            }
        } else if k - last > gap_steps {
            return Some(last + 1);
        }
        k += 1;
    }
}

/// Whether the covered area (`covered(x_m, y_m)`) at the covered point `q` is a corridor
/// running along `dir_rad` (heading, CCW from east): the covered band across `dir_rad`
/// through `q`, sampled every 0.25 m, is at most `max_width_m` wide, where uncovered runs
/// of at most `gap_m` inside it (unsurveyed spots of the survey map) do not end it; and
/// when `min_along_m` > 0, the covered line along `dir_rad` through `q` (with the same
/// gaps) is at least `min_along_m` long ([`crate::IntegrationConfig::axis_hold_gap_m`],
/// [`crate::IntegrationConfig::axis_hold_min_along_m`]). With `gap_m` and `min_along_m`
/// 0, the band test alone, ended by the first uncovered sample.
pub(crate) fn corridor_along(
    covered: impl Fn(f64, f64) -> bool,
    q: [f64; 2],
    dir_rad: f64,
    max_width_m: f64,
    gap_m: f64,
    min_along_m: f64,
) -> bool {
    let (s, c) = dir_rad.sin_cos();
    let gap_steps = (gap_m.max(0.0) / CORRIDOR_STEP_M).round() as usize;
    let steps = (max_width_m / CORRIDOR_STEP_M).ceil() as usize;
    let across = |side: f64| reach_steps(&covered, q, [-side * s, side * c], steps, gap_steps);
    let narrow = match (across(1.0), across(-1.0)) {
        (Some(a), Some(b)) => ((a + b - 1) as f64) * CORRIDOR_STEP_M <= max_width_m,
        _ => false,
    };
    if !narrow || !(min_along_m > 0.0) {
        return narrow;
    }
    let along_steps = (min_along_m / CORRIDOR_STEP_M).ceil() as usize;
    // Covered samples ahead and behind (the reach minus its first uncovered sample).
    let along = |side: f64| {
        reach_steps(&covered, q, [side * c, side * s], along_steps, gap_steps)
            .map_or(along_steps, |k| k - 1)
    };
    along(1.0) + along(-1.0) + 1 >= along_steps
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steps(hold: &mut AxisHold, headings_deg: &[f64]) -> Option<f64> {
        let ic = IntegrationConfig::default();
        let mut last = None;
        for h in headings_deg {
            last = hold.on_step(h.to_radians(), &ic);
        }
        last.map(f64::to_degrees)
    }

    #[test]
    fn straight_steps_near_an_axis_direction_are_held_to_it() {
        // Axis 20°: the directions are 20, 110, 200 and 290°.
        let mut hold = AxisHold::new(vec![20f64.to_radians()]).unwrap();
        let target = steps(&mut hold, &[118.0, 119.0, 120.0, 121.0, 122.0]).unwrap();
        assert!((target - 112.0).abs() < 1e-9, "{target}");
        // Across the ±180° seam: 196-204° ≡ -164..-156°, mean 200°, on the axis.
        let target = steps(&mut hold, &[196.0, -162.0, 200.0, -158.0, 204.0]).unwrap();
        assert!(
            (wrap_pi((target - 204.0).to_radians())).abs() < 1e-9,
            "{target}"
        );
    }

    #[test]
    fn the_nearest_of_two_axes_is_held() {
        let mut hold = AxisHold::new(vec![0.0, 30f64.to_radians()]).unwrap();
        let to_30 = steps(&mut hold, &[24.0; 5]).unwrap();
        assert!((to_30 - 30.0).abs() < 1e-9, "{to_30}");
        let to_0 = steps(&mut hold, &[12.0; 5]).unwrap();
        assert!(to_0.abs() < 1e-9, "{to_0}");
        assert!(AxisHold::new(Vec::new()).is_none());
    }

    /// A 10 m wide hall along x (|y| ≤ 5) with an unsurveyed spot of 0.4 m at (0, 1).
    fn hall_with_spot(x: f64, y: f64) -> bool {
        y.abs() <= 5.0 && (x.hypot(y - 1.0) > 0.2)
    }

    #[test]
    fn a_spot_missing_from_a_hall_does_not_make_it_a_corridor_with_a_gap() {
        // Without the gap the band across the hall ends at the spot: 1 m up, 5 m down,
        // within the 6 m of a corridor.
        assert!(corridor_along(
            hall_with_spot,
            [0.0, 0.0],
            0.0,
            6.0,
            0.0,
            0.0
        ));
        // Bridged, the hall is 10 m wide.
        assert!(!corridor_along(
            hall_with_spot,
            [0.0, 0.0],
            0.0,
            6.0,
            1.0,
            0.0
        ));
        // Away from the spot the hall was never a corridor.
        assert!(!corridor_along(
            hall_with_spot,
            [3.0, 0.0],
            0.0,
            6.0,
            0.0,
            0.0
        ));
        // A 3 m corridor with the same spot stays one with the gap.
        let corridor = |x: f64, y: f64| y.abs() <= 1.5 && x.hypot(y - 1.0) > 0.2;
        assert!(corridor_along(corridor, [0.0, 0.0], 0.0, 6.0, 1.0, 0.0));
        // A gap as wide as the wall between two 2 m corridors joins them: 4.5 m, still
        // within 6 m; with 8 m, 2 m too.
        let two = |_: f64, y: f64| (0.0..=2.0).contains(&y) || (2.5..=4.5).contains(&y);
        assert!(corridor_along(two, [0.0, 1.0], 0.0, 6.0, 1.0, 0.0));
        assert!(!corridor_along(two, [0.0, 1.0], 0.0, 3.0, 1.0, 0.0));
        assert!(corridor_along(two, [0.0, 1.0], 0.0, 3.0, 0.0, 0.0));
    }

    #[test]
    fn a_corridor_must_run_along_the_held_direction_with_a_length() {
        // A 3 m corridor running north (|x| < 1.5; its edge x = 1.5 not sampled, as a
        // map's edge node is not).
        let north = |x: f64, _: f64| x.abs() < 1.5;
        let (east, up) = (0.0, FRAC_PI_2);
        // Walking north in it: a corridor, with or without the length test.
        assert!(corridor_along(north, [1.0, 0.0], up, 6.0, 0.0, 0.0));
        assert!(corridor_along(north, [1.0, 0.0], up, 6.0, 0.0, 6.0));
        // At its edge heading east, across it: the band along the edge is one sample,
        // a "corridor" unless it must run 6 m east.
        assert!(corridor_along(north, [1.5, 0.0], east, 6.0, 0.0, 0.0));
        assert!(!corridor_along(north, [1.5, 0.0], east, 6.0, 0.0, 6.0));
        // 3 m across is enough for a length of 2.5 m (12 samples behind the edge).
        assert!(corridor_along(north, [1.5, 0.0], east, 6.0, 0.0, 2.5));
    }

    #[test]
    fn turns_few_steps_and_headings_outside_the_capture_are_not_held() {
        let mut hold = AxisHold::new(vec![0.0]).unwrap();
        assert_eq!(steps(&mut hold, &[3.0, 3.0, 3.0, 3.0]), None, "four steps");
        let mut hold = AxisHold::new(vec![0.0]).unwrap();
        assert_eq!(
            steps(&mut hold, &[0.0, 4.0, 8.0, 12.0, 16.0]),
            None,
            "a turn"
        );
        let mut hold = AxisHold::new(vec![0.0]).unwrap();
        assert_eq!(
            steps(&mut hold, &[40.0; 5]),
            None,
            "40° off every direction"
        );
        let mut hold = AxisHold::new(vec![0.0]).unwrap();
        assert!(
            steps(&mut hold, &[24.0; 5]).is_some(),
            "24° is inside the capture"
        );
        hold.clear();
        assert_eq!(steps(&mut hold, &[24.0]), None, "cleared");
    }
}
