//! The state machine over the extended graph: per frame it takes the
//! strongest detection, confirms a state by majority vote, and classifies
//! each change of confirmed state (docs/formats.md#asmc-run-events).
//!
//! Classification of a change `from → to`:
//! * `to` is the error state a chained error `from` was made on (its
//!   `return_to`) → `partly_repaired`, with the cause and repair of the
//!   error left;
//! * any other error state `to` → `error`, with its cause and repair (an
//!   error made on an error too);
//! * `from` is an error and `to` is the `return_to` or `then` of it or of
//!   an error of its chain → `repaired`; any other correct `to` is judged
//!   as if leaving the correct state the chain started from;
//! * `to` is a valid successor → `progress`; reachable further ahead → `skip`;
//!   `from` reachable from `to` → `back`; on a parallel branch (neither),
//!   more parts mounted counts as `skip`, fewer or as many as `back`;
//! * a full window without a confident detection → `unknown` once; the
//!   confirmed state stays, because the assembly has not changed when the
//!   camera merely looks away;
//! * with a model that has an embedding ([`super::novelty`]), a detection
//!   far from its class votes for no class but for "unmodelled"; when that
//!   wins the window → `unmodelled` once, with the nearest known states,
//!   and the confirmed state stays (nothing known was reached). The next
//!   known winner is classified as usual, and the confirmed state itself
//!   winning again is `repaired` (the unmodelled change was undone).

use super::events::{Detected, Event, EventKind, FrameRecord, NearState};
use super::novelty::Novelty;
use super::tables::RuntimeTables;
use super::vote::{SlidingVote, VoteOutcome};
use std::sync::Arc;

/// The tracker of one stream.
#[derive(Debug, Clone)]
pub struct Tracker {
    tables: Arc<RuntimeTables>,
    /// `reach[a][b]`: correct class `b` is reachable from `a` along `next`.
    reach: Arc<Vec<Vec<bool>>>,
    vote: SlidingVote,
    confirmed: usize,
    lost: bool,
    /// An `unmodelled` event was the last one.
    unmodelled: bool,
    /// The nearest known states of the last frame judged far.
    last_far: Vec<(usize, f32)>,
    frame: u64,
}

/// The transitive closure of `next` over all classes (error classes have
/// no successors, so their rows stay empty).
fn reachability(tables: &RuntimeTables) -> Vec<Vec<bool>> {
    let n = tables.num_classes();
    let mut reach = vec![vec![false; n]; n];
    for (start, row) in reach.iter_mut().enumerate() {
        let mut stack: Vec<usize> = tables.classes[start].next.clone();
        while let Some(c) = stack.pop() {
            if !row[c] {
                row[c] = true;
                stack.extend(tables.classes[c].next.iter().copied());
            }
        }
    }
    reach
}

impl Tracker {
    /// A tracker at the tables' start state with the tables' vote settings,
    /// optionally overridden.
    pub fn new(
        tables: Arc<RuntimeTables>,
        window: Option<usize>,
        min_agreement: Option<f64>,
    ) -> Self {
        let vote = SlidingVote::new(
            window.unwrap_or(tables.vote.window),
            min_agreement.unwrap_or(tables.vote.min_agreement),
            // One more than the classes: the frames far from their class.
            tables.num_classes() + 1,
        );
        Tracker {
            reach: Arc::new(reachability(&tables)),
            confirmed: tables.start,
            tables,
            vote,
            lost: false,
            unmodelled: false,
            last_far: Vec::new(),
            frame: 0,
        }
    }

    /// The tables this tracker follows.
    pub fn tables(&self) -> &RuntimeTables {
        &self.tables
    }

    /// The confirmed class index.
    pub fn confirmed(&self) -> usize {
        self.confirmed
    }

    /// True after an `unknown` event until a state is confirmed again.
    pub fn is_lost(&self) -> bool {
        self.lost
    }

    /// True after an `unmodelled` event until a known state wins again.
    pub fn is_unmodelled(&self) -> bool {
        self.unmodelled
    }

    /// Frames seen so far.
    pub fn frames_seen(&self) -> u64 {
        self.frame
    }

    /// The confirmed state one-hot over the classes: the previous-state
    /// input of a state-aware model.
    pub fn prev_state_one_hot(&self) -> Vec<f32> {
        let mut v = vec![0.0; self.tables.num_classes()];
        v[self.confirmed] = 1.0;
        v
    }

