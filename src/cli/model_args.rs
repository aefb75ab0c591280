//! The model's parameters on the command line: the rail and track presets and one flag per
//! parameter (Table 1 and the damped support), shared by every subcommand that computes.

use super::CliError;
use crate::model::{ContactChoice, ModelParams, RailPreset, TrackPreset};

/// Rail, track and vehicle flags (SI units, as in the paper's Table 1). Presets apply first
/// (`--rail`, then `--track-preset` for the support), single flags on top.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ModelArgs {
    /// Rail profile preset (bending stiffness and mass).
    #[arg(long, value_name = "54E1|60E1", default_value = "54E1")]
    pub rail: String,
    /// Support model preset: paper (undamped single layer, Table 1), ballasted-concrete, slab.
    #[arg(long, value_name = "NAME", default_value = "paper")]
    pub track_preset: String,
    /// Rail bending stiffness EI (N·m²); 54E1: 4.25e6.
    #[arg(long, value_name = "N_M2", allow_hyphen_values = true)]
    pub bending_stiffness: Option<f64>,
    /// Rail mass per metre ρA (kg/m); 54E1: 54.4.
    #[arg(long, value_name = "KG_PER_M", allow_hyphen_values = true)]
    pub rail_mass: Option<f64>,
    /// Support stiffness k_f per metre of rail (N/m²), the rail pad's with --sleeper-mass > 0;
    /// default 50e6.
    #[arg(long, value_name = "N_PER_M2", allow_hyphen_values = true)]
    pub support_stiffness: Option<f64>,
    /// Support viscous damping c_f per metre of rail (N·s/m²), the pad's with --sleeper-mass > 0;
    /// default 0 (the paper).
    #[arg(long, value_name = "N_S_PER_M2", allow_hyphen_values = true)]
    pub support_damping: Option<f64>,
    /// Sleeper mass per metre of rail (kg/m); > 0 makes the support two-layer (pad, sleeper,
    /// ballast); default 0.
    #[arg(long, value_name = "KG_PER_M", allow_hyphen_values = true)]
    pub sleeper_mass: Option<f64>,
    /// Ballast stiffness per metre of rail under the sleepers (N/m²); two-layer only.
    #[arg(long, value_name = "N_PER_M2", allow_hyphen_values = true)]
    pub ballast_stiffness: Option<f64>,
    /// Ballast viscous damping per metre of rail (N·s/m²); two-layer only.
    #[arg(long, value_name = "N_S_PER_M2", allow_hyphen_values = true)]
    pub ballast_damping: Option<f64>,
    /// Static wheel load Q (N); default 112.5e3.
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub wheel_load: Option<f64>,
    /// Wheel mass m_w (kg), half the unsprung axle mass; default 900.
    #[arg(long, value_name = "KG", allow_hyphen_values = true)]
    pub wheel_mass: Option<f64>,
    /// Wheel rolling radius (m); default 0.46.
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub wheel_radius: Option<f64>,
    /// Transverse radius of the rail head (m); default 0.3.
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub railhead_radius: Option<f64>,
    /// Primary suspension stiffness k_1 (N/m); default 2e6.
    #[arg(long, value_name = "N_PER_M", allow_hyphen_values = true)]
    pub primary_stiffness: Option<f64>,
    /// Linearised Hertz stiffness k_H (N/m); overrides Eq. 36 (1.495e9 for Table 1).
    #[arg(long, value_name = "N_PER_M", allow_hyphen_values = true)]
    pub hertz_stiffness: Option<f64>,
}

impl ModelArgs {
    /// Names `--vary` accepts: every flag of these arguments, without its dashes.
    pub const NAMES: [&'static str; 15] = [
        "rail",
        "track-preset",
        "bending-stiffness",
        "rail-mass",
        "support-stiffness",
        "support-damping",
        "sleeper-mass",
        "ballast-stiffness",
        "ballast-damping",
        "wheel-load",
        "wheel-mass",
        "wheel-radius",
        "railhead-radius",
        "primary-stiffness",
        "hertz-stiffness",
    ];

    /// The numeric flag `name` (one of [`ModelArgs::NAMES`] but the two presets).
    fn number_mut(&mut self, name: &str) -> Option<&mut Option<f64>> {
        Some(match name {
            "bending-stiffness" => &mut self.bending_stiffness,
            "rail-mass" => &mut self.rail_mass,
            "support-stiffness" => &mut self.support_stiffness,
            "support-damping" => &mut self.support_damping,
            "sleeper-mass" => &mut self.sleeper_mass,
            "ballast-stiffness" => &mut self.ballast_stiffness,
            "ballast-damping" => &mut self.ballast_damping,
            "wheel-load" => &mut self.wheel_load,
            "wheel-mass" => &mut self.wheel_mass,
            "wheel-radius" => &mut self.wheel_radius,
            "railhead-radius" => &mut self.railhead_radius,
            "primary-stiffness" => &mut self.primary_stiffness,
            "hertz-stiffness" => &mut self.hertz_stiffness,
            _ => return None,
        })
    }

    /// These flags with `--name value` set instead (a preset name, or a number), checked as
    /// [`ModelArgs::params`] checks them.
    pub fn with(&self, name: &str, value: &str) -> Result<ModelArgs, String> {
        let mut a = self.clone();
        match name {
            "rail" => a.rail = value.to_string(),
            "track-preset" => a.track_preset = value.to_string(),
            _ => {
                let slot = a.number_mut(name).ok_or_else(|| {
                    format!(
                        "unknown parameter '{name}'; one of {}",
                        Self::NAMES.join(", ")
                    )
                })?;
                let x: f64 = value
                    .trim()
                    .parse()
                    .map_err(|_| format!("{name}: '{value}' is not a number"))?;
                *slot = Some(x);
            }
        }
        Ok(a)
    }

