//! The contact law: the paper's linearised Hertz spring (Eq. 36) or the nonlinear Hertz law
//! P = C_H·δ^{3/2} with loss of contact, and which of the two a computation uses.

use super::engine::ModelError;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The contact law that produced a result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ContactModel {
    /// The paper's spring linearised at the static load (Eq. 36): bilateral, never opens.
    #[default]
    Linear,
    /// P = C_H·δ^{3/2} for compression δ > 0, zero otherwise (the wheel may leave the rail).
    Hertz,
}

impl ContactModel {
    /// "linear" or "hertz".
    pub fn as_str(self) -> &'static str {
        match self {
            ContactModel::Linear => "linear",
            ContactModel::Hertz => "hertz",
        }
    }
}

impl fmt::Display for ContactModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for ContactModel {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "linear" => Ok(ContactModel::Linear),
            "hertz" => Ok(ContactModel::Hertz),
            other => Err(ModelError::Input(format!(
                "contact model must be 'linear' or 'hertz', got '{other}'"
            ))),
        }
    }
}

/// Which contact law a computation uses (`--contact`, a section's `contact_model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ContactChoice {
    /// Always the paper's linear spring.
    Linear,
    /// Always the nonlinear Hertz law.
    Hertz,
    /// Linear, recomputed with Hertz where the linear result leaves its validity
    /// (DAF > 2 or a dynamic force below −Q, Eq. 37).
    #[default]
    Auto,
}

impl ContactChoice {
    /// The accepted names, in the order of the variants.
    pub const NAMES: [&'static str; 3] = ["linear", "hertz", "auto"];

    /// "linear", "hertz" or "auto".
    pub fn as_str(self) -> &'static str {
        match self {
            ContactChoice::Linear => "linear",
            ContactChoice::Hertz => "hertz",
            ContactChoice::Auto => "auto",
        }
    }

    /// The model that makes the numbers for a linear result of dynamic extremes `max_n`,
    /// `min_n` (N) under static wheel load `q_n` (N): Hertz where `auto` finds the linear
    /// result outside its validity.
    pub fn model_for(self, max_n: f64, min_n: f64, q_n: f64) -> ContactModel {
        match self {
            ContactChoice::Linear => ContactModel::Linear,
            ContactChoice::Hertz => ContactModel::Hertz,
            ContactChoice::Auto => {
                if linear_is_valid(max_n, min_n, q_n) {
                    ContactModel::Linear
                } else {
                    ContactModel::Hertz
                }
            }
        }
    }
}

/// Largest DAF = (Q + max F)/Q of the linear model's validity (Eq. 37).
pub const LINEAR_MAX_DAF: f64 = 2.0;

/// A DAF beyond the linear model's validity (Eq. 37).
pub fn daf_outside_linear_range(daf: f64) -> bool {
    daf > LINEAR_MAX_DAF
}

/// The linear model's own validity (Eq. 37): DAF = (Q + max F)/Q ≤ 2 and min F ≥ −Q.
pub fn linear_is_valid(max_n: f64, min_n: f64, q_n: f64) -> bool {
    !daf_outside_linear_range((q_n + max_n) / q_n) && min_n >= -q_n
}

impl fmt::Display for ContactChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for ContactChoice {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "linear" => Ok(ContactChoice::Linear),
            "hertz" => Ok(ContactChoice::Hertz),
            "auto" => Ok(ContactChoice::Auto),
            other => Err(ModelError::Input(format!(
                "contact model must be 'linear', 'hertz' or 'auto', got '{other}'"
            ))),
        }
    }
}
