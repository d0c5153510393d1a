//! placeholder
pub mod core;
pub mod files;
pub mod pipeline;
pub mod shell;
