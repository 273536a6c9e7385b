//! Command-line pieces shared by every binary, so that a flag means the same thing in
//! `gearctl tvms`, `simulate`, `inject` and scenario files.
//!
//! A crack state is whole: `--depth-mm` alone is a uniform crack through the face width
//! (Tables 3–4, 7–10); `--crack-width-mm` below the face width is eq. (22);
//! `--end-depth-mm` makes the crack run through the width with that end depth (eq. 23).
//! Direction and position default to the paper's 45° and 35°.

use gearwatch_model::gear::CrackSpec;
pub use gearwatch_model::gear::crack::{DEFAULT_DIRECTION_DEG, DEFAULT_POSITION_DEG};

/// `--iox-prefix`: this process's iceoryx2 resource prefix. Overrides the config's
/// `ipc.prefix`, which overrides `GEARWATCH_IOX_PREFIX`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct PrefixArg {
    /// iceoryx2 resource prefix (two installations on one host with different prefixes
    /// do not see each other) [default: ipc.prefix from the config, else
    /// $GEARWATCH_IOX_PREFIX, else iceoryx2's iox2_]
    #[arg(long = "iox-prefix", value_name = "PREFIX", global = true)]
    pub iox_prefix: Option<String>,
}

/// Crack flags.
#[derive(Debug, Clone, Default, clap::Args, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct CrackArgs {
    /// Crack depth q (q_0 on the starting face for width cracks), mm. Without it the gear is healthy.
    #[arg(long = "depth-mm", value_name = "Q", allow_negative_numbers = true)]
    pub depth_mm: Option<f64>,
    /// Propagation direction ν, degrees (0..=90) [default: 45]
    #[arg(
        long = "direction-deg",
        value_name = "NU",
        allow_negative_numbers = true
    )]
    pub direction_deg: Option<f64>,
    /// Initial position ψ on the transition curve, degrees [default: 35]
    #[arg(
        long = "position-deg",
        value_name = "PSI",
        allow_negative_numbers = true
    )]
    pub position_deg: Option<f64>,
    /// Crack width L_c across the face, mm (below the face width: eq. 22)
    #[arg(
        long = "crack-width-mm",
        value_name = "LC",
        allow_negative_numbers = true
    )]
    pub crack_width_mm: Option<f64>,
    /// Depth q_e on the ending face for a crack through the width, mm (eq. 23)
    #[arg(
        long = "end-depth-mm",
        value_name = "QE",
        allow_negative_numbers = true
    )]
    pub end_depth_mm: Option<f64>,
}

/// A flag combination that does not describe a crack.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CrackArgsError {
    /// Width or end depth without a depth.
    #[error("{0} needs --depth-mm (the depth q_0 on the crack's starting face)")]
    MissingDepth(&'static str),
}

impl CrackArgs {
    /// Direction in radians (default applied).
    pub fn direction(&self) -> f64 {
        self.direction_deg
            .unwrap_or(DEFAULT_DIRECTION_DEG)
            .to_radians()
    }
    /// Position in radians (default applied).
    pub fn position(&self) -> f64 {
        self.position_deg
            .unwrap_or(DEFAULT_POSITION_DEG)
            .to_radians()
    }

    /// The crack these flags describe (`None`: healthy). Not yet validated against a
    /// tooth; [`CrackSpec::validate`] does that.
    pub fn to_spec(&self) -> Result<Option<CrackSpec>, CrackArgsError> {
        let Some(depth) = self.depth_mm else {
            if self.crack_width_mm.is_some() {
                return Err(CrackArgsError::MissingDepth("--crack-width-mm"));
            }
            if self.end_depth_mm.is_some() {
                return Err(CrackArgsError::MissingDepth("--end-depth-mm"));
            }
            return Ok(None);
        };
        Ok(Some(CrackSpec {
            depth: depth * 1e-3,
            direction: self.direction(),
            position: self.position(),
            width: self.crack_width_mm.map(|v| v * 1e-3),
            end_depth: self.end_depth_mm.map(|v| v * 1e-3),
        }))
    }
}

/// The default log filter: info, with Zenoh's crates at warn.
pub const ZENOH_QUIET: &str = "info,zenoh=warn,zenoh_transport=warn,zenoh_link_tcp=warn,\
     zenoh_link_tls=warn,zenoh_link_commons=warn,zenoh_config=warn,zenoh_runtime=warn";

/// The `main` of a daemon binary: tracing to stderr (colours only on a terminal), then
/// `run`; an error is printed as `<name>: error: <chain>` and the exit code is 1.
pub fn daemon_main<E: std::fmt::Display>(
    name: &str,
    run: impl FnOnce() -> Result<(), E>,
) -> std::process::ExitCode {
    use std::io::IsTerminal;
    // RUST_LOG when set; else our info lines and only Zenoh's warnings (its info lines
    // are per connection).
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(ZENOH_QUIET));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .init();
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
