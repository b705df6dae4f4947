//! The detector runtime: frames in, confirmed assembly states and events
//! out (docs/design.md#inference-backends, docs/formats.md#runtimejson and run
//! events).
//!
//! Stages, each its own module: [`frames`] reads images and [`video`]
//! videos, cameras and streams (through ffmpeg), [`preprocess`]
//! letterboxes them, [`backend`] runs the ONNX model on tract or ONNX
//! Runtime, [`decode`] turns the output into detections, [`novelty`] judges
//! whether a frame looks like any known state, [`vote`] confirms
//! states over time and [`tracker`] classifies the changes into
//! [`events`]. [`run`] and [`serve`] are the two front ends;
//! [`predict`] runs the detector for `asmc eval --model`, feeding the
//! previous states [`prev_state`] chooses, and [`novelty_check`] judges
//! image sets for `asmc eval --unmodelled`.

#[cfg(feature = "backends")]
pub mod backend;
pub mod decode;
pub mod events;
pub mod frames;
pub mod novelty;
#[cfg(feature = "backends")]
pub mod novelty_check;
#[cfg(feature = "backends")]
pub mod pipeline;
#[cfg(feature = "backends")]
pub mod predict;
pub mod preprocess;
pub mod prev_state;
#[cfg(feature = "backends")]
pub mod provenance;
#[cfg(feature = "backends")]
pub mod run;
#[cfg(feature = "backends")]
pub mod serve;
pub mod tables;
pub mod tracker;
pub mod video;
pub mod vote;
