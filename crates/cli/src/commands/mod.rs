//! One module per command group.

pub mod bench;
pub mod dataset;
pub mod demo;
pub mod env;
pub mod learn;
pub mod oracle;
pub mod pipeline;
pub mod render;
pub mod report;
pub mod rl;