    /// Feeds the strongest detection of the next frame (class, score) and
    /// returns that frame's record.
    pub fn step(&mut self, detection: Option<(usize, f32)>, t_ms: f64) -> FrameRecord {
        self.step_judged(detection, None, t_ms)
    }

    /// As [`step`](Tracker::step), with how far the frame's embedding is
    /// from the detected class (a model with an embedding output).
    pub fn step_judged(
        &mut self,
        detection: Option<(usize, f32)>,
        novelty: Option<Novelty>,
        t_ms: f64,
    ) -> FrameRecord {
        let detection = detection.filter(|&(c, _)| c < self.tables.num_classes());
        let novelty = novelty.filter(|_| detection.is_some());
        let far = novelty.as_ref().is_some_and(|n| n.far);
        if let Some(n) = novelty.as_ref().filter(|n| n.far) {
            self.last_far.clone_from(&n.nearest);
        }
        let unmodelled = self.tables.num_classes();
        let frame = self.frame;
        self.frame += 1;
        let vote = detection.map(|(c, _)| if far { unmodelled } else { c });
        let event = match self.vote.push(vote) {
            VoteOutcome::Winner(c) if c == unmodelled => {
                self.lost = false;
                (!std::mem::replace(&mut self.unmodelled, true)).then(|| self.unmodelled_event())
            }
            VoteOutcome::Winner(c) if c != self.confirmed => {
                let from = self.confirmed;
                self.confirmed = c;
                self.lost = false;
                self.unmodelled = false;
                Some(self.classify(from, c))
            }
            VoteOutcome::Winner(c) => {
                self.lost = false;
                std::mem::take(&mut self.unmodelled).then(|| self.undone(c))
            }
            VoteOutcome::NoState if !self.lost => {
                self.lost = true;
                Some(Event {
                    event: EventKind::Unknown,
                    from: Some(self.state_id(self.confirmed)),
                    ..blank_event(EventKind::Unknown)
                })
            }
            VoteOutcome::NoState | VoteOutcome::Undecided => None,
        };
        FrameRecord {
            frame,
            t_ms,
            detected: detection.map(|(class, conf)| Detected {
                class,
                state: self.state_id(class),
                conf,
                distance: novelty.as_ref().and_then(|n| n.distance),
                far,
            }),
            confirmed: self.state_id(self.confirmed),
            event,
        }
    }

    fn unmodelled_event(&self) -> Event {
        let classes = &self.tables.classes;
        let nearest = self
            .last_far
            .iter()
            .map(|&(c, _)| format!("{} ({})", classes[c].name, classes[c].state))
            .collect::<Vec<_>>()
            .join(", ");
        Event {
            from: Some(self.state_id(self.confirmed)),
            message: Some(format!(
                "This looks like no state I know; the nearest known: {nearest}. Compare the assembly with the instructions."
            )),
            looks_like: Some(
                self.last_far
                    .iter()
                    .map(|&(c, distance)| NearState {
                        state: self.state_id(c),
                        distance,
                    })
                    .collect(),
            ),
            ..blank_event(EventKind::Unmodelled)
        }
    }

    /// The confirmed state `c` won again after an `unmodelled` event.
    fn undone(&self, c: usize) -> Event {
        if self.tables.classes[c].is_error() {
            return self.classify(c, c);
        }
        Event {
            from: Some(self.state_id(c)),
            to: Some(self.state_id(c)),
            ..blank_event(EventKind::Repaired)
        }
    }

    fn state_id(&self, class: usize) -> String {
        self.tables.classes[class].state.clone()
    }

    fn classify(&self, from: usize, to: usize) -> Event {
        let classes = &self.tables.classes;
        let target = &classes[to];
        let base = Event {
            from: Some(self.state_id(from)),
            to: Some(self.state_id(to)),
            ..blank_event(EventKind::Progress)
        };
        if target.is_error() {
            let cause = target.cause.as_ref();
            let partly = classes[from].is_error() && classes[from].return_to == Some(to);
            return Event {
                event: if partly {
                    EventKind::PartlyRepaired
                } else {
                    EventKind::Error
                },
                state: Some(target.state.clone()),
                rule: cause.map(|c| c.rule.clone()),
                category: cause.map(|c| c.category.clone()),
                message: Some(target.error_message()),
                repair: Some(target.repair_steps()),
                ..base
            };
        }
        let mut from = from;
        // Up the chain of errors to the correct state it started from.
        while classes[from].is_error() {
            let source = &classes[from];
            if source.return_to == Some(to) || source.then == Some(to) {
                return Event {
                    event: EventKind::Repaired,
                    ..base
                };
            }
            match source.return_to {
                Some(back) => from = back,
                None => break,
            }
        }
        let kind = if classes[from].next.contains(&to) {
            EventKind::Progress
        } else if self.reach[from][to] {
            EventKind::Skip
        } else if self.reach[to][from] || to == from {
            EventKind::Back
        } else {
            let mounted = |c: usize| classes[c].present.iter().filter(|&&p| p != 0).count();
            if mounted(to) > mounted(from) {
                EventKind::Skip
            } else {
                EventKind::Back
            }
        };
        Event {
            event: kind,
            ..base
        }
    }
}

