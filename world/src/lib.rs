//! The truth of a Skywriter run, as a transport-free core: the environment (gravity,
//! atmosphere, aerodynamics), the cluster launch, the propagator, and (in
//! `simulation`) navigation estimates, metrics and recording.

pub mod accuracy;
pub mod affinity;
pub mod channel;
pub mod checks;
pub mod control;
pub mod environment;
pub mod frame;
pub mod launch;
pub mod links;
pub mod metrics;
pub mod noop;
pub mod pins;
pub mod propagator;
pub mod rundir;
pub mod server;
pub mod show;
pub mod simulation;

pub use environment::Environment;
pub use propagator::{Actuation, Propagator};
pub use simulation::Simulation;
