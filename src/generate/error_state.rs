//! An error state while it is being generated: its configuration and its
//! causes, the first the one that made it.

use crate::graph::config::Configuration;
use crate::graph::StateCause;

pub(super) struct ErrorState {
    pub config: Configuration,
    pub causes: Vec<StateCause>,
}
