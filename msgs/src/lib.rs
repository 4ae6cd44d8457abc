//! The contract between Skywriter's processes and its users: the scenario schema
//! (`scenario`), and (for the processes mode) the iceoryx2 payload types and service
//! names.

pub mod scenario;

pub use scenario::Scenario;
