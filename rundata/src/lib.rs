//! Reading a Skywriter run directory (docs/design.md, The user-facing contract): the
//! one data layer under the command line (`skywriter view`), the report's plots (the
//! `report` crate) and the live page. Writing stays with the simulation (`world::rundir`); this crate only
//! reads, checks and reshapes.
//!
//! - [`csv`]: numeric CSV columns by header name;
//! - [`steps`]: `steps.csv`; [`image`]: `image_final.csv`, `image_frames.csv`;
//!   [`summary`]: `summary.json`; [`truth`]: `truth.csv`; [`latency`]: `latency.csv`;
//!   [`links`]: the communication graph's columns and `links_edges.csv`;
//!   [`show`]: `show_samples.csv`;
//! - [`status`]: finished, running, unfinished or no run at all;
//! - [`replay`]: a finished run as the live page's frames.

pub mod csv;
pub mod image;
pub mod latency;
pub mod links;
pub mod replay;
pub mod show;
pub mod status;
pub mod steps;
pub mod summary;
pub mod truth;

pub use replay::Replay;
pub use status::RunStatus;
pub use steps::Steps;
pub use summary::Summary;
