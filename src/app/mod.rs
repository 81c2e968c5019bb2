//! The commands, as the binary calls them: each reads its inputs, runs the stages below
//! and writes through `outputs`.

pub mod bench;
pub mod boundary;
pub mod commands;
pub mod reproduce;
pub mod run;
