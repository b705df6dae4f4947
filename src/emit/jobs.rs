//! `render/jobs.jsonl` (docs/formats.md#render-jobs): a header, then each
//! state's scene once, followed by its images as short records. Splits are
//! assigned per state by a seeded shuffle, so the shares are exact and the
//! same on every machine; each image has its own seed.

use super::json_layout::{compact, compact_open};
use super::meshes;
use super::ordered::{plain, write_in_order};
use super::pose_text::write_pose;
use super::textures::Textures;
use crate::graph::{ExtendedGraph, State};
use crate::model::{Material, Model};
use nalgebra::Isometry3;
use serde::Serialize;
use std::io::Write;

pub const FORMAT: &str = "asmc-render-job/2";
const SPLITS: [&str; 3] = ["train", "val", "test"];

/// Which jobs to write: all, or every `count`-th from `index` (a shard a
/// cluster task renders on its own).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    pub fn takes(&self, job: usize) -> bool {
        job % self.count == self.index
    }
}

/// The first line: what the file is and which build wrote it, so that the
/// renderer can tell the images of this build from those of another.
#[derive(Serialize)]
struct Header<'a> {
    format: &'static str,
    build_id: &'a str,
}

/// The line of one image: what differs from image to image of a state.
#[derive(Serialize)]
struct ImageRecord<'a> {
    job: &'a str,
    state: &'a str,
    split: &'static str,
    seed: u64,
}

/// Which state a scene line is, before the fields all its images share.
#[derive(Serialize)]
struct SceneHead<'a> {
    state: &'a str,
    class: usize,
}

/// The fields that all the images of a state share, written once per
/// state: at hundreds of parts the objects are most of a scene. Serialised
/// with no objects, as the text around them.
#[derive(Serialize)]
struct JobScene<'a> {
    image: Size,
    camera: Camera,
    objects: [(); 0],
    randomize: &'a Randomize,
    min_visible_px: u64,
}

#[derive(Serialize, Clone, Copy)]
struct Size {
    width: u32,
    height: u32,
}

#[derive(Serialize, Clone, Copy)]
#[allow(non_snake_case)]
struct Camera {
    K: [[f64; 3]; 3],
    width: u32,
    height: u32,
}

/// An object of the scene up to its pose, `{"instance":…,"mesh":…,"pose":`.
#[derive(Serialize)]
struct ObjectHead<'a> {
    instance: &'a str,
    mesh: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    material: Option<&'a JobMaterial>,
}

/// A part's `material`, only the fields it gives.
#[derive(Serialize)]
struct JobMaterial {
    #[serde(skip_serializing_if = "Option::is_none")]
    colour: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    roughness: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    texture: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    normal_map: Option<String>,
}

impl JobMaterial {
    fn of(model: &Model, textures: &Textures, part: usize) -> Option<JobMaterial> {
        let m = &model.parts[part].material;
        if *m == Material::default() {
            return None;
        }
        Some(JobMaterial {
            colour: m.colour.map(|[r, g, b]| format!("#{r:02x}{g:02x}{b:02x}")),
            roughness: m.roughness,
            texture: textures.parts[part][0].clone(),
            normal_map: textures.parts[part][1].clone(),
        })
    }
}

/// The text of each instance's object but its pose and role, and the whole
/// object as a spare (the same in every state), made once.
struct ObjectTexts {
    heads: Vec<Vec<u8>>,
    spares: Vec<Vec<u8>>,
}

