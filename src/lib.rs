//! weldforce: dynamic wheel–rail contact forces at rail welds (Steenbergen 2008),
//! as an engine, a command-line tool and a service.
//!
//! The physics (`model`) and geometry processing (`geometry`) are pure and synchronous;
//! `analysis` combines them into the one computation everything else calls.

pub mod analysis;
pub mod api;
pub mod app;
pub mod cli;
pub mod dashboard;
pub mod geometry;
pub mod http;
pub mod jobs;
pub mod model;
pub mod stats;
pub mod store;
pub mod synth;
pub mod web;
