//! Skywriter across machines over Zenoh (docs/multihost.md): the daemon of
//! `skywriter host --listen` (`daemon`), the launcher's end of a run's links
//! (`bridge`), what goes on the wire (`wire`), the Zenoh sessions (`zconf`), the
//! relay's one use of iceoryx2's events (`events`) and its child processes (`procs`);
//! for the benchmarks a delaying, stalling TCP proxy (`proxy`) and a bare Zenoh
//! ping-pong (`bench_zenoh`); timestamps of the path when asked (`trace`).
//! Zenoh lives in this crate alone: the world, the agents and the launcher never
//! link it.

pub mod bench_zenoh;
pub mod bridge;
pub mod daemon;
pub mod events;
pub mod procs;
pub mod proxy;
pub mod trace;
pub mod wire;
pub mod zconf;
