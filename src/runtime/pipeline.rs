//! One frame through the detector: letterbox, inference, decoding and NMS,
//! boxes mapped back into frame pixels. Shared by `run` and `serve`.

use super::backend::{BackendError, Detector};
use super::decode::{decode, DecodeError, DecodeScratch, Detection, PostprocessConfig};
use super::preprocess::letterbox_into;
use image::RgbImage;

/// Why a frame could not be turned into detections.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The backend failed.
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// The output did not fit the tables.
    #[error(transparent)]
    Decode(#[from] DecodeError),
}

/// Buffers and thresholds of one stream, reused frame after frame.
#[derive(Debug)]
pub struct FramePipeline {
    num_classes: usize,
    post: PostprocessConfig,
    input: Vec<f32>,
    scratch: DecodeScratch,
}

impl FramePipeline {
    /// A pipeline for a model with `num_classes` classes.
    pub fn new(num_classes: usize, post: PostprocessConfig) -> Self {
        FramePipeline {
            num_classes,
            post,
            input: Vec::new(),
            scratch: DecodeScratch::default(),
        }
    }

    /// The thresholds in use.
    pub fn config(&self) -> &PostprocessConfig {
        &self.post
    }

    /// Detections of `frame` in frame pixels, strongest first.
    pub fn detect(
        &mut self,
        detector: &mut Detector,
        frame: &RgbImage,
        prev_state: &[f32],
    ) -> Result<Vec<Detection>, PipelineError> {
        let (w, h) = (detector.io().width, detector.io().height);
        let lb = letterbox_into(frame, w, h, &mut self.input);
        let (nc, post, scratch) = (self.num_classes, &self.post, &mut self.scratch);
        let mut dets = detector.infer_with(&self.input, prev_state, |shape, data| {
            decode(data, shape, nc, post, scratch)
        })??;
        for d in &mut dets {
            d.bbox = lb.box_to_frame(&d.bbox);
        }
        Ok(dets)
    }
}
