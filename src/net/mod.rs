//! The network layer, on top of the tracking core: wire messages and their strict CBOR codec,
//! key expressions, time synchronisation of sensor batches, the tracker service, the recorder,
//! publishers for users' own detectors, monitors and queries, MCAP recordings and a live Foxglove server, the live web monitor, and the flags every node shares.

pub mod args;
pub mod clock;
pub mod convert;
pub mod foxglove;
pub mod keys;
pub mod mcap;
pub mod monitor;
pub mod publish;
pub mod query;
pub mod ratelog;
pub mod recorder;
pub mod service;
pub mod sync;
pub mod web;
pub mod wire;

pub use args::ZenohArgs;
pub use keys::Keys;
