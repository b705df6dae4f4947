//! Which steps wait for which, transitively, without a set of ancestors
//! per step (quadratic memory on a long `after` chain).
//!
//! The steps are covered by chains: sequences in which every step waits
//! (transitively) for the one before. A step's ancestors are then, per
//! chain, a prefix of it, so a step keeps only the last position it
//! reaches in each chain other than its own (in its own chain every earlier
//! step is an ancestor). A step that only extends its chain shares its
//! predecessor's table. Chains are built greedily in topological order, a
//! step extending the first chain whose tail it waits for, so a file of
//! parallel branches needs about as many chains as branches.

/// Per chain (ascending), the highest position an ancestor holds in it.
type Reach = Vec<(u32, u32)>;

pub struct Ancestry {
    /// (chain, position in the chain) of each step.
    place: Vec<(u32, u32)>,
    /// Index into `tables` of each step's reach.
    reach: Vec<u32>,
    tables: Vec<Reach>,
    /// Direct prerequisites, for walking the ancestors.
    after: Vec<Vec<usize>>,
}

impl Ancestry {
    /// `after[s]`: the steps `s` waits for directly; `order`: every step,
    /// each after all it waits for.
    pub fn new(after: Vec<Vec<usize>>, order: &[usize]) -> Ancestry {
        let n = after.len();
        let mut place = vec![(0u32, 0u32); n];
        let mut reach = vec![0u32; n];
        let mut tables: Vec<Reach> = Vec::new();
        // Position of the last step of each chain.
        let mut tails: Vec<u32> = Vec::new();
        for &s in order {
            let (chain, pos, table) = match after[s].as_slice() {
                // Extends the chain of its only prerequisite when that ends
                // there: the reach is the prerequisite's, shared.
                [p] if tails[place[*p].0 as usize] == place[*p].1 => {
                    (place[*p].0, place[*p].1 + 1, reach[*p])
                }
                preds => {
                    let mut all: Reach = Vec::new();
                    for &p in preds {
                        all.extend(tables[reach[p] as usize].iter().copied());
                        all.push(place[p]);
                    }
                    all.sort_unstable();
                    // Per chain keep the highest position: sorted ascending,
                    // the last entry of each chain.
                    let mut merged: Reach = Vec::with_capacity(all.len());
                    for e in all {
                        match merged.last_mut() {
                            Some(last) if last.0 == e.0 => *last = e,
                            _ => merged.push(e),
                        }
                    }
                    // The first chain whose last step this one waits for.
                    let extends = merged.iter().position(|&(c, pos)| tails[c as usize] == pos);
                    let (chain, pos) = match extends {
                        Some(k) => {
                            let (c, tail) = merged.remove(k);
                            (c, tail + 1)
                        }
                        None => {
                            tails.push(0);
                            ((tails.len() - 1) as u32, 0)
                        }
                    };
                    tables.push(merged);
                    (chain, pos, (tables.len() - 1) as u32)
                }
            };
            tails[chain as usize] = pos;
            place[s] = (chain, pos);
            reach[s] = table;
        }
        Ancestry {
            place,
            reach,
            tables,
            after,
        }
    }

    /// Whether `step` waits for `other`, directly or through other steps.
    pub fn waits_for(&self, step: usize, other: usize) -> bool {
        let (chain, pos) = self.place[other];
        let (own, own_pos) = self.place[step];
        if chain == own {
            return pos < own_pos;
        }
        let table = &self.tables[self.reach[step] as usize];
        match table.binary_search_by_key(&chain, |&(c, _)| c) {
            Ok(k) => pos <= table[k].1,
            Err(_) => false,
        }
    }

    /// Either waits for the other, or they are one step.
    pub fn ordered(&self, a: usize, b: usize) -> bool {
        a == b || self.waits_for(a, b) || self.waits_for(b, a)
    }

    /// `step` and every step it waits for, ascending.
    pub fn with_ancestors(&self, step: usize) -> Vec<usize> {
        let mut seen = vec![false; self.after.len()];
        let mut stack = vec![step];
        seen[step] = true;
        let mut out = Vec::new();
        while let Some(s) = stack.pop() {
            out.push(s);
            for &p in &self.after[s] {
                if !seen[p] {
                    seen[p] = true;
                    stack.push(p);
                }
            }
        }
        out.sort_unstable();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::sampling::SplitMix64;
    use std::collections::BTreeSet;

    /// Ancestor sets the slow way.
    fn brute(after: &[Vec<usize>]) -> Vec<BTreeSet<usize>> {
        let mut out: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); after.len()];
        for s in 0..after.len() {
            for &p in &after[s] {
                let inherited = out[p].clone();
                out[s].insert(p);
                out[s].extend(inherited);
            }
        }
        out
    }

    fn check(after: Vec<Vec<usize>>) {
        let want = brute(&after);
        let order: Vec<usize> = (0..after.len()).collect();
        let a = Ancestry::new(after, &order);
        for s in 0..want.len() {
            for o in 0..want.len() {
                assert_eq!(
                    a.waits_for(s, o),
                    want[s].contains(&o),
                    "{s} waits for {o}?"
                );
            }
            let mut with: Vec<usize> = want[s].iter().copied().collect();
            with.push(s);
            with.sort_unstable();
            assert_eq!(a.with_ancestors(s), with);
        }
    }

    #[test]
    fn random_dags_match_the_sets() {
        let mut rng = SplitMix64::new(7);
        for n in [1, 2, 5, 20, 60] {
            for density in [0, 1, 3] {
                let after = (0..n)
                    .map(|s| {
                        let mut preds: Vec<usize> = (0..density)
                            .filter(|_| s > 0)
                            .map(|_| (rng.next_u64() % s as u64) as usize)
                            .collect();
                        preds.sort_unstable();
                        preds.dedup();
                        preds
                    })
                    .collect();
                check(after);
            }
        }
    }

    #[test]
    fn chains_diamonds_and_parallel_steps() {
        let path: Vec<Vec<usize>> = (0..50)
            .map(|s| (s > 0).then(|| s - 1).into_iter().collect())
            .collect();
        check(path);
        check(vec![
            vec![],
            vec![0],
            vec![0],
            vec![1, 2],
            vec![3],
            vec![3],
            vec![4, 5],
        ]);
        check(vec![vec![]; 10]);
        // A wide layer, then a long chain after all of it.
        let mut wide: Vec<Vec<usize>> = vec![vec![]; 20];
        wide.push((0..20).collect());
        for s in 21..60 {
            wide.push(vec![s - 1]);
        }
        check(wide);
    }

    #[test]
    fn a_long_chain_shares_one_table() {
        let n = 10_000;
        let after: Vec<Vec<usize>> = (0..n)
            .map(|s| (s > 0).then(|| s - 1).into_iter().collect())
            .collect();
        let order: Vec<usize> = (0..n).collect();
        let a = Ancestry::new(after, &order);
        assert_eq!(a.tables.len(), 1);
        assert!(a.waits_for(n - 1, 0));
        assert!(!a.waits_for(0, n - 1));
    }
}
