//! The command line: argument parsing and the commands. Everything printed
//! is printed here; the library stages only return values and diagnostics.

mod build;
mod check;
mod compile;
mod completions;
mod detector_args;
mod eval;
mod eval_sequences;
mod eval_unmodelled;
mod exit_codes;
mod explain;
mod export;
mod files;
mod format;
mod import;
mod lsp;
mod preview;
mod run;
mod serve;
mod test;
mod visibility;

use clap::{CommandFactory, Parser, Subcommand};
use std::process::ExitCode;

use exit_codes::{EXIT_OK, EXIT_USAGE};

#[derive(Parser)]
#[command(
    name = "asmc",
    version,
    about = "Compiler and runtime for error-aware AR assembly instructions",
    long_about = "asmc compiles assembly procedures written in .asm (parts, mounting points, \
steps) and error rules written in .rules into the extended assembly graph of correct and \
error states, render jobs, a dataset config and runtime tables.\n\n\
Start with `asmc check examples/drawer/drawer.asm`; `asmc explain CODE` explains any \
diagnostic code.",
    after_help = "Exit status: 0 success, 1 errors found (or warnings under --deny warnings), 2 usage or I/O failure."
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parse, resolve and validate .asm and .rules files
    Check(check::CheckArgs),
    /// Format .asm and .rules files canonically (comments are kept)
    Fmt(format::FmtArgs),
    /// Print the long explanation of a diagnostic code
    Explain(explain::ExplainArgs),
    /// Language server for editors (LSP over stdin/stdout): diagnostics as
    /// you type, hover, go to definition, references, completion, outline,
    /// formatting, quick fixes
    Lsp(lsp::LspArgs),
    /// Compile an assembly: graph.json, graph.dot and the other artifacts
    Build(build::BuildArgs),
    /// Print the extended graph (DOT, Mermaid or JSON)
    Graph(build::GraphArgs),
    /// Thumbnails of every state and an HTML report of the graph
    Preview(preview::PreviewArgs),
    /// Run rule-pack snapshot tests
    Test(test::TestArgs),
    /// mAP50 and mAP50-95 of YOLO predictions (COCO or YOLO convention)
    Eval(eval::EvalArgs),
    /// A rendered dataset in another format: COCO detection JSON
    Export(export::ExportArgs),
    /// Another dataset's annotated real images as real images of a build's
    /// states (IndustReal)
    Import(import::ImportArgs),
    /// Visible pixels per object of camera views (the renderer's
    /// pre-screen; JSON lines on stdin and stdout)
    Visibility(visibility::VisibilityArgs),
    /// Run the detector and tracker over frames; JSON-lines events
    Run(run::RunArgs),
    /// Serve the detector and tracker to an AR client (HTTP + WebSocket)
    Serve(serve::ServeArgs),
    /// Print a shell completion script (bash, zsh, fish, powershell, elvish)
    Completions(completions::CompletionsArgs),
    /// Print the man page (or write all of them with --out DIR)
    Man(completions::ManArgs),
}

pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_USAGE } else { EXIT_OK };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    if !matches!(cli.command, Command::Serve(_)) {
        end_quietly_on_closed_stdout();
    }
    let code = match cli.command {
        Command::Check(args) => check::run(args),
        Command::Fmt(args) => format::run(args),
        Command::Explain(args) => explain::run(args),
        Command::Lsp(args) => lsp::run(args),
        Command::Completions(args) => completions::completions(args, Cli::command()),
        Command::Man(args) => completions::man(args, Cli::command()),
        Command::Build(args) => build::build(args),
        Command::Graph(args) => build::graph(args),
        Command::Preview(args) => preview::run(args),
        Command::Test(args) => test::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Export(args) => export::run(args),
        Command::Import(args) => import::run(args),
        Command::Visibility(args) => visibility::run(args),
        Command::Run(args) => run::run_command(args),
        Command::Serve(args) => serve::serve_command(args),
    };
    ExitCode::from(code)
}

/// `asmc graph … | head` must end quietly when the reader goes away, as other
/// command-line tools do, instead of panicking in `println!` on EPIPE: Rust's
/// runtime ignores SIGPIPE, so restore its default action. The server keeps
/// the runtime's choice: a client that hangs up must not end it.
#[cfg(target_os = "linux")]
fn end_quietly_on_closed_stdout() {
    // SAFETY: called once, before any thread is spawned; SIG_DFL is a valid action.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(target_os = "linux"))]
fn end_quietly_on_closed_stdout() {}
