//! The order of the states on the confusion matrix's axes: correct states
//! first, in class order, then the error states grouped by the correct
//! state they were made in (groups in the order of those states).

use std::collections::BTreeSet;

use crate::eval::dataset::Dataset;

/// One class as the plots show it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotClass {
    /// The detector's class index.
    pub index: usize,
    /// What the axes show: the state id (`S3`, `E0`), or the index.
    pub id: String,
    /// The state name (CSV only); empty when unknown.
    pub name: String,
    /// An error state, and the correct class it was made in, when known.
    pub error: Option<Option<usize>>,
}

/// The classes in plot order.
#[derive(Debug, Clone, PartialEq)]
pub struct StateOrder {
    pub classes: Vec<PlotClass>,
}

impl StateOrder {
    /// Correct states by index, then errors grouped by the position of the
    /// correct state they were made in (by index within a group; an error
    /// whose state is unknown last).
    pub fn new(classes: Vec<PlotClass>) -> Self {
        let correct: Vec<usize> = {
            let mut c: Vec<usize> = classes
                .iter()
                .filter(|c| c.error.is_none())
                .map(|c| c.index)
                .collect();
            c.sort_unstable();
            c
        };
        let key = |c: &PlotClass| match c.error {
            None => (0, 0, c.index),
            Some(made_in) => {
                let group = made_in
                    .and_then(|m| correct.binary_search(&m).ok())
                    .unwrap_or(usize::MAX);
                (1, group, c.index)
            }
        };
        let mut classes = classes;
        classes.sort_by_key(key);
        StateOrder { classes }
    }

    /// Without tables: the classes of the dataset by index, ids = indices.
    pub fn of_dataset(dataset: &Dataset) -> Self {
        StateOrder::new(Vec::new()).with_dataset(dataset)
    }

    /// Appends, as correct states, the classes of the dataset the order
    /// lacks (a class index beyond the tables is refused before this).
    pub fn with_dataset(mut self, dataset: &Dataset) -> Self {
        let known: BTreeSet<usize> = self.classes.iter().map(|c| c.index).collect();
        let missing: BTreeSet<usize> = dataset
            .images
            .iter()
            .flat_map(|im| {
                let labels = im.labels.iter().map(|l| l.class);
                labels.chain(im.predictions.iter().map(|p| p.class))
            })
            .filter(|c| !known.contains(c))
            .collect();
        self.classes
            .extend(missing.into_iter().map(|index| PlotClass {
                index,
                id: index.to_string(),
                name: String::new(),
                error: None,
            }));
        self
    }

    pub fn len(&self) -> usize {
        self.classes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.classes.is_empty()
    }

    /// The position of a class on the axes.
    pub fn position(&self, class: usize) -> Option<usize> {
        self.classes.iter().position(|c| c.index == class)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn class(index: usize, error: Option<Option<usize>>) -> PlotClass {
        PlotClass {
            index,
            id: index.to_string(),
            name: String::new(),
            error,
        }
    }

    #[test]
    fn correct_states_first_then_errors_by_the_state_they_were_made_in() {
        let order = StateOrder::new(vec![
            class(0, None),
            class(1, Some(Some(2))),
            class(2, None),
            class(3, Some(Some(0))),
            class(4, Some(None)),
            class(5, Some(Some(2))),
            class(6, None),
        ]);
        let got: Vec<usize> = order.classes.iter().map(|c| c.index).collect();
        assert_eq!(got, [0, 2, 6, 3, 1, 5, 4]);
    }
}
