//! Helpers for the multi-process tests.

pub mod client_helpers;
pub mod processes;
