//! `asmc eval --unmodelled NOVEL --model M --tables T --images KNOWN
//! --labels L`: how often the embedding flags images of known states (false
//! alarms) and of states the model never saw (the point of it).

use super::compile::Bar;
use super::exit_codes::{EXIT_FAILED, EXIT_OK};
use asmc::project::Progress;
use asmc::runtime::novelty_check::{check_novelty, NoveltyCheck};
use asmc::runtime::tables::RuntimeTables;

/// Runs the check and prints its report; the exit code.
pub fn run(req: &NoveltyCheck, tables: &RuntimeTables, json: bool) -> u8 {
    let mut bar = Bar::on_terminal("images");
    bar.begin("judging known and novel images");
    let result = check_novelty(req, &mut |done, total| bar.advance(done, total));
    bar.end();
    match result {
        Ok(report) => {
            for note in &report.notes {
                eprintln!("warning: {note}");
            }
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&report)
                        .unwrap_or_else(|e| unreachable!("the report serialises: {e}"))
                );
            } else {
                print!("{}", report.to_text(tables));
            }
            EXIT_OK
        }
        Err(e) => {
            eprintln!("error: {e}");
            EXIT_FAILED
        }
    }
}
