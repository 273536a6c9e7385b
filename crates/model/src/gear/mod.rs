//! Mesh stiffness of a spur-gear pair, healthy and with a root crack in the driven gear
//! (the paper's section 2).
//!
//! - [`geometry`]: circles, involute and trochoidal transition curve of one gear.
//! - [`profile`]: one tooth as a cantilever (improved: on the root circle with the
//!   transition curve; traditional: on the base circle), with precomputed section moments.
//! - [`foundation`]: Sainsot's fillet-foundation compliance.
//! - [`crack`]: crack parameters, validation and the weakened sections.
//! - [`pair`]: mesh timing, single-pair stiffness, the contact grid.
//! - [`tvms`]: the stiffness table over a driven-gear revolution, with the tables' means.

pub mod crack;
pub mod foundation;
pub mod geometry;
pub mod pair;
pub mod profile;
pub mod tvms;

pub use crack::{CrackError, CrackSpec};
pub use geometry::GearGeometry;
pub use pair::{GearPair, PairError};
pub use profile::Method;
pub use tvms::MeshStiffness;
