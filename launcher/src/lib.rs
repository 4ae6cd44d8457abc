//! The `skywriter` command as a library: the in-process driver, run directories and
//! reports, so that tests drive exactly what users run.

pub mod bench;
pub mod check;
pub mod fault;
pub mod hosts;
pub mod inprocess;
pub mod latency;
pub mod page;
pub mod processes;
pub mod run;
pub mod rundir;
pub mod sweep;

/// The plots of a run (the `report` crate), under the name the command line has
/// always used for them.
pub use ::report;

#[cfg(test)]
mod limits_props;
