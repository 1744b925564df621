//! Simulation parameters, loadable from TOML (`prism-topomap sim --config`).

use crate::sensors::SensorConfig;
use prism_topomap::odometry_noise::NoiseLevel;
use serde::{Deserialize, Serialize};

/// Everything that shapes a simulated run besides the world and the tour.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default)]
pub struct SimConfig {
    /// The sensors.
    pub sensors: SensorConfig,
    /// Odometry noise level (Sec. V-C): `zero`, `medium` or `large`.
    pub noise: NoiseLevel,
    /// Seed of the odometry noise and of the range noise.
    pub seed: u64,
    /// Clutter boxes per room at most, for worlds loaded without clutter (0: none).
    pub max_clutter_per_room: usize,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            sensors: SensorConfig::default(),
            noise: NoiseLevel::Large,
            seed: 0,
            max_clutter_per_room: 2,
        }
    }
}

impl SimConfig {
    /// Parses TOML; missing fields take their defaults.
    pub fn from_toml(text: &str) -> Result<Self, toml::de::Error> {
        toml::from_str(text)
    }

    /// The configuration as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|_| String::new())
    }
}
