//! The Zenoh runtime pieces: key expressions, command-line flags, the tracker service, replay
//! nodes, publishers for users' own detectors, monitors and queries.

pub mod args;
pub mod keys;
pub mod query;
pub mod ratelog;
pub mod service;

pub use args::ZenohArgs;
pub use keys::Keys;
pub mod demo;
pub mod monitor;
pub mod node;
pub mod publish;
pub mod replay;
