//! Model parameters: the paper's Table 1 as defaults, rail presets, and the
//! linearised Hertz stiffness (Eq. 36).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A parameter that is not a positive finite number, or an unknown preset.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// The named parameter must be a positive, finite number.
    #[error("{name} must be a positive finite number, got {value}")]
    NotPositive { name: &'static str, value: f64 },
    /// The rail preset is not one of the known profiles.
    #[error("unknown rail '{0}' (known: 54E1, 60E1)")]
    UnknownRail(String),
}

/// Vehicle side of the model (SI units): the wheel and its contact with the rail.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleParams {
    /// Static wheel load Q (N).
    pub wheel_load_n: f64,
    /// Wheel rolling radius (m).
    pub wheel_radius_m: f64,
    /// Transverse radius of the rail head (m).
    pub railhead_radius_m: f64,
    /// Wheel mass m_w, half the unsprung mass of an axle (kg).
    pub wheel_mass_kg: f64,
    /// Primary suspension stiffness k_1 (N/m).
    pub primary_stiffness_n_per_m: f64,
    /// Linearised Hertz stiffness k_H (N/m); `None` derives it from Eq. 36.
    pub hertz_stiffness_n_per_m: Option<f64>,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            wheel_load_n: 112.5e3,
            wheel_radius_m: 0.46,
            railhead_radius_m: 0.3,
            wheel_mass_kg: 900.0,
            primary_stiffness_n_per_m: 2e6,
            hertz_stiffness_n_per_m: None,
        }
    }
}

/// Track side of the model (SI units): a continuously supported Euler beam.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackParams {
    /// Rail bending stiffness EI (N·m²).
    pub bending_stiffness_n_m2: f64,
    /// Rail distributed mass ρA (kg/m).
    pub rail_mass_kg_per_m: f64,
    /// Support (foundation) stiffness k_f per metre of rail (N/m²).
    pub support_stiffness_n_per_m2: f64,
}

impl Default for TrackParams {
    fn default() -> Self {
        RailPreset::E54E1.track()
    }
}

/// Standard rail profiles with their bending stiffness and mass.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
pub enum RailPreset {
    /// 54E1 (UIC 54): the paper's Table 1.
    #[default]
    #[serde(rename = "54E1")]
    E54E1,
    /// 60E1 (UIC 60).
    #[serde(rename = "60E1")]
    E60E1,
}

impl RailPreset {
    /// Track parameters of this rail on the paper's support stiffness (50e6 N/m²).
    pub fn track(self) -> TrackParams {
        let (ei, rho_a) = match self {
            RailPreset::E54E1 => (4.25e6, 54.4),
            RailPreset::E60E1 => (6.38e6, 60.2),
        };
        TrackParams {
            bending_stiffness_n_m2: ei,
            rail_mass_kg_per_m: rho_a,
            support_stiffness_n_per_m2: 50e6,
        }
    }

    /// The preset's name as written in the trade ("54E1").
    pub fn as_str(self) -> &'static str {
        match self {
            RailPreset::E54E1 => "54E1",
            RailPreset::E60E1 => "60E1",
        }
    }
}

impl fmt::Display for RailPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for RailPreset {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_uppercase().as_str() {
            "54E1" | "UIC54" => Ok(RailPreset::E54E1),
            "60E1" | "UIC60" => Ok(RailPreset::E60E1),
            _ => Err(ParamError::UnknownRail(s.to_string())),
        }
    }
}

/// All parameters of the wheel–rail model (Fig. 1b), SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct ModelParams {
    /// Vehicle parameters.
    pub vehicle: VehicleParams,
    /// Track parameters.
    pub track: TrackParams,
}

impl ModelParams {
    /// Table 1 vehicle on the given rail preset.
    pub fn with_rail(rail: RailPreset) -> Self {
        Self {
            vehicle: VehicleParams::default(),
            track: rail.track(),
        }
    }

    /// Checks that every parameter is a positive finite number.
    pub fn validate(&self) -> Result<(), ParamError> {
        let v = &self.vehicle;
        let t = &self.track;
        let mut checks = vec![
            ("wheel_load_n", v.wheel_load_n),
            ("wheel_radius_m", v.wheel_radius_m),
            ("railhead_radius_m", v.railhead_radius_m),
            ("wheel_mass_kg", v.wheel_mass_kg),
            ("primary_stiffness_n_per_m", v.primary_stiffness_n_per_m),
            ("bending_stiffness_n_m2", t.bending_stiffness_n_m2),
            ("rail_mass_kg_per_m", t.rail_mass_kg_per_m),
            ("support_stiffness_n_per_m2", t.support_stiffness_n_per_m2),
        ];
        if let Some(kh) = v.hertz_stiffness_n_per_m {
            checks.push(("hertz_stiffness_n_per_m", kh));
        }
        for (name, value) in checks {
            if !(value.is_finite() && value > 0.0) {
                return Err(ParamError::NotPositive { name, value });
            }
        }
        Ok(())
    }

    /// Linearised Hertz stiffness k_H = cbrt(8e22 · Q · sqrt(R_wheel · R_railhead)) (Eq. 36),
    /// unless given explicitly.
    pub fn hertz_stiffness(&self) -> f64 {
        let v = &self.vehicle;
        v.hertz_stiffness_n_per_m.unwrap_or_else(|| {
            (8e22 * v.wheel_load_n * (v.wheel_radius_m * v.railhead_radius_m).sqrt()).cbrt()
        })
    }

    /// A stable key for caches: the bit patterns of every parameter.
    pub fn cache_key(&self) -> [u64; 9] {
        let v = &self.vehicle;
        let t = &self.track;
        [
            v.wheel_load_n.to_bits(),
            v.wheel_radius_m.to_bits(),
            v.railhead_radius_m.to_bits(),
            v.wheel_mass_kg.to_bits(),
            v.primary_stiffness_n_per_m.to_bits(),
            self.hertz_stiffness().to_bits(),
            t.bending_stiffness_n_m2.to_bits(),
            t.rail_mass_kg_per_m.to_bits(),
            t.support_stiffness_n_per_m2.to_bits(),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hertz_stiffness_of_table_1_is_1_495e9() {
        let kh = ModelParams::default().hertz_stiffness();
        assert!((kh / 1.495e9 - 1.0).abs() < 1e-3, "k_H = {kh}");
    }

    #[test]
    fn explicit_hertz_stiffness_wins() {
        let mut p = ModelParams::default();
        p.vehicle.hertz_stiffness_n_per_m = Some(1.2e9);
        assert_eq!(p.hertz_stiffness(), 1.2e9);
    }

    #[test]
    fn presets_parse_and_validate() {
        assert_eq!("54e1".parse::<RailPreset>().unwrap(), RailPreset::E54E1);
        let p = ModelParams::with_rail("60E1".parse().unwrap());
        assert_eq!(p.track.bending_stiffness_n_m2, 6.38e6);
        assert_eq!(p.track.rail_mass_kg_per_m, 60.2);
        assert!(matches!(
            "49E1".parse::<RailPreset>(),
            Err(ParamError::UnknownRail(_))
        ));
    }

    #[test]
    fn non_positive_or_non_finite_is_rejected() {
        let mut p = ModelParams::default();
        p.track.support_stiffness_n_per_m2 = 0.0;
        assert!(p.validate().is_err());
        p.track.support_stiffness_n_per_m2 = f64::NAN;
        assert!(p.validate().is_err());
        let mut p = ModelParams::default();
        p.vehicle.hertz_stiffness_n_per_m = Some(-1.0);
        assert!(p.validate().is_err());
        assert!(ModelParams::default().validate().is_ok());
    }
}
