//! What can go wrong while making the report ([`ReportError`]). Its own file so that
//! every step of the report can return it without importing `mod.rs`.

use super::plot::PlotError;
use gearwatch_model::gear::{CrackError, PairError};
use gearwatch_model::rotor::SimError;
use gearwatch_model::rotor::linalg::EigenError;

/// What went wrong while making the report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Pair(#[from] PairError),
    #[error(transparent)]
    Crack(#[from] CrackError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("natural frequencies: {0}")]
    Eigen(#[from] EigenError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error("{0}")]
    Paper(String),
    #[error("{0}")]
    NoData(String),
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
}
