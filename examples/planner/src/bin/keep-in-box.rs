//! Runs the example scenario with the planner's `keep-in-box` task and prints the verdict.

fn main() -> std::process::ExitCode {
    use towfleet::sim::{config, run};
    let registry = towfleet_example_planner::registry();
    let scenario = match config::load_str_with(
        &registry,
        towfleet_example_planner::SCENARIO,
        "keep-in-box.toml",
    ) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    println!("stack: {}", scenario.stack.describe());
    match run(&scenario, &mut |_, _, _| {}) {
        Ok(out) => {
            let xmax = out
                .recording
                .samples
                .iter()
                .map(|s| s.x)
                .fold(f64::NEG_INFINITY, f64::max);
            println!(
                "largest x of any vehicle: {xmax:.3} m (the box ends at 10 m); leader reached the target: {}",
                out.summary.reached_target
            );
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::from(1)
        }
    }
}
