//! What the command line prints and writes: reports (text, Markdown) and output folders.

pub mod inject;
pub mod output;
pub mod report;
pub mod tables;
