//! The small shared helpers: CSV and JSON reading, crash-safe files, names with
//! help, checksums, excerpts for error messages, the panic guard and statistics.
//! May import only the standard library and outside crates, never another part of this crate.

pub mod checksum;
pub mod csv;
pub mod excerpt;
pub mod fsutil;
pub mod guard;
pub mod json;
pub mod names;
pub mod stats;