fn blank_event(kind: EventKind) -> Event {
    Event {
        event: kind,
        from: None,
        to: None,
        state: None,
        rule: None,
        category: None,
        message: None,
        repair: None,
        looks_like: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// S0 → S1 → S2 → S3 with S0 → S4 → S3 as a parallel branch; E0 is an
    /// error of the step S0 → S1.
    fn tables() -> Arc<RuntimeTables> {
        let text = r#"{
          "format": "asmc-runtime/1", "assembly": "t", "parts": ["a", "b", "c"],
          "classes": [
            { "index": 0, "state": "S0", "kind": "correct", "name": "start", "present": [1,0,0], "next": [1, 4], "errors": [5], "repair": null },
            { "index": 1, "state": "S1", "kind": "correct", "name": "b", "present": [1,1,0], "next": [2], "errors": [], "repair": null },
            { "index": 2, "state": "S2", "kind": "correct", "name": "c", "present": [1,1,1], "next": [3], "errors": [], "repair": null },
            { "index": 3, "state": "S3", "kind": "correct", "name": "done", "present": [1,1,1], "next": [], "errors": [], "repair": null },
            { "index": 4, "state": "S4", "kind": "correct", "name": "c first", "present": [1,0,1], "next": [3], "errors": [], "repair": null },
            { "index": 5, "state": "E0", "kind": "error", "name": "wrong(b)", "present": [1,1,0],
              "return_to": 0, "then": 1,
              "cause": { "rule": "std.wrong_location", "category": "execution", "step": "b", "part": "b",
                         "site": "a.x", "expected": "a.y", "message": "b on a.x instead of a.y" },
              "repair": ["take b off a.x", "mount b on a.y"] }
          ],
          "start": 0, "prev_state_encoding": "one_hot",
          "vote": { "window": 1, "min_agreement": 1.0 }, "input": { "width": 8, "height": 8 }
        }"#;
        Arc::new(RuntimeTables::from_json(text).expect("valid"))
    }

    fn walk(path: &[Option<usize>]) -> Vec<Option<EventKind>> {
        let mut t = Tracker::new(tables(), None, None);
        path.iter()
            .map(|&c| t.step(c.map(|c| (c, 0.9)), 0.0).event.map(|e| e.event))
            .collect()
    }

    #[test]
    fn classifies_changes() {
        use EventKind::*;
        assert_eq!(
            walk(&[Some(0), Some(1), Some(2), Some(1), Some(3)]),
            vec![None, Some(Progress), Some(Progress), Some(Back), Some(Skip)]
        );
        assert_eq!(
            walk(&[Some(5), Some(0), Some(5), Some(1), Some(5), Some(2)]),
            vec![
                Some(Error),
                Some(Repaired),
                Some(Error),
                Some(Repaired),
                Some(Error),
                Some(Skip)
            ]
        );
        // S1 and S4 are parallel: S1 → S4 has as many parts mounted → back.
        assert_eq!(walk(&[Some(1), Some(4)]), vec![Some(Progress), Some(Back)]);
        assert_eq!(walk(&[Some(4), Some(2)]), vec![Some(Progress), Some(Skip)]);
    }

    /// S0 → S1 → S2; E0 (class 3) is an error of the step S0 → S1, and E1
    /// (class 4) an error of the step S1 → S2 made on E0: a chain.
    fn chained_tables() -> Arc<RuntimeTables> {
        let cause = |step: &str, message: &str, repair: &str| {
            format!(
                r#"{{ "rule": "std.wrong_location", "category": "execution", "step": "{step}", "part": "p", "message": "{message}", "repair": "{repair}" }}"#
            )
        };
        let text = format!(
            r#"{{
          "format": "asmc-runtime/1", "assembly": "t", "parts": ["a", "b", "c"],
          "classes": [
            {{ "index": 0, "state": "S0", "kind": "correct", "name": "start", "present": [1,0,0], "next": [1], "errors": [3], "repair": null }},
            {{ "index": 1, "state": "S1", "kind": "correct", "name": "b", "present": [1,1,0], "next": [2], "errors": [], "repair": null }},
            {{ "index": 2, "state": "S2", "kind": "correct", "name": "c", "present": [1,1,1], "next": [], "errors": [], "repair": null }},
            {{ "index": 3, "state": "E0", "kind": "error", "name": "wrong(b)", "present": [1,1,0], "errors": [4],
              "return_to": 0, "then": 1, "cause": {}, "repair": ["move b"] }},
            {{ "index": 4, "state": "E1", "kind": "error", "name": "wrong(b) + wrong(c)", "present": [1,1,1],
              "return_to": 3, "then": 2, "cause": {}, "repair": ["move c"] }}
          ],
          "start": 0, "prev_state_encoding": "one_hot",
          "vote": {{ "window": 1, "min_agreement": 1.0 }}, "input": {{ "width": 8, "height": 8 }}
        }}"#,
            cause("b", "b is wrong", "move b"),
            cause("c", "c is wrong", "move c"),
        );
        Arc::new(RuntimeTables::from_json(&text).expect("valid"))
    }

    fn events(tables: Arc<RuntimeTables>, path: &[usize]) -> Vec<Event> {
        let mut t = Tracker::new(tables, None, None);
        path.iter()
            .map(|&c| t.step(Some((c, 0.9)), 0.0).event.expect("a change"))
            .collect()
    }

    #[test]
    fn a_chained_error_is_an_error_and_undoing_it_a_partial_repair() {
        use EventKind::*;
        let kinds = |path: &[usize]| -> Vec<EventKind> {
            events(chained_tables(), path)
                .into_iter()
                .map(|e| e.event)
                .collect()
        };
        let seen = events(chained_tables(), &[3, 4, 3, 0]);
        // The error made on the error: its own message and repair.
        assert_eq!(seen[1].event, Error);
        assert_eq!(
            (seen[1].state.as_deref(), seen[1].message.as_deref()),
            (Some("E1"), Some("c is wrong"))
        );
        assert_eq!(seen[1].repair, Some(vec!["move c".to_string()]));
        // Undone to E0: one mistake is left, and the event says which.
        assert_eq!(seen[2].event, PartlyRepaired);
        assert_eq!(
            (seen[2].from.as_deref(), seen[2].to.as_deref()),
            (Some("E1"), Some("E0"))
        );
        assert_eq!(
            (seen[2].state.as_deref(), seen[2].message.as_deref()),
            (Some("E0"), Some("b is wrong"))
        );
        assert_eq!(seen[2].repair, Some(vec!["move b".to_string()]));
        assert_eq!(seen[3].event, Repaired);
        // Both repaired at once, back to where the chain started, to where
        // its first step should have led, or to where the whole chain
        // should have led.
        assert_eq!(kinds(&[3, 4, 0]), [Error, Error, Repaired]);
        assert_eq!(kinds(&[3, 4, 1]), [Error, Error, Repaired]);
        assert_eq!(kinds(&[3, 4, 2]), [Error, Error, Repaired]);
        // Seen straight from the start, the chained error is still undone
        // to E0 in part; reaching E0 from a correct state is an error.
        assert_eq!(kinds(&[4, 3]), [Error, PartlyRepaired]);
        assert_eq!(kinds(&[1, 3]), [Progress, Error]);
    }

    #[test]
    fn a_chain_that_returns_forward_is_refused() {
        let text = chained_tables()
            .to_json()
            .replace("\"return_to\": 3", "\"return_to\": 4");
        let err = RuntimeTables::from_json(&text).unwrap_err().to_string();
        assert!(
            err.contains("returns to error class 4, which does not come before it"),
            "{err}"
        );
    }

    #[test]
    fn unknown_is_reported_once_and_keeps_the_state() {
        let mut t = Tracker::new(tables(), None, None);
        t.step(Some((1, 0.9)), 0.0);
        let r = t.step(None, 1.0);
        assert_eq!(r.event.as_ref().map(|e| e.event), Some(EventKind::Unknown));
        assert_eq!(r.confirmed, "S1");
        assert!(t.is_lost());
        assert!(t.step(None, 2.0).event.is_none());
        assert!(t.step(Some((1, 0.8)), 3.0).event.is_none());
        assert!(!t.is_lost());
    }

    #[test]
    fn error_events_carry_cause_and_repair() {
        let mut t = Tracker::new(tables(), None, None);
        let r = t.step(Some((5, 0.7)), 0.0);
        let e = r.event.expect("error event");
        assert_eq!(e.state.as_deref(), Some("E0"));
        assert_eq!(e.category.as_deref(), Some("execution"));
        assert_eq!(e.message.as_deref(), Some("b on a.x instead of a.y"));
        assert_eq!(
            e.repair,
            Some(vec![
                "take b off a.x".to_string(),
                "mount b on a.y".to_string()
            ])
        );
        assert_eq!(t.prev_state_one_hot(), vec![0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn the_vote_delays_confirmation() {
        let mut t = Tracker::new(tables(), Some(3), Some(0.6));
        assert!(t.step(Some((1, 0.9)), 0.0).event.is_none());
        assert_eq!(t.confirmed(), 0);
        let r = t.step(Some((1, 0.9)), 0.0);
        assert_eq!(r.event.map(|e| e.event), Some(EventKind::Progress));
        assert_eq!(t.confirmed(), 1);
    }

    fn far(nearest: &[(usize, f32)]) -> Option<Novelty> {
        Some(Novelty {
            distance: Some(0.5),
            far: true,
            nearest: nearest.to_vec(),
        })
    }

    #[test]
    fn far_detections_confirm_unmodelled_once_and_keep_the_state() {
        let mut t = Tracker::new(tables(), Some(3), Some(0.6));
        for _ in 0..3 {
            t.step(Some((1, 0.9)), 0.0);
        }
        let looks = [(2, 0.4), (3, 0.5)];
        // One far frame of three is not yet a majority.
        let r = t.step_judged(Some((2, 0.8)), far(&looks), 1.0);
        assert!(r.event.is_none());
        let d = r.detected.expect("detected");
        assert!(d.far);
        assert_eq!((d.state.as_str(), d.distance), ("S2", Some(0.5)));
        let r = t.step_judged(Some((2, 0.8)), far(&looks), 2.0);
        let e = r.event.expect("the second far frame wins the window");
        assert_eq!(e.event, EventKind::Unmodelled);
        assert_eq!(e.from.as_deref(), Some("S1"));
        assert_eq!(e.to, None);
        let near: Vec<(&str, f32)> = e
            .looks_like
            .iter()
            .flatten()
            .map(|n| (n.state.as_str(), n.distance))
            .collect();
        assert_eq!(near, vec![("S2", 0.4), ("S3", 0.5)]);
        let message = e.message.expect("message");
        assert!(message.contains("c (S2), done (S3)"), "{message}");
        assert_eq!(r.confirmed, "S1", "no known state was reached");
        assert!(t.is_unmodelled());
        assert!(t
            .step_judged(Some((2, 0.8)), far(&looks), 3.0)
            .event
            .is_none());
        // The user undoes it: S1 wins the window again.
        assert!(t.step(Some((1, 0.9)), 4.0).event.is_none());
        let e = t.step(Some((1, 0.9)), 5.0).event.expect("undone");
        assert_eq!(e.event, EventKind::Repaired);
        assert_eq!(
            (e.from.as_deref(), e.to.as_deref()),
            (Some("S1"), Some("S1"))
        );
        assert!(!t.is_unmodelled());
    }

    #[test]
    fn near_detections_vote_for_their_class_and_a_known_state_after_unmodelled_is_classified() {
        let mut t = Tracker::new(tables(), None, None);
        let near = Some(Novelty {
            distance: Some(0.01),
            far: false,
            nearest: vec![(1, 0.01)],
        });
        let r = t.step_judged(Some((1, 0.9)), near, 0.0);
        assert_eq!(r.event.map(|e| e.event), Some(EventKind::Progress));
        let e = t.step_judged(Some((2, 0.9)), far(&[(2, 0.3)]), 1.0).event;
        assert_eq!(e.map(|e| e.event), Some(EventKind::Unmodelled));
        let e = t.step(Some((2, 0.9)), 2.0).event.expect("S2 confirmed");
        assert_eq!(e.event, EventKind::Progress);
        assert_eq!(t.confirmed(), 2);
        // Without a detection the judgement is ignored.
        assert!(t
            .step_judged(None, far(&[(0, 0.9)]), 3.0)
            .detected
            .is_none());
    }
}
