//! `asmc import industreal`: IndustReal's annotated recordings as real
//! images of a build's states.

use super::exit_codes::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use asmc::import::industreal::{self, recordings, Summary};
use asmc::import::{real_layout, ImportError};
use asmc::runtime::tables::{RuntimeTables, TablesError};
use clap::{Args, Subcommand};
use std::path::PathBuf;

#[derive(Args)]
pub struct ImportArgs {
    #[command(subcommand)]
    source: ImportSource,
}

#[derive(Subcommand)]
enum ImportSource {
    /// IndustReal's recordings (train/, val/, test/, one folder per
    /// recording with rgb/ frames and OD_labels.json) as real images of the
    /// toy car's states, its split kept
    #[command(
        long_about = "IndustReal's recordings as real images of a build's states, in \
the layout `asmc-train --real` and `asmc eval --real` read (docs/formats.md#real-images).\n\n\
RECORDINGS_DIR holds train/, val/ and test/ (any may be absent), one folder per recording, as \
IndustReal's ASD script create_dataset_real.py reads them: rgb/*.jpg frames and OD_labels.json, \
the COCO file of the recording's assembly-state boxes.\n\n\
Each box's category is an 11-bit IndustReal state code, one bit per component (by its name, or by \
its id in IndustReal's class table 1-22). The code is read as a presence vector: it maps to the \
first correct state of the build, in class order, with exactly those parts. The toy car \
(examples/toy_car) declares its 11 parts in IndustReal's order, so all 22 codes map; a build \
with another number of parts is refused, and one with other parts than the toy car's is warned about.\n\n\
Left out and counted: frames without boxes (IndustReal's background), frames with a box of \
IndustReal's error class (error_state, id 23: it says only that something is wrong, not which \
error state), of a code that matches no correct state, of an unknown category, of two states, or \
with a box outside the image. stderr lists the frames per split and class, every code with its \
state and box count, and the skipped frames by reason; OUT/import.json records the same.\n\n\
The images keep their split and are named RECORDING_FRAME (hard links where OUT is on the same \
file system as the recordings, else copies); labels use the build's class indices, and \
data.yaml names each index's state id. OUT must be new, empty or a previous import, which is \
replaced whole.",
        after_help = "Examples:\n  \
asmc build examples/toy_car/toy_car.asm -o build/toy_car\n  \
asmc import industreal ~/data/IndustReal/recordings --build build/toy_car -o build/industreal\n  \
asmc-train --build build/toy_car --real build/industreal --out runs/toy_car\n\n\
Exit status: 0 imported, 1 the recordings or the build do not fit (nothing written), 2 usage or I/O failure."
    )]
    Industreal(IndustrealArgs),
}

#[derive(Args)]
struct IndustrealArgs {
    /// IndustReal's recordings folder (holding train/, val/, test/)
    #[arg(value_name = "RECORDINGS_DIR")]
    recordings: PathBuf,
    /// The build folder of `asmc build` (its runtime.json gives the states
    /// and their parts)
    #[arg(long, value_name = "DIR")]
    build: PathBuf,
    /// Output folder: images/SPLIT, labels/SPLIT, data.yaml, import.json
    #[arg(short, long, value_name = "DIR")]
    out: PathBuf,
}

pub fn run(args: ImportArgs) -> u8 {
    match args.source {
        ImportSource::Industreal(a) => import_industreal(&a),
    }
}

fn fail(e: &ImportError) -> u8 {
    eprintln!("error: {e}");
    if e.is_io() {
        EXIT_USAGE
    } else {
        EXIT_FAILED
    }
}

fn import_industreal(a: &IndustrealArgs) -> u8 {
    let tables_path = a.build.join("runtime.json");
    let tables = match RuntimeTables::load(&tables_path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: {e}");
            eprintln!(
                "help: --build names the folder `asmc build FILE -o DIR` wrote, e.g. \
                 `asmc build examples/toy_car/toy_car.asm -o build/toy_car`"
            );
            return match e {
                TablesError::Io { .. } => EXIT_USAGE,
                _ => EXIT_FAILED,
            };
        }
    };
    let imported = recordings::read_recordings(&a.recordings)
        .and_then(|recs| industreal::import(&recs, &tables));
    if imported.is_ok() {
        if let Some(note) = industreal::codes::parts_note(&tables) {
            eprintln!("warning: {note}");
        }
    }
    let import = match imported {
        Ok(i) => i,
        Err(e) => return fail(&e),
    };
    if import.images.is_empty() {
        print_summary(&import.summary, &tables);
        eprintln!(
            "error: no frame of `{}` could be imported (see the counts above); nothing written",
            a.recordings.display()
        );
        return EXIT_FAILED;
    }
    let written = match real_layout::write(
        &a.out,
        &import.images,
        &tables,
        "industreal",
        &import.summary,
    ) {
        Ok(w) => w,
        Err(e) => return fail(&e),
    };
    print_summary(&import.summary, &tables);
    eprintln!(
        "wrote {} images ({} hard-linked, {} copied) and their labels -> {}",
        import.images.len(),
        written.linked,
        written.copied,
        a.out.display()
    );
    EXIT_OK
}

/// The import's counts on stderr: what was imported, per split and class,
/// how every code mapped, and what was left out and why.
fn print_summary(s: &Summary, tables: &RuntimeTables) {
    let total: usize = s.frames.values().sum();
    let splits: Vec<String> = recordings::SPLITS
        .iter()
        .filter_map(|split| s.frames.get(split).map(|n| format!("{split} {n}")))
        .collect();
    if splits.is_empty() {
        eprintln!("imported {total} frames");
    } else {
        eprintln!("imported {total} frames ({})", splits.join(", "));
    }
    for (&class, n) in &s.classes {
        eprintln!(
            "  class {class:<3} {:<6} {n} frames",
            tables.classes[class].state
        );
    }
    eprintln!("codes:");
    for c in &s.codes {
        let to = match (&c.state, c.class) {
            (Some(state), Some(class)) => format!("{state} (class {class})"),
            _ if c.code == industreal::codes::ERROR_NAME => {
                "IndustReal's error class: no state, not imported".to_string()
            }
            _ => "no correct state with these parts: not imported".to_string(),
        };
        let same = match c.same_parts.len() {
            0 => String::new(),
            n => format!("; {n} other states have these parts (import.json lists them)"),
        };
        eprintln!("  {:<11} {:>6} boxes -> {to}{same}", c.code, c.boxes);
    }
    for (id, n) in &s.unknown_categories {
        eprintln!(
            "  category {id} {n:>3} boxes -> neither a state code nor the error class: not imported"
        );
    }
    let skipped: usize = s.skipped.values().sum();
    eprintln!("skipped {skipped} frames");
    for (why, n) in &s.skipped {
        eprintln!("  {n:>6}  {}", why.describe());
    }
    if s.missing_frames > 0 {
        eprintln!(
            "warning: {} entries of OD_labels.json have no frame in rgb/ (not imported)",
            s.missing_frames
        );
    }
}
