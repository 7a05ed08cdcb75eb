//! Integration tests, in one binary to keep release-mode link times down.

mod artefacts;
mod baseline;
mod blocks;
mod breathing;
mod cli;
mod design;
mod edf;
mod fitting;
mod gsa;
mod guide;
mod integrator;
mod model_problems;
mod models;
mod one_door;
mod own_model;
mod paper;
mod pauses;
mod plausibility;
mod posterior;
mod problem;
mod properties;
mod robertson;
mod sensitivity;
mod spline;
mod verdict;
mod waveform_choice;
