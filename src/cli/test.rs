//! `asmc test`: rule-pack snapshot tests.

use super::compile;
use super::exit_codes::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use asmc::packtest::{self, Outcome};
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct TestArgs {
    /// Directory of test fixtures (`.asm`, each with a `.snap` beside it)
    #[arg(default_value = "rules/tests")]
    dir: PathBuf,
    /// Show each difference in full, with the pending snapshot
    #[arg(long)]
    review: bool,
    /// Accept every pending snapshot (`.snap.new` → `.snap`)
    #[arg(long)]
    accept: bool,
    #[command(flatten)]
    sources: compile::SourceArgs,
}

pub fn run(args: TestArgs) -> u8 {
    let fixtures = match packtest::fixtures(&args.dir) {
        Ok(f) if !f.is_empty() => f,
        Ok(_) => {
            eprintln!(
                "error: no .asm test fixtures under `{}`",
                args.dir.display()
            );
            return EXIT_USAGE;
        }
        Err(e) => {
            eprintln!("error: cannot read `{}`: {e}", args.dir.display());
            return EXIT_USAGE;
        }
    };
    let (mut passed, mut failed) = (0, 0);
    for fixture in &fixtures {
        let result = match packtest::run(fixture, &args.sources.options()) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("error: {}: {e}", fixture.display());
                return EXIT_USAGE;
            }
        };
        let name = fixture.display();
        match &result.outcome {
            Outcome::Passed => {
                passed += 1;
                println!("ok      {name}");
                continue;
            }
            Outcome::Broken { message } => {
                failed += 1;
                println!("BROKEN  {name}\n{message}");
                continue;
            }
            Outcome::New { snapshot } => {
                println!("NEW     {name} (no snapshot yet)");
                if args.review {
                    println!("{snapshot}");
                }
            }
            Outcome::Changed { expected, actual } => {
                println!("CHANGED {name}");
                print!("{}", diff(expected, actual, args.review));
            }
        }
        if args.accept {
            match packtest::accept(fixture) {
                Ok(_) => {
                    passed += 1;
                    println!("        accepted");
                }
                Err(e) => {
                    eprintln!("error: cannot accept {name}: {e}");
                    return EXIT_USAGE;
                }
            }
        } else {
            failed += 1;
        }
    }
    println!("\n{passed} passed, {failed} failed");
    if failed > 0 && !args.accept {
        println!(
            "review with `asmc test {} --review`, accept with `asmc test {} --accept`",
            args.dir.display(),
            args.dir.display()
        );
    }
    if failed > 0 {
        EXIT_FAILED
    } else {
        EXIT_OK
    }
}

/// A line diff: lines only in the expected snapshot with `-`, only in the
/// new one with `+`; `full` keeps the unchanged lines too.
fn diff(expected: &str, actual: &str, full: bool) -> String {
    let a: Vec<&str> = expected.lines().collect();
    let b: Vec<&str> = actual.lines().collect();
    // Longest common subsequence table; snapshots are small.
    let mut lcs = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for i in (0..a.len()).rev() {
        for j in (0..b.len()).rev() {
            lcs[i][j] = if a[i] == b[j] {
                lcs[i + 1][j + 1] + 1
            } else {
                lcs[i + 1][j].max(lcs[i][j + 1])
            };
        }
    }
    let (mut i, mut j, mut out) = (0, 0, String::new());
    while i < a.len() || j < b.len() {
        if i < a.len() && j < b.len() && a[i] == b[j] {
            if full {
                out.push_str(&format!("          {}\n", a[i]));
            }
            i += 1;
            j += 1;
        } else if j < b.len() && (i == a.len() || lcs[i][j + 1] >= lcs[i + 1][j]) {
            out.push_str(&format!("        + {}\n", b[j]));
            j += 1;
        } else {
            out.push_str(&format!("        - {}\n", a[i]));
            i += 1;
        }
    }
    out
}
