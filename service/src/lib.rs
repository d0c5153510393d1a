//! placeholder
pub mod core;
pub mod files;
pub mod shell;
