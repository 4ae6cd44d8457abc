//! One satellite's controller, as a transport-free core (docs/design.md §4): pair errors
//! against the desired relative trajectories, Cartesian or curvilinear LQR per pair,
//! averaging over the pairs beyond a threshold (thesis eq. 12), the force mapping
//! (eq. 22 or the nearest reachable force) and the sail attitude.

pub mod arcs;
pub mod build_cost;
pub mod checks;
pub mod client;
pub mod controller;
pub mod mapping;
pub mod noop;
pub mod peers;
pub mod sailing;
pub mod show;
pub mod signals;

pub use controller::Controller;