impl ObjectTexts {
    fn new(model: &Model) -> ObjectTexts {
        let mesh_paths: Vec<String> = (0..model.parts.len())
            .map(|p| meshes::path(model, p))
            .collect();
        let textures = Textures::of(model);
        let materials: Vec<Option<JobMaterial>> = (0..model.parts.len())
            .map(|p| JobMaterial::of(model, &textures, p))
            .collect();
        let heads: Vec<Vec<u8>> = model
            .instances
            .iter()
            .map(|inst| {
                let mut text = Vec::new();
                let head = ObjectHead {
                    instance: &inst.name,
                    mesh: &mesh_paths[inst.part],
                    material: materials[inst.part].as_ref(),
                };
                compact_open(&mut text, &head);
                text.extend_from_slice(b",\"pose\":");
                text
            })
            .collect();
        let spares = heads
            .iter()
            .map(|head| {
                // The renderer scatters spares; they keep their own frame.
                let mut text = head.clone();
                write_pose(&mut text, &Isometry3::identity());
                text.extend_from_slice(b",\"role\":\"spare\"}");
                text
            })
            .collect();
        ObjectTexts { heads, spares }
    }

    fn write(&self, out: &mut Vec<u8>, i: usize, placed: Option<(&Isometry3<f64>, bool)>) {
        let Some((pose, newest)) = placed else {
            out.extend_from_slice(&self.spares[i]);
            return;
        };
        out.extend_from_slice(&self.heads[i]);
        write_pose(out, pose);
        out.extend_from_slice(if newest {
            b",\"role\":\"newest\"}"
        } else {
            b",\"role\":\"assembly\"}"
        });
    }
}

#[derive(Serialize)]
struct Randomize {
    object_pose: bool,
    background: Option<String>,
    light_color: [[f64; 3]; 2],
    hands: bool,
}

/// A scene without its state and objects, as the text before and after the
/// objects' place: the same for every state of a build.
fn scene_around_objects(model: &Model, background: Option<String>) -> (Vec<u8>, Vec<u8>) {
    let r = &model.render;
    let camera = Camera {
        K: [
            [r.camera.fx, 0.0, r.camera.cx],
            [0.0, r.camera.fy, r.camera.cy],
            [0.0, 0.0, 1.0],
        ],
        width: r.camera.width,
        height: r.camera.height,
    };
    let randomize = Randomize {
        object_pose: true,
        background,
        light_color: [[0.5, 0.5, 0.5], [1.0, 1.0, 1.0]],
        hands: true,
    };
    let image = Size {
        width: r.image.0,
        height: r.image.1,
    };
    let scene_text = {
        let mut text = Vec::new();
        let scene = JobScene {
            image,
            camera,
            objects: [],
            randomize: &randomize,
            min_visible_px: r.min_visible_px,
        };
        compact(&mut text, &scene);
        text
    };
    // Keys and numbers come before `objects`, and quotes inside strings are
    // escaped, so the first `"objects":[]` is the field.
    let marker = b"\"objects\":[]";
    let at = scene_text
        .windows(marker.len())
        .position(|w| w == marker)
        .expect("the scene has an objects field")
        + marker.len()
        - 1;
    let (before, after) = scene_text.split_at(at);
    (before.to_vec(), after.to_vec())
}

