//! The contract between Skywriter's processes and its users: the scenario schema
//! (`scenario`), the per-step estimate and command (`types`), and (for the processes
//! mode) the iceoryx2 payload types and service names.

pub mod exe;
pub mod files;
pub mod frame;
pub mod hosts;
pub mod ipc;
pub mod limits;
pub mod links;
pub mod sailing;
pub mod scenario;
pub mod show;
pub mod types;
pub mod wait;
pub mod wake;

pub use scenario::Scenario;
pub use types::{Command, Estimate, Peer};
