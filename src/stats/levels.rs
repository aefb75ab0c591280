//! Intervention levels of a weld: `ok`, `alert`, `intervention`, `immediate`, from its QI (or,
//! where a manager prefers force, its dynamic amplification factor) at the section's line speed.
//!
//! A weld is at a level when its value reaches that level's threshold: thresholds are inclusive
//! lower bounds (QI 1.0 exactly is `intervention` under the defaults), the next level's threshold
//! an exclusive upper bound. The levels are guidance for planning (monitor / plan grinding / act
//! now), not a standard.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A weld's maintenance level, in increasing urgency (the derived order is the urgency).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// Below the alert threshold: nothing to do.
    Ok,
    /// Monitor: measure again at the next campaign.
    Alert,
    /// Plan grinding (or re-welding) within the maintenance cycle.
    Intervention,
    /// Act now: grind or restrict speed.
    Immediate,
}

impl Level {
    /// Every level, in increasing urgency.
    pub const ALL: [Level; 4] = [
        Level::Ok,
        Level::Alert,
        Level::Intervention,
        Level::Immediate,
    ];

    /// The API name.
    pub fn as_str(self) -> &'static str {
        match self {
            Level::Ok => "ok",
            Level::Alert => "alert",
            Level::Intervention => "intervention",
            Level::Immediate => "immediate",
        }
    }
}

impl fmt::Display for Level {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Level {
    type Err = LevelError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Level::ALL
            .into_iter()
            .find(|l| l.as_str() == s.trim())
            .ok_or_else(|| {
                LevelError(format!(
                    "'{s}' is not a level (ok, alert, intervention, immediate)"
                ))
            })
    }
}

/// The quantity the levels are set on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LevelBasis {
    /// The quality index at the line speed (max 25 mm inclination / admissible inclination).
    Qi,
    /// The dynamic amplification factor (Q + max F)/Q at the line speed, larger direction.
    Daf,
}

impl LevelBasis {
    /// The API name.
    pub fn as_str(self) -> &'static str {
        match self {
            LevelBasis::Qi => "qi",
            LevelBasis::Daf => "daf",
        }
    }
}

/// A bad level scheme or level name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct LevelError(pub String);

/// Thresholds of the three levels above `ok` on one basis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LevelScheme {
    /// The quantity the thresholds apply to.
    pub basis: LevelBasis,
    /// `alert` from this value on.
    pub alert: f64,
    /// `intervention` from this value on.
    pub intervention: f64,
    /// `immediate` from this value on.
    pub immediate: f64,
}

impl Default for LevelScheme {
    fn default() -> Self {
        Self::defaults(LevelBasis::Qi)
    }
}

impl LevelScheme {
    /// The default thresholds of a basis: QI 0.8 / 1.0 / 1.5 of the admissible inclination;
    /// DAF 1.5 / 2.0 / 2.5 (2.0 is where the linear contact model stops holding).
    pub fn defaults(basis: LevelBasis) -> Self {
        let (alert, intervention, immediate) = match basis {
            LevelBasis::Qi => (0.8, 1.0, 1.5),
            LevelBasis::Daf => (1.5, 2.0, 2.5),
        };
        Self {
            basis,
            alert,
            intervention,
            immediate,
        }
    }

    /// Checks that the thresholds are finite, positive and strictly increasing.
    pub fn validated(self) -> Result<Self, LevelError> {
        let t = [self.alert, self.intervention, self.immediate];
        if t.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(LevelError(format!(
                "thresholds must be positive numbers (alert {}, intervention {}, immediate {})",
                self.alert, self.intervention, self.immediate
            )));
        }
        if !(self.alert < self.intervention && self.intervention < self.immediate) {
            return Err(LevelError(format!(
                "thresholds must increase: alert < intervention < immediate (got {} / {} / {})",
                self.alert, self.intervention, self.immediate
            )));
        }
        Ok(self)
    }

    /// Parses `alert:0.8,intervention:1.0,immediate:1.5` on `basis`; a level left out keeps the
    /// basis's default.
    pub fn parse(basis: LevelBasis, s: &str) -> Result<Self, LevelError> {
        let mut scheme = Self::defaults(basis);
        for part in s.split(',').filter(|p| !p.trim().is_empty()) {
            let (name, value) = part
                .split_once(':')
                .ok_or_else(|| LevelError(format!("'{}' is not LEVEL:VALUE", part.trim())))?;
            let value: f64 = value
                .trim()
                .parse()
                .map_err(|_| LevelError(format!("'{}' is not a number", value.trim())))?;
            match name.parse::<Level>()? {
                Level::Alert => scheme.alert = value,
                Level::Intervention => scheme.intervention = value,
                Level::Immediate => scheme.immediate = value,
                Level::Ok => {
                    return Err(LevelError(
                        "'ok' has no threshold (it is everything below alert)".into(),
                    ))
                }
            }
        }
        scheme.validated()
    }

    /// The threshold of `level` (none for `ok`).
    pub fn threshold(&self, level: Level) -> Option<f64> {
        match level {
            Level::Ok => None,
            Level::Alert => Some(self.alert),
            Level::Intervention => Some(self.intervention),
            Level::Immediate => Some(self.immediate),
        }
    }

    /// The level of a weld whose basis quantity is `value` (thresholds inclusive).
    pub fn level(&self, value: f64) -> Level {
        if value >= self.immediate {
            Level::Immediate
        } else if value >= self.intervention {
            Level::Intervention
        } else if value >= self.alert {
            Level::Alert
        } else {
            Level::Ok
        }
    }

    /// The level from a weld's QI and DAF (whichever the basis uses); `None` while the value is
    /// not computed.
    pub fn level_of(&self, qi: Option<f64>, daf: Option<f64>) -> Option<Level> {
        self.value_of(qi, daf).map(|v| self.level(v))
    }

    /// The basis quantity of a weld from its QI and DAF.
    pub fn value_of(&self, qi: Option<f64>, daf: Option<f64>) -> Option<f64> {
        match self.basis {
            LevelBasis::Qi => qi,
            LevelBasis::Daf => daf,
        }
        .filter(|v| v.is_finite())
    }

    /// The values `[lower, upper)` of `level` (no lower bound for `ok`, no upper one for
    /// `immediate`).
    pub fn bounds(&self, level: Level) -> (Option<f64>, Option<f64>) {
        match level {
            Level::Ok => (None, Some(self.alert)),
            Level::Alert => (Some(self.alert), Some(self.intervention)),
            Level::Intervention => (Some(self.intervention), Some(self.immediate)),
            Level::Immediate => (Some(self.immediate), None),
        }
    }

    /// The flag text: `alert:0.8,intervention:1,immediate:1.5`.
    pub fn to_flag(&self) -> String {
        format!(
            "alert:{},intervention:{},immediate:{}",
            self.alert, self.intervention, self.immediate
        )
    }
}

