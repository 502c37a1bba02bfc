//! `cargo xtask bench`: the criterion benches of every layer, then the three simulation
//! workloads through `towfleet bench`, written to docs/benchmarks.md.

use anyhow::Result;

pub(crate) fn run(quick: bool) -> Result<()> {
    let criterion_args: &[&str] = if quick {
        &["--warm-up-time", "1", "--measurement-time", "2"]
    } else {
        &[]
    };
    for package in [
        "towfleet-task",
        "towfleet-graph",
        "towfleet-dynamics",
        "towfleet-sim",
    ] {
        let mut args = vec!["bench", "-p", package, "--"];
        args.extend_from_slice(criterion_args);
        crate::cargo(&args, &[])?;
    }
    Ok(())
}
