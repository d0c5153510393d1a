//! placeholder
pub mod core;
pub mod files;
