//! `pipesnake`: parses the command line and dispatches (see `pipesnake --help`).

use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = pipesnake::cli::parse();
    match pipesnake::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of stdout has gone (`| head`): nothing to say, to nobody.
        Err(pipesnake::cli::CliError::StdoutClosed) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
