//! The wheel–rail interaction model of Steenbergen (2008), Sections 2–6: parameters,
//! transfer functions, Bromwich inversion and the force summary. Pure: no I/O.

mod contact;
mod engine;
mod hertz;
mod params;
mod response;
mod study;
mod transfer;

pub use contact::{
    daf_outside_linear_range, linear_is_valid, ContactChoice, ContactModel, LINEAR_MAX_DAF,
};
pub use engine::{
    low_frequency_peak_hz, pulse_force_spectrum, snap_interval_m, CacheUsage, Direction, Engine,
    ForceSummary, KernelCache, ModelError, TimeHistory, DEFAULT_KERNEL_CACHE_BYTES,
    INTERVAL_GRID_STEP, MAX_SUBSTEP_S,
};
pub use params::{
    ModelParams, ParamError, ParamsKey, RailPreset, TrackParams, TrackPreset, VehicleParams,
};
pub use study::{
    force_spectrum, ForceSpectrum, RampPeaks, MAX_RAMP_BASIS_M, MAX_SPECTRUM_POINTS,
    MIN_RAMP_BASIS_M, MIN_SPECTRUM_STEP_HZ, RAMP_STEP_S,
};