    /// The validated parameter set these flags describe; errors name the flag.
    pub fn params(&self) -> Result<ModelParams, CliError> {
        let usage =
            |flag: &str, e: &dyn std::fmt::Display| CliError::Usage(format!("--{flag}: {e}"));
        let rail: RailPreset = self.rail.parse().map_err(|e| usage("rail", &e))?;
        let preset: TrackPreset = self
            .track_preset
            .parse()
            .map_err(|e| usage("track-preset", &e))?;
        let mut p = ModelParams::with_rail(rail);
        p.track = preset.apply(p.track);
        let t = &mut p.track;
        let v = &mut p.vehicle;
        // (flag, value, target, may be zero); k_H is an Option in the parameters: below.
        let flags: [(&str, Option<f64>, &mut f64, bool); 12] = [
            (
                "bending-stiffness",
                self.bending_stiffness,
                &mut t.bending_stiffness_n_m2,
                false,
            ),
            (
                "rail-mass",
                self.rail_mass,
                &mut t.rail_mass_kg_per_m,
                false,
            ),
            (
                "support-stiffness",
                self.support_stiffness,
                &mut t.support_stiffness_n_per_m2,
                false,
            ),
            (
                "support-damping",
                self.support_damping,
                &mut t.support_damping_n_s_per_m2,
                true,
            ),
            (
                "sleeper-mass",
                self.sleeper_mass,
                &mut t.sleeper_mass_kg_per_m,
                true,
            ),
            (
                "ballast-stiffness",
                self.ballast_stiffness,
                &mut t.ballast_stiffness_n_per_m2,
                true,
            ),
            (
                "ballast-damping",
                self.ballast_damping,
                &mut t.ballast_damping_n_s_per_m2,
                true,
            ),
            ("wheel-load", self.wheel_load, &mut v.wheel_load_n, false),
            ("wheel-mass", self.wheel_mass, &mut v.wheel_mass_kg, false),
            (
                "wheel-radius",
                self.wheel_radius,
                &mut v.wheel_radius_m,
                false,
            ),
            (
                "railhead-radius",
                self.railhead_radius,
                &mut v.railhead_radius_m,
                false,
            ),
            (
                "primary-stiffness",
                self.primary_stiffness,
                &mut v.primary_stiffness_n_per_m,
                false,
            ),
        ];
        for (flag, value, target, zero_ok) in flags {
            if let Some(x) = value {
                let ok = x.is_finite() && (x > 0.0 || (zero_ok && x == 0.0));
                if !ok {
                    let want = if zero_ok {
                        "zero or a positive"
                    } else {
                        "a positive"
                    };
                    return Err(usage(
                        flag,
                        &format!("must be {want} finite number, got {x}"),
                    ));
                }
                *target = x;
            }
        }
        if let Some(kh) = self.hertz_stiffness {
            if !(kh.is_finite() && kh > 0.0) {
                return Err(usage(
                    "hertz-stiffness",
                    &format!("must be a positive finite number, got {kh}"),
                ));
            }
            p.vehicle.hertz_stiffness_n_per_m = Some(kh);
        }
        // Cross-checks (ballast without sleeper mass and the like) name the fields.
        p.validate().map_err(|e| CliError::Usage(e.to_string()))?;
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct T {
        #[command(flatten)]
        m: ModelArgs,
    }

    fn params(args: &[&str]) -> Result<ModelParams, CliError> {
        let mut v = vec!["t"];
        v.extend_from_slice(args);
        T::try_parse_from(v)
            .map_err(|e| CliError::Usage(e.to_string()))?
            .m
            .params()
    }

    #[test]
    fn defaults_are_table_1_and_flags_override_presets() {
        assert_eq!(params(&[]).unwrap(), ModelParams::default());
        let p = params(&[
            "--track-preset",
            "ballasted-concrete",
            "--ballast-damping",
            "0",
        ])
        .unwrap();
        assert!(p.track.sleeper_mass_kg_per_m > 0.0);
        assert_eq!(p.track.ballast_damping_n_s_per_m2, 0.0);
        let p = params(&[
            "--rail",
            "60E1",
            "--hertz-stiffness",
            "1.2e9",
            "--wheel-load",
            "1e5",
        ])
        .unwrap();
        assert_eq!(p.track.bending_stiffness_n_m2, 6.38e6);
        assert_eq!(p.hertz_stiffness(), 1.2e9);
        assert_eq!(p.vehicle.wheel_load_n, 1e5);
    }

    #[test]
    fn bad_values_name_their_flag() {
        let e = params(&["--support-damping", "-5"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("--support-damping"), "{e}");
        let e = params(&["--wheel-load", "0"]).unwrap_err().to_string();
        assert!(e.contains("--wheel-load"), "{e}");
        let e = params(&["--track-preset", "gravel"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--track-preset") && e.contains("ballasted-concrete"),
            "{e}"
        );
        let e = params(&["--ballast-stiffness", "8e7"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("sleeper_mass"), "{e}");
    }
}

/// `--contact`: the contact law (clap lists the values in its errors and help).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ContactArg {
    /// The paper's spring linearised at the static load (Eq. 36).
    Linear,
    /// The nonlinear Hertz law with loss of contact, everywhere.
    Hertz,
    /// Linear, recomputed with Hertz where DAF > 2 or the force falls below −Q.
    Auto,
}

impl From<ContactArg> for ContactChoice {
    fn from(c: ContactArg) -> Self {
        match c {
            ContactArg::Linear => ContactChoice::Linear,
            ContactArg::Hertz => ContactChoice::Hertz,
            ContactArg::Auto => ContactChoice::Auto,
        }
    }
}
