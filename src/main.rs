//! `pipesnake`: parses the command line and dispatches (see `pipesnake --help`).

fn main() -> std::process::ExitCode {
    pipesnake::cli_main()
}
