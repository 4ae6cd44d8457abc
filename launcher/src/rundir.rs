//! The run directory of DESIGN §8 (shared with the world process: see
//! [`world::rundir`]).

pub use world::rundir::*;
