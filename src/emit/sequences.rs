//! `render/sequences.jsonl` (docs/formats.md#sequence-jobs): synthetic
//! walks through the extended graph for `asmc eval --sequences`. Each walk
//! follows the correct graph from the start to an end; on the way errors
//! are made and repaired, so that every error state of the graph appears
//! in some sequence; each state is held for a seeded number of frames.

use super::jobs::{mix, splitmix};
use super::json_layout::compact;
use crate::graph::{EdgeKind, ExtendedGraph, StateKind};
use petgraph::visit::EdgeRef;
use serde::Serialize;
use std::io::Write;

pub const FORMAT: &str = "asmc-render-sequence/1";
/// The frame rate the sequences are meant at: the runtime's for image
/// frames (`asmc run --fps`).
pub const FPS: u32 = 30;
/// Frames a state is held for when `--hold` is not given: one to two
/// seconds at 30 fps, longer than the default vote needs (9 of 15 frames).
pub const DEFAULT_HOLD: (u32, u32) = (30, 60);

/// What `asmc build --sequences N --hold MIN..MAX` asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct SequenceOptions {
    pub count: usize,
    pub hold: (u32, u32),
}

/// An error state and where it is made: the correct state before the
/// step (`made_in`) and the one the step should have reached (`then`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ErrorSite {
    pub error: usize,
    pub made_in: usize,
    pub then: usize,
}

/// The correct graph as walks see it, with the error sites on it.
#[derive(Debug, Clone)]
pub struct Walkable {
    pub start: usize,
    /// `next[s]`: the correct successors of state `s` (empty for errors
    /// and ends).
    pub next: Vec<Vec<usize>>,
    pub errors: Vec<ErrorSite>,
}

impl Walkable {
    pub fn of(g: &ExtendedGraph) -> Walkable {
        let n = g.graph.node_count();
        let mut next = vec![Vec::new(); n];
        for e in g.graph.edge_references() {
            if matches!(e.weight(), EdgeKind::Step { .. }) {
                next[e.source().index()].push(e.target().index());
            }
        }
        for succ in &mut next {
            succ.sort_unstable();
        }
        let errors = g
            .states()
            .filter(|s| s.kind == StateKind::Error)
            .filter_map(|s| {
                let c = s.causes.first()?;
                // A chained error is made in an error state, which no walk
                // along the correct graph passes.
                if g.state(c.from).kind != StateKind::Correct {
                    return None;
                }
                Some(ErrorSite {
                    error: s.index,
                    made_in: c.from,
                    then: c.to,
                })
            })
            .collect();
        Walkable {
            start: 0,
            next,
            errors,
        }
    }

    /// `reach[a][b]`: `b` is `a` or lies after it on the correct graph.
    fn reach(&self) -> Vec<Vec<bool>> {
        let n = self.next.len();
        let mut reach = vec![vec![false; n]; n];
        for (a, row) in reach.iter_mut().enumerate() {
            let mut stack = vec![a];
            while let Some(s) = stack.pop() {
                if !row[s] {
                    row[s] = true;
                    stack.extend(self.next[s].iter().copied());
                }
            }
        }
        reach
    }
}

/// One state held for a number of frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    pub state: usize,
    pub frames: u32,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sequence {
    pub seed: u64,
    pub segments: Vec<Segment>,
}

/// A seeded stream of numbers (splitmix64, as the render jobs' seeds).
struct Stream(u64);

impl Stream {
    fn below(&mut self, n: usize) -> usize {
        self.0 = splitmix(self.0);
        (self.0 % n as u64) as usize
    }

    fn hold(&mut self, (lo, hi): (u32, u32)) -> u32 {
        lo + self.below((hi - lo) as usize + 1) as u32
    }
}

/// The sequences: `options.count` walks, among which the error sites are
/// dealt in class order; an error whose state a walk did not pass (it took
/// another branch) is made by an extra walk after them, so that every
/// error state appears. `seed` is the render block's.
pub fn plan(w: &Walkable, options: SequenceOptions, seed: u64) -> Vec<Sequence> {
    let reach = w.reach();
    let count = options.count.max(1);
    let mut dealt: Vec<Vec<ErrorSite>> = vec![Vec::new(); count];
    for (k, site) in w.errors.iter().enumerate() {
        dealt[k % count].push(*site);
    }
    let mut out = Vec::new();
    let mut leftover = Vec::new();
    for errors in dealt {
        let (sequence, missed) = walk(w, &reach, errors, options.hold, seed, out.len());
        out.push(sequence);
        leftover.extend(missed);
    }
    while !leftover.is_empty() {
        leftover.sort_by_key(|s| s.error);
        let before = leftover.len();
        let (sequence, missed) = walk(w, &reach, leftover, options.hold, seed, out.len());
        out.push(sequence);
        // Every correct state is reachable from the start, so a walk that
        // steers for the first site makes it.
        assert!(missed.len() < before, "a walk made none of its errors");
        leftover = missed;
    }
    out
}

/// The id of the `n`-th sequence.
pub fn sequence_id(n: usize) -> String {
    format!("seq-{n:04}")
}

