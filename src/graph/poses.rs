//! The poses of a configuration, one per instance, in chunks shared
//! between configurations: a state differs from the one it was made from in
//! a part or two, and at hundreds of parts a full copy per state made the
//! poses most of a build's memory (800 parts, 8,000 states: 400 MB).

use nalgebra::Isometry3;
use std::sync::Arc;

type Pose = Option<Isometry3<f64>>;

/// Instances per chunk: a changed pose copies its chunk (2 KiB), and a
/// clone copies one pointer per chunk.
const CHUNK: usize = 32;

#[derive(Debug, Clone, PartialEq)]
pub struct Poses {
    len: usize,
    chunks: Vec<Arc<[Pose; CHUNK]>>,
}

impl Poses {
    /// `len` instances, none placed.
    pub fn unplaced(len: usize) -> Poses {
        let empty = Arc::new([None; CHUNK]);
        Poses {
            len,
            chunks: vec![empty; len.div_ceil(CHUNK)],
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Sets the pose of instance `i`, copying its chunk if another
    /// configuration shares it.
    pub fn set(&mut self, i: usize, pose: Pose) {
        assert!(i < self.len, "instance {i} of {}", self.len);
        Arc::make_mut(&mut self.chunks[i / CHUNK])[i % CHUNK] = pose;
    }

    pub fn iter(&self) -> impl Iterator<Item = &Pose> {
        self.chunks.iter().flat_map(|c| c.iter()).take(self.len)
    }
}

impl std::ops::Index<usize> for Poses {
    type Output = Pose;

    fn index(&self, i: usize) -> &Pose {
        assert!(i < self.len, "instance {i} of {}", self.len);
        &self.chunks[i / CHUNK][i % CHUNK]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn at(x: f64) -> Pose {
        Some(Isometry3::from_parts(
            Translation3::new(x, 0.0, 0.0),
            UnitQuaternion::identity(),
        ))
    }

    #[test]
    fn a_clone_shares_what_it_does_not_change() {
        let mut a = Poses::unplaced(100);
        a.set(3, at(1.0));
        a.set(99, at(2.0));
        let mut b = a.clone();
        b.set(40, at(3.0));
        assert_eq!((a[40], b[40]), (None, at(3.0)));
        assert_eq!((a[3], b[3], b[99]), (at(1.0), at(1.0), at(2.0)));
        assert!(Arc::ptr_eq(&a.chunks[0], &b.chunks[0]));
        assert!(!Arc::ptr_eq(&a.chunks[1], &b.chunks[1]));
        assert_eq!(b.iter().count(), 100);
        assert_eq!(b.iter().filter(|p| p.is_some()).count(), 3);
        assert_ne!(a, b);
        b.set(40, None);
        assert_eq!(a, b, "equal poses compare equal, shared or not");
    }

    #[test]
    #[should_panic(expected = "instance 5 of 5")]
    fn an_instance_past_the_end_is_a_bug() {
        Poses::unplaced(5).set(5, None);
    }
}
