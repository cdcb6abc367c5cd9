//! [`NavMap`]: what the navigator derives from its map alone (the pyramid, the heading
//! hold's axes, the field-direction map), built once and shared by the walks on it.

use std::sync::Arc;

use mag_map::{LocalAxes, MagMap, MapPyramid};

use super::IntegrationConfig;

#[cfg(doc)]
use super::Navigator;

/// What a navigator derives from its map alone, under the integration settings that
/// shape it (the pyramid's levels, the heading hold's axes): built once per map with
/// [`NavMap::new`] and shared by every walk on it ([`Navigator::on`], [`crate::run_on`]).
#[derive(Debug, Clone)]
pub struct NavMap {
    pub(super) levels: Arc<[MagMap]>,
    pub(super) held_axes_rad: Vec<f64>,
    pub(super) local_axes: Option<Arc<LocalAxes>>,
    /// The map of the world-frame horizontal field `[b_E, b_N]`
    /// ([`IntegrationConfig::field_heading`]), when given.
    pub(super) direction: Option<Arc<MagMap>>,
    /// How well the map's survey walks repeat each other
    /// ([`NavMap::with_survey_repeatability`]).
    pub(super) survey_repeatability: Option<f64>,
    built_for: NavMapKey,
}

/// The settings a [`NavMap`] depends on.
#[derive(Debug, Clone, Copy, PartialEq)]
struct NavMapKey {
    pyramid_levels: usize,
    axis_hold_sigma_deg: f64,
    axis_deg: Option<f64>,
    axis_hold_min_strength: f64,
    axis_local_radius_m: f64,
}

impl NavMapKey {
    fn of(ic: &IntegrationConfig) -> Self {
        Self {
            pyramid_levels: ic.pyramid_levels.max(1),
            axis_hold_sigma_deg: ic.axis_hold_sigma_deg,
            axis_deg: ic.axis_deg,
            axis_hold_min_strength: ic.axis_hold_min_strength,
            axis_local_radius_m: ic.axis_local_radius_m,
        }
    }

    /// Whether the heading hold uses the map's local axes.
    fn local(&self) -> bool {
        self.axis_hold_sigma_deg > 0.0 && self.axis_local_radius_m > 0.0 && self.axis_deg.is_none()
    }
}

impl NavMap {
    /// The pyramid of [`IntegrationConfig::pyramid_levels`] levels on `map`, the axes
    /// of the heading hold ([`IntegrationConfig::held_axes_rad`]) and, when it uses
    /// them, the local axes of [`IntegrationConfig::axis_local_radius_m`].
    pub fn new(map: &MagMap, ic: &IntegrationConfig) -> Self {
        let built_for = NavMapKey::of(ic);
        NavMap {
            levels: MapPyramid::build(map, built_for.pyramid_levels)
                .levels
                .into(),
            held_axes_rad: ic.held_axes_rad(map),
            local_axes: built_for
                .local()
                .then(|| Arc::new(map.local_axes(ic.axis_local_radius_m))),
            direction: None,
            survey_repeatability: None,
            built_for,
        }
    }

    /// This with the survey's repeatability: the pooled correlation of `|m|` between
    /// samples of different survey walks near each other
    /// ([`mag_map::Repeatability::r`], as [`mag_map::build_map`] reports it and a map
    /// file keeps it), read by [`IntegrationConfig::poor_fit_min_repeatability`].
    pub fn with_survey_repeatability(mut self, r: Option<f64>) -> Self {
        self.survey_repeatability = r;
        self
    }

    /// The survey's repeatability ([`NavMap::with_survey_repeatability`]); `None` when
    /// not given.
    pub fn survey_repeatability(&self) -> Option<f64> {
        self.survey_repeatability
    }

    /// This with the map of the world-frame horizontal field `[b_E, b_N]`
    /// (`crate::field_heading::build_direction_map`) for the heading observations of
    /// [`IntegrationConfig::field_heading`].
    pub fn with_direction(mut self, direction: MagMap) -> Self {
        self.direction = Some(Arc::new(direction));
        self
    }

    /// The pyramid, full resolution first.
    pub fn levels(&self) -> &[MagMap] {
        &self.levels
    }

    /// The map it was built on (the pyramid's full-resolution level).
    pub fn map(&self) -> &MagMap {
        &self.levels[0]
    }

    /// Whether this was built under the same map-shaping settings as `ic` has.
    pub fn fits(&self, ic: &IntegrationConfig) -> bool {
        self.built_for == NavMapKey::of(ic)
    }
}
