//! `asmc completions SHELL` and `asmc man`, generated from the command
//! line's own definition.

use super::exit_codes::{EXIT_OK, EXIT_USAGE};
use clap::Args;
use clap_complete::Shell;
use std::path::PathBuf;

#[derive(Args)]
pub struct CompletionsArgs {
    /// The shell: bash, zsh, fish, powershell or elvish. E.g. `asmc
    /// completions bash > ~/.local/share/bash-completion/completions/asmc`
    shell: Shell,
}

#[derive(Args)]
pub struct ManArgs {
    /// Write `asmc.1` and one page per command (`asmc-build.1`, …) into
    /// this folder instead of printing `asmc.1`
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// `cmd` is the whole command line (passed in: this module is below it).
pub fn completions(args: CompletionsArgs, mut cmd: clap::Command) -> u8 {
    clap_complete::generate(args.shell, &mut cmd, "asmc", &mut std::io::stdout());
    EXIT_OK
}

pub fn man(args: ManArgs, cmd: clap::Command) -> u8 {
    let Some(dir) = args.out else {
        return match clap_mangen::Man::new(cmd).render(&mut std::io::stdout()) {
            Ok(()) => EXIT_OK,
            Err(e) => {
                eprintln!("error: cannot write the man page: {e}");
                EXIT_USAGE
            }
        };
    };
    match std::fs::create_dir_all(&dir).and_then(|()| clap_mangen::generate_to(cmd, &dir)) {
        Ok(()) => {
            eprintln!("wrote the man pages to {}", dir.display());
            EXIT_OK
        }
        Err(e) => {
            eprintln!(
                "error: cannot write the man pages to `{}`: {e}",
                dir.display()
            );
            EXIT_USAGE
        }
    }
}
