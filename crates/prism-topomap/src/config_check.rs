//! Checks of a configuration file: every value within its allowed range, and every key known
//! (an unknown one named with the closest known key), so that a typo or an impossible value
//! is refused at load with the key, the value and what is allowed, rather than silently
//! ignored or failing deep inside the mapper.

use crate::config::Config;
use thiserror::Error;

/// Why a configuration was refused.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// Not valid TOML, or a value of the wrong type.
    #[error("{0}")]
    Syntax(String),
    /// A key that no section has.
    #[error("unknown key `{key}`{}", suggestion_text(.suggestion))]
    UnknownKey {
        /// The key, with its section (`topomap.loop_strict_agrement`).
        key: String,
        /// The closest known key, if any is close.
        suggestion: Option<String>,
    },
    /// A value outside its range.
    #[error("`{key}` = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// The key, with its section.
        key: String,
        /// The value given.
        value: String,
        /// The allowed range, in words.
        allowed: &'static str,
    },
}

fn suggestion_text(suggestion: &Option<String>) -> String {
    suggestion
        .as_ref()
        .map(|s| format!(" (did you mean `{s}`?)"))
        .unwrap_or_default()
}

/// Keys accepted besides those of [`Config::default`]'s TOML (aliases).
const ALIASES: [&str; 1] = ["topomap.localization_frequency"];

/// Every key of `text` that the configuration does not know, checked against the keys of
/// the default configuration.
pub fn check_keys(text: &str) -> Result<(), ConfigError> {
    let given: toml::Table =
        toml::from_str(text).map_err(|e| ConfigError::Syntax(e.to_string()))?;
    let known: toml::Table = toml::from_str(&Config::default().to_toml())
        .map_err(|e| ConfigError::Syntax(e.to_string()))?;
    let mut known_keys = Vec::new();
    collect_keys(&known, "", &mut known_keys);
    known_keys.extend(ALIASES.iter().map(|a| a.to_string()));
    let mut given_keys = Vec::new();
    collect_keys(&given, "", &mut given_keys);
    for key in given_keys {
        let is_section = |k: &String| k.starts_with(&format!("{key}."));
        if known_keys.contains(&key) || known_keys.iter().any(is_section) {
            continue;
        }
        let suggestion = known_keys
            .iter()
            .map(|k| (edit_distance(k, &key), k))
            .filter(|(d, k)| *d <= 3.max(k.len() / 4))
            .min()
            .map(|(_, k)| k.clone());
        return Err(ConfigError::UnknownKey { key, suggestion });
    }
    Ok(())
}

fn collect_keys(table: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (key, value) in table {
        let full = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match value {
            toml::Value::Table(inner) => collect_keys(inner, &full, out),
            _ => out.push(full),
        }
    }
}

/// Levenshtein distance between two keys.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut previous: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut current = vec![i + 1];
        for (j, cb) in b.iter().enumerate() {
            let substitution = previous[j] + usize::from(ca != *cb);
            current.push(substitution.min(previous[j + 1] + 1).min(current[j] + 1));
        }
        previous = current;
    }
    previous[b.len()]
}

/// One range check: the key, its value, and whether it is allowed.
struct Range {
    key: String,
    value: f64,
    allowed: &'static str,
    holds: fn(f64) -> bool,
}

fn positive(x: f64) -> bool {
    x > 0.0
}
fn non_negative(x: f64) -> bool {
    x >= 0.0
}
fn unit(x: f64) -> bool {
    (0.0..=1.0).contains(&x)
}
fn at_least_one(x: f64) -> bool {
    x >= 1.0
}
fn descriptor_bits(x: f64) -> bool {
    (0.0..=256.0).contains(&x)
}

const POSITIVE: &str = "a finite value > 0";
const NON_NEGATIVE: &str = "a finite value ≥ 0";
const UNIT: &str = "a value in [0, 1]";
const COUNT: &str = "an integer ≥ 1";
const INTEGER: &str = "an integer ≥ 0";
const BITS: &str = "a number of bits in [0, 256]";

