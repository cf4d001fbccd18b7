//! Applications on top of the library: offline tracking and evaluation of a dataset, a recorded
//! window exported as result files, replays of recorded or simulated sensors onto the network,
//! the node binaries' shared start-up, the one-command demo of the whole networked system, the
//! parameter search, the decoders' fuzzer, the soak run and the fleet scale run.

pub mod demo;
pub mod export;
pub mod fuzz;
pub mod node;
pub mod offline;
pub mod procfs;
pub mod render;
pub mod replay;
pub mod scale;
pub mod sensors;
pub mod soak;
pub mod tune;
