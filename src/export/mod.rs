//! `asmc export`: a build's data in formats other tools read.
//! [`coco`] writes a labelled image folder (and predictions) as COCO
//! detection JSON.

pub mod coco;