/// Every value of `config` within its range: finite, and positive, non-negative, a share in
/// `[0, 1]` or a count ≥ 1 as its meaning requires.
pub fn check_ranges(config: &Config) -> Result<(), ConfigError> {
    for (section, m) in [
        ("scan_matching", &config.scan_matching),
        ("scan_matching_along_edge", &config.scan_matching_along_edge),
    ] {
        if m.outlier_thresholds.is_empty() {
            return Err(ConfigError::OutOfRange {
                key: format!("{section}.outlier_thresholds"),
                value: "[]".into(),
                allowed: "at least one threshold, each > 0",
            });
        }
    }
    for check in ranges(config) {
        if !check.value.is_finite() || !(check.holds)(check.value) {
            return Err(ConfigError::OutOfRange {
                key: check.key,
                value: check.value.to_string(),
                allowed: check.allowed,
            });
        }
    }
    let p = &config.place_recognition;
    if p.top_k + p.feature_votes == 0 {
        return Err(ConfigError::OutOfRange {
            key: "place_recognition.top_k".into(),
            value: p.top_k.to_string(),
            allowed: "at least one candidate: top_k + feature_votes ≥ 1",
        });
    }
    let g = &config.grid;
    if g.floor_height >= g.ceiling_height
        || !g.floor_height.is_finite()
        || !g.ceiling_height.is_finite()
    {
        return Err(ConfigError::OutOfRange {
            key: "grid.floor_height".into(),
            value: g.floor_height.to_string(),
            allowed: "finite and below grid.ceiling_height",
        });
    }
    Ok(())
}