/// One walk from the start to an end that makes `errors` where it passes
/// their states; returns it and the errors it could not make.
fn walk(
    w: &Walkable,
    reach: &[Vec<bool>],
    mut pending: Vec<ErrorSite>,
    hold: (u32, u32),
    seed: u64,
    n: usize,
) -> (Sequence, Vec<ErrorSite>) {
    let sequence_seed = mix(seed, &sequence_id(n));
    let mut rng = Stream(sequence_seed);
    let mut segments = Vec::new();
    let mut missed = Vec::new();
    let mut cur = w.start;
    loop {
        // Steer for the first pending error made further ahead.
        let goal = pending
            .iter()
            .find(|p| p.made_in != cur && reach[cur][p.made_in])
            .map(|p| p.made_in);
        let next = match goal {
            Some(goal) => w.next[cur].iter().copied().find(|&s| reach[s][goal]),
            None => {
                let here = &w.next[cur];
                pending
                    .iter()
                    .find(|p| p.made_in == cur && here.contains(&p.then))
                    .map(|p| p.then)
                    .or_else(|| (!here.is_empty()).then(|| here[rng.below(here.len())]))
            }
        };
        let (mut here, rest): (Vec<ErrorSite>, Vec<ErrorSite>) =
            pending.into_iter().partition(|p| p.made_in == cur);
        pending = rest;
        // The error repaired forward into the next state goes last; the
        // others are undone back to this one.
        if let Some(k) = here.iter().position(|p| Some(p.then) == next) {
            let forward = here.remove(k);
            here.push(forward);
        }
        segments.push(Segment {
            state: cur,
            frames: rng.hold(hold),
        });
        for (k, site) in here.iter().enumerate() {
            segments.push(Segment {
                state: site.error,
                frames: rng.hold(hold),
            });
            let forward = k + 1 == here.len() && Some(site.then) == next;
            if !forward {
                segments.push(Segment {
                    state: cur,
                    frames: rng.hold(hold),
                });
            }
        }
        match next {
            Some(s) => cur = s,
            None => break,
        }
        // Those the walk has passed by are made by a later one.
        let (ahead, passed): (Vec<ErrorSite>, Vec<ErrorSite>) =
            pending.into_iter().partition(|p| reach[cur][p.made_in]);
        pending = ahead;
        missed.extend(passed);
    }
    missed.extend(pending);
    (
        Sequence {
            seed: sequence_seed,
            segments,
        },
        missed,
    )
}

#[derive(Serialize)]
struct Header<'a> {
    format: &'static str,
    build_id: &'a str,
    fps: u32,
}

#[derive(Serialize)]
struct Line<'a> {
    sequence: &'a str,
    seed: u64,
    segments: Vec<SegmentLine<'a>>,
}

#[derive(Serialize)]
struct SegmentLine<'a> {
    state: &'a str,
    class: usize,
    frames: u32,
}

/// Writes the header and one line per sequence; returns how many
/// sequences and frames.
pub fn write(
    g: &ExtendedGraph,
    sequences: &[Sequence],
    build_id: &str,
    out: &mut impl Write,
) -> std::io::Result<(usize, u64)> {
    let mut text = Vec::new();
    compact(
        &mut text,
        &Header {
            format: FORMAT,
            build_id,
            fps: FPS,
        },
    );
    text.push(b'\n');
    let mut frames = 0;
    for (n, s) in sequences.iter().enumerate() {
        let id = sequence_id(n);
        let line = Line {
            sequence: &id,
            seed: s.seed,
            segments: s
                .segments
                .iter()
                .map(|seg| SegmentLine {
                    state: &g.state(seg.state).id,
                    class: seg.state,
                    frames: seg.frames,
                })
                .collect(),
        };
        frames += s.segments.iter().map(|s| u64::from(s.frames)).sum::<u64>();
        compact(&mut text, &line);
        text.push(b'\n');
    }
    out.write_all(&text)?;
    Ok((sequences.len(), frames))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 0 -> 1 -> {2, 3} -> 4; errors 5 and 6 made in 0 (then 1), 7 in 2
    /// and 8 in 3 (then 4).
    fn diamond() -> Walkable {
        let site = |error, made_in, then| ErrorSite {
            error,
            made_in,
            then,
        };
        Walkable {
            start: 0,
            next: vec![
                vec![1],
                vec![2, 3],
                vec![4],
                vec![4],
                vec![],
                vec![],
                vec![],
                vec![],
                vec![],
            ],
            errors: vec![site(5, 0, 1), site(6, 0, 1), site(7, 2, 4), site(8, 3, 4)],
        }
    }

    fn states(s: &Sequence) -> Vec<usize> {
        s.segments.iter().map(|g| g.state).collect()
    }

    #[test]
    fn one_walk_makes_what_lies_on_its_path_and_another_the_rest() {
        let options = SequenceOptions {
            count: 1,
            hold: (4, 4),
        };
        let plan = plan(&diamond(), options, 7);
        // Both errors of 0: the one undone first, the other repaired
        // forward into 1; then towards 2 for error 7. Error 8 lies on the
        // other branch: an extra walk.
        let walks: Vec<Vec<usize>> = plan.iter().map(states).collect();
        assert_eq!(walks, [vec![0, 6, 0, 5, 1, 2, 7, 4], vec![0, 1, 3, 8, 4]]);
        assert!(plan.iter().flat_map(|s| &s.segments).all(|g| g.frames == 4));
        assert_ne!(plan[0].seed, plan[1].seed);
    }

    #[test]
    fn errors_are_dealt_among_the_walks_and_holds_stay_in_range() {
        let options = SequenceOptions {
            count: 2,
            hold: (3, 9),
        };
        let plan = plan(&diamond(), options, 7);
        let walks: Vec<Vec<usize>> = plan.iter().map(states).collect();
        assert_eq!(walks, [vec![0, 5, 1, 2, 7, 4], vec![0, 6, 1, 3, 8, 4]]);
        let holds: Vec<u32> = plan
            .iter()
            .flat_map(|s| &s.segments)
            .map(|g| g.frames)
            .collect();
        assert!(holds.iter().all(|h| (3..=9).contains(h)), "{holds:?}");
        assert!(
            holds.iter().any(|&h| h != holds[0]),
            "drawn, not fixed: {holds:?}"
        );
        assert_eq!(plan, super::plan(&diamond(), options, 7), "deterministic");
    }
}