/// Welds per level (and those not computed yet).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LevelCounts {
    /// Below alert.
    pub ok: i64,
    /// At alert.
    pub alert: i64,
    /// At intervention.
    pub intervention: i64,
    /// At immediate.
    pub immediate: i64,
}

impl LevelCounts {
    /// Adds one weld at `level`.
    pub fn add(&mut self, level: Level) {
        *self.get_mut(level) += 1;
    }

    /// Sets the count of `level`.
    pub fn set(&mut self, level: Level, n: i64) {
        *self.get_mut(level) = n;
    }

    /// The count of `level`.
    pub fn get(&self, level: Level) -> i64 {
        match level {
            Level::Ok => self.ok,
            Level::Alert => self.alert,
            Level::Intervention => self.intervention,
            Level::Immediate => self.immediate,
        }
    }

    fn get_mut(&mut self, level: Level) -> &mut i64 {
        match level {
            Level::Ok => &mut self.ok,
            Level::Alert => &mut self.alert,
            Level::Intervention => &mut self.intervention,
            Level::Immediate => &mut self.immediate,
        }
    }

    /// All counted welds.
    pub fn total(&self) -> i64 {
        self.ok + self.alert + self.intervention + self.immediate
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thresholds_are_inclusive_lower_bounds() {
        let s = LevelScheme::default();
        assert_eq!(s.level(0.0), Level::Ok);
        assert_eq!(s.level(0.799_999), Level::Ok);
        assert_eq!(s.level(0.8), Level::Alert);
        assert_eq!(s.level(0.999_999), Level::Alert);
        assert_eq!(s.level(1.0), Level::Intervention);
        assert_eq!(s.level(1.499_999), Level::Intervention);
        assert_eq!(s.level(1.5), Level::Immediate);
        assert_eq!(s.level(40.0), Level::Immediate);
        for level in Level::ALL {
            let (lo, hi) = s.bounds(level);
            if let Some(lo) = lo {
                assert_eq!(s.level(lo), level, "lower bound of {level} belongs to it");
            }
            if let Some(hi) = hi {
                assert!(
                    s.level(hi) > level,
                    "upper bound of {level} belongs to the next"
                );
            }
        }
    }

    #[test]
    fn the_flag_parses_overrides_and_rejects_nonsense() {
        let s =
            LevelScheme::parse(LevelBasis::Qi, "alert:0.8,intervention:1.0,immediate:1.5").unwrap();
        assert_eq!(s, LevelScheme::default());
        let s = LevelScheme::parse(LevelBasis::Qi, "immediate:2").unwrap();
        assert_eq!((s.alert, s.intervention, s.immediate), (0.8, 1.0, 2.0));
        let d = LevelScheme::parse(LevelBasis::Daf, "").unwrap();
        assert_eq!(d, LevelScheme::defaults(LevelBasis::Daf));
        for bad in [
            "alert:1.2",
            "alert:x",
            "urgent:1",
            "ok:0.1",
            "alert",
            "alert:-1,intervention:1,immediate:2",
            "alert:0.8,intervention:0.8,immediate:2",
            "alert:inf",
        ] {
            assert!(LevelScheme::parse(LevelBasis::Qi, bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_basis_picks_the_value() {
        let daf = LevelScheme::defaults(LevelBasis::Daf);
        assert_eq!(
            daf.level_of(Some(9.0), Some(2.0)),
            Some(Level::Intervention)
        );
        assert_eq!(daf.level_of(Some(9.0), None), None);
        let qi = LevelScheme::default();
        assert_eq!(qi.level_of(Some(0.9), Some(9.0)), Some(Level::Alert));
        assert_eq!(qi.level_of(Some(f64::NAN), None), None);
    }

    #[test]
    fn levels_order_by_urgency_and_round_trip() {
        assert!(Level::Ok < Level::Alert && Level::Intervention < Level::Immediate);
        for l in Level::ALL {
            assert_eq!(l.as_str().parse::<Level>().unwrap(), l);
            assert_eq!(serde_json::to_string(&l).unwrap(), format!("\"{l}\""));
        }
        let mut c = LevelCounts::default();
        c.add(Level::Alert);
        c.add(Level::Alert);
        c.add(Level::Immediate);
        assert_eq!((c.get(Level::Alert), c.total()), (2, 3));
    }
}