/// The allowed range of every checked key (`section.key`), for the configuration reference.
pub fn allowed_ranges() -> Vec<(String, &'static str)> {
    let mut allowed: Vec<(String, &'static str)> = ["scan_matching", "scan_matching_along_edge"]
        .iter()
        .map(|section| {
            let key = format!("{section}.outlier_thresholds");
            (key, "at least one threshold, each > 0")
        })
        .collect();
    for check in ranges(&Config::default()) {
        if !allowed.iter().any(|(key, _)| *key == check.key) {
            allowed.push((check.key, check.allowed));
        }
    }
    allowed.push((
        "grid.floor_height".into(),
        "finite and below grid.ceiling_height",
    ));
    allowed.push((
        "grid.ceiling_height".into(),
        "finite and above grid.floor_height",
    ));
    allowed
}

/// The range checks of `config`'s values.
fn ranges(config: &Config) -> Vec<Range> {
    let range = |key: &str, value, allowed, holds| Range {
        key: key.to_string(),
        value,
        allowed,
        holds,
    };
    let (g, p, t, c) = (
        &config.grid,
        &config.place_recognition,
        &config.topomap,
        &config.clock,
    );
    let mut checks = vec![
        range("grid.resolution", g.resolution, POSITIVE, positive),
        range("grid.radius", g.radius, POSITIVE, positive),
        range("grid.max_range", g.max_range, POSITIVE, positive),
        range(
            "place_recognition.top_k",
            p.top_k as f64,
            INTEGER,
            non_negative,
        ),
        range(
            "place_recognition.num_rings",
            p.num_rings as f64,
            COUNT,
            at_least_one,
        ),
        range(
            "place_recognition.num_sectors",
            p.num_sectors as f64,
            COUNT,
            at_least_one,
        ),
        range(
            "place_recognition.max_radius",
            p.max_radius,
            POSITIVE,
            positive,
        ),
        range(
            "place_recognition.vote_distance",
            f64::from(p.vote_distance),
            BITS,
            descriptor_bits,
        ),
        range("topomap.iou_threshold", t.iou_threshold, UNIT, unit),
        range(
            "topomap.max_edge_length",
            t.max_edge_length,
            POSITIVE,
            positive,
        ),
        range(
            "topomap.inside_margin",
            t.inside_margin,
            NON_NEGATIVE,
            non_negative,
        ),
        range(
            "topomap.localization_period",
            t.localization_period,
            NON_NEGATIVE,
            non_negative,
        ),
        range(
            "topomap.localization_max_age",
            t.localization_max_age,
            NON_NEGATIVE,
            non_negative,
        ),
        range(
            "topomap.drift_offset",
            t.drift_offset,
            NON_NEGATIVE,
            non_negative,
        ),
        range(
            "topomap.path_agreement",
            t.path_agreement,
            NON_NEGATIVE,
            non_negative,
        ),
        range(
            "topomap.path_agreement_per_metre",
            t.path_agreement_per_metre,
            NON_NEGATIVE,
            non_negative,
        ),
        range(
            "topomap.path_agreement_angle",
            t.path_agreement_angle,
            NON_NEGATIVE,
            non_negative,
        ),
        range(
            "topomap.path_agreement_angle_per_metre",
            t.path_agreement_angle_per_metre,
            NON_NEGATIVE,
            non_negative,
        ),
        range(
            "topomap.max_path_estimate_length",
            t.max_path_estimate_length,
            NON_NEGATIVE,
            non_negative,
        ),
        range(
            "topomap.loop_score_threshold",
            t.loop_score_threshold,
            UNIT,
            unit,
        ),
        range(
            "topomap.loop_strict_agreement",
            t.loop_strict_agreement,
            UNIT,
            unit,
        ),
        range(
            "topomap.loop_max_ambiguity",
            t.loop_max_ambiguity,
            UNIT,
            unit,
        ),
        range(
            "topomap.odometry_heading_std",
            t.odometry_heading_std,
            NON_NEGATIVE,
            non_negative,
        ),
        range(
            "topomap.odometry_speed_std",
            t.odometry_speed_std,
            NON_NEGATIVE,
            non_negative,
        ),
        range(
            "topomap.pose_correction_period",
            t.pose_correction_period,
            NON_NEGATIVE,
            non_negative,
        ),
        range(
            "topomap.max_odometry_jump",
            t.max_odometry_jump,
            POSITIVE,
            positive,
        ),
        range(
            "topomap.autosave_period",
            t.autosave_period,
            NON_NEGATIVE,
            non_negative,
        ),
        range(
            "topomap.fusion_path",
            t.fusion_path,
            NON_NEGATIVE,
            non_negative,
        ),
        range(
            "topomap.max_unverified_time",
            t.max_unverified_time,
            POSITIVE,
            positive,
        ),
        range("clock.nominal_speed", c.nominal_speed, POSITIVE, positive),
        range(
            "clock.nominal_turn_rate",
            c.nominal_turn_rate,
            POSITIVE,
            positive,
        ),
        range("clock.max_stamp_gap", c.max_stamp_gap, POSITIVE, positive),
    ];
    for (section, m) in [
        ("scan_matching", &config.scan_matching),
        ("scan_matching_along_edge", &config.scan_matching_along_edge),
    ] {
        let key = |name: &str| format!("{section}.{name}");
        checks.extend([
            range(&key("score_threshold"), m.score_threshold, UNIT, unit),
            range(
                &key("min_matches"),
                m.min_matches as f64,
                "an integer ≥ 2",
                |x| x >= 2.0,
            ),
            range(
                &key("ratio_test"),
                f64::from(m.ratio_test),
                "a value in (0, 1]",
                |x| x > 0.0 && x <= 1.0,
            ),
            range(
                &key("max_features"),
                m.max_features as f64,
                COUNT,
                at_least_one,
            ),
            range(&key("search_radius"), m.search_radius, POSITIVE, positive),
            range(&key("jump_threshold"), m.jump_threshold, POSITIVE, positive),
            range(
                &key("jump_angle_threshold"),
                m.jump_angle_threshold,
                POSITIVE,
                positive,
            ),
        ]);
        for value in &m.outlier_thresholds {
            checks.push(range(
                &key("outlier_thresholds"),
                *value,
                POSITIVE,
                positive,
            ));
        }
    }
    checks
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_pass() {
        check_ranges(&Config::default()).unwrap();
        check_keys(&Config::default().to_toml()).unwrap();
    }

    #[test]
    fn a_typo_names_the_closest_key() {
        let error = Config::from_toml("[topomap]\nloop_strict_agrement = 0.9\n").unwrap_err();
        let text = error.to_string();
        assert!(text.contains("topomap.loop_strict_agrement"), "{text}");
        assert!(
            text.contains("did you mean `topomap.loop_strict_agreement`"),
            "{text}"
        );
        let section = Config::from_toml("[topomapp]\niou_threshold = 0.4\n").unwrap_err();
        assert!(
            section.to_string().contains("topomap.iou_threshold"),
            "{section}"
        );
        // The reference's alias is accepted.
        Config::from_toml("[topomap]\nlocalization_frequency = 2.0\n").unwrap();
    }

    #[test]
    fn out_of_range_values_are_refused_with_key_value_and_range() {
        for (text, key) in [
            ("[grid]\nresolution = 0.0\n", "grid.resolution"),
            (
                "[topomap]\nloop_strict_agreement = 1.5\n",
                "topomap.loop_strict_agreement",
            ),
            ("[topomap]\ndrift_offset = -1.0\n", "topomap.drift_offset"),
            (
                "[topomap]\nodometry_heading_std = nan\n",
                "topomap.odometry_heading_std",
            ),
            (
                "[scan_matching]\nratio_test = 0.0\n",
                "scan_matching.ratio_test",
            ),
            (
                "[scan_matching_along_edge]\noutlier_thresholds = []\n",
                "scan_matching_along_edge.outlier_thresholds",
            ),
            (
                "[place_recognition]\ntop_k = 0\nfeature_votes = 0\n",
                "place_recognition.top_k",
            ),
            ("[clock]\nnominal_speed = -0.3\n", "clock.nominal_speed"),
            ("[grid]\nfloor_height = 2.0\n", "grid.floor_height"),
        ] {
            let error = Config::from_toml(text).unwrap_err().to_string();
            assert!(
                error.contains(key) && error.contains("allowed"),
                "{text}: {error}"
            );
        }
    }
}
