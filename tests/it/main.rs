//! The integration tests, one crate (one link) with a module per subject. Each module
//! checks the engine against something independent of the code under test; see the
//! docs/tests.md.

// Checks index several arrays with one index, as the kernels they test do.
#![allow(clippy::needless_range_loop)]

mod common;

mod bad_input;
mod boundary;
mod bridge_states;
mod bridges;
mod car_and_energy;
mod cli;
mod converge;
mod coupling;
mod en1991;
mod exact;
mod faults;
mod fe_beam;
mod fryba;
mod fuzz;
mod gpu;
mod gpu_layout;
mod gpu_sprung;
mod identify;
mod layering;
mod lockstep;
mod modes_file;
mod nguyen_kim;
mod plate;
mod plots;
mod railway;
mod reproduce;
mod roughness;
mod safety;
mod slurm;
mod streaming;
mod sweeps_and_outputs;
mod unilateral;
mod vehicles;