/// Writes the jobs of `shard`: the header, then, for every state with an
/// image in the shard, its scene line and the lines of those images.
/// Returns how many images. `background` is the backgrounds folder as the
/// renderer should find it, relative to the build directory.
pub fn write(
    model: &Model,
    g: &ExtendedGraph,
    samples_per_state: u64,
    background: Option<String>,
    build_id: &str,
    shard: Shard,
    out: &mut (impl Write + Send),
) -> std::io::Result<usize> {
    let r = &model.render;
    let (before, after) = scene_around_objects(model, background);
    let texts = ObjectTexts::new(model);
    let per_state = samples_per_state as usize;
    // A state's lines, its scene and its images, made together on one core:
    // at 1,500 images per state the image lines are most of the lines.
    let state_lines = |s: &&State, out: &mut Vec<u8>| {
        let splits = split_assignment(samples_per_state, r.split, mix(r.seed, &s.id));
        let mine: Vec<(usize, &'static str)> = splits
            .into_iter()
            .enumerate()
            .filter(|(n, _)| shard.takes(s.index * per_state + n))
            .collect();
        // A shard leaves out the scenes of states it has no image of.
        if mine.is_empty() {
            return;
        }
        write_scene(out, s, &g.newest(s.index), &texts, (&before, &after));
        for (n, split) in mine {
            let record = ImageRecord {
                job: &format!("{}-{n:04}", s.id),
                state: &s.id,
                split,
                seed: mix(r.seed, &format!("{}-{n}", s.id)),
            };
            compact(out, &record);
            out.push(b'\n');
        }
    };
    let mut header = Vec::new();
    compact(
        &mut header,
        &Header {
            format: FORMAT,
            build_id,
        },
    );
    header.push(b'\n');
    out.write_all(&header)?;
    let states: Vec<&State> = g.states().collect();
    write_in_order(&states, out, state_lines, plain)?;
    Ok((0..states.len() * per_state)
        .filter(|&k| shard.takes(k))
        .count())
}

/// The scene line of state `s`: `{"scene":{"state":…,"class":…,` and the
/// scene's fields around its objects.
fn write_scene(
    out: &mut Vec<u8>,
    s: &State,
    newest: &[usize],
    texts: &ObjectTexts,
    (before, after): (&[u8], &[u8]),
) {
    out.extend_from_slice(b"{\"scene\":");
    // Two objects made one: the state's head left open, the scene without
    // its `{`.
    compact_open(
        out,
        &SceneHead {
            state: &s.id,
            class: s.index,
        },
    );
    out.push(b',');
    out.extend_from_slice(&before[1..]);
    for (i, pose) in s.config.poses.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        texts.write(out, i, pose.as_ref().map(|p| (p, newest.contains(&i))));
    }
    out.extend_from_slice(after);
    out.extend_from_slice(b"}\n");
}

/// How many of a state's `n` images go to train, val and test: the
/// shares rounded, the rest to test.
pub fn split_sizes(n: u64, shares: [f64; 3]) -> [u64; 3] {
    let train = ((n as f64 * shares[0]).round() as u64).min(n);
    let val = ((n as f64 * shares[1]).round() as u64).min(n - train);
    [train, val, n - train - val]
}

/// `n` splits with exact shares (see [`split_sizes`]), in an order
/// shuffled by `seed`.
fn split_assignment(n: u64, shares: [f64; 3], seed: u64) -> Vec<&'static str> {
    let [train, val, _] = split_sizes(n, shares);
    let mut out: Vec<&'static str> = (0..n)
        .map(|i| {
            if i < train {
                SPLITS[0]
            } else if i < train + val {
                SPLITS[1]
            } else {
                SPLITS[2]
            }
        })
        .collect();
    // Fisher–Yates with splitmix64: the same on every machine.
    let mut state = seed;
    for i in (1..out.len()).rev() {
        state = splitmix(state);
        let j = (state % (i as u64 + 1)) as usize;
        out.swap(i, j);
    }
    out
}

/// A seed for `key` under the render block's `seed` (FNV-1a, then mixed).
pub(super) fn mix(seed: u64, key: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325 ^ seed;
    for b in key.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    splitmix(h)
}

pub(super) fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_have_exact_shares_and_depend_on_the_seed() {
        let a = split_assignment(1500, [0.7, 0.1, 0.2], 7);
        let count = |s: &str| a.iter().filter(|x| **x == s).count();
        assert_eq!(
            (count("train"), count("val"), count("test")),
            (1050, 150, 300)
        );
        assert_eq!(a, split_assignment(1500, [0.7, 0.1, 0.2], 7));
        assert_ne!(a, split_assignment(1500, [0.7, 0.1, 0.2], 8));
    }

    #[test]
    fn shards_partition_the_jobs() {
        let shards: Vec<Shard> = (0..3).map(|index| Shard { index, count: 3 }).collect();
        for job in 0..30 {
            assert_eq!(shards.iter().filter(|s| s.takes(job)).count(), 1);
        }
    }
}
