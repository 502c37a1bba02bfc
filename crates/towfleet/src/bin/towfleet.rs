//! The `towfleet` command: the command line of `towfleet-cli` (`towfleet --help`).

fn main() -> std::process::ExitCode {
    towfleet_cli::main()
}
