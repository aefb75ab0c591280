//! The wheel–rail interaction model of Steenbergen (2008), Sections 2–6: parameters,
//! transfer functions, Bromwich inversion and the force summary. Pure: no I/O.

mod engine;
mod params;
mod response;
mod transfer;

pub use engine::{
    low_frequency_peak_hz, pulse_force_spectrum, Direction, Engine, ForceSummary, ModelError,
    TimeHistory, MAX_SUBSTEP_S,
};
pub use params::{ModelParams, ParamError, RailPreset, TrackParams, VehicleParams};
