//! A mutation fuzzer for the config loader, run by `cargo test` (nightly `cargo fuzz` is not
//! needed): proptest mutates the shipped scenario files (`configs/**/*.toml` and the
//! embedded `crates/sim/scenarios/**/*.toml`) — numbers to extremes and non-numbers, arrays
//! lengthened and shortened, values of another type, lines deleted, duplicated or swapped,
//! the file cut short — and checks that the loader never panics and either loads the file or
//! returns a typed error that names the file (and a line within it, where it has one).
//!
//! The case count is bounded (`FUZZ_CASES`, or `PROPTEST_CASES` if set) so that the suite
//! runs in about a second in a debug build (30,000 cases take 6 s); failures proptest finds are kept in
//! `fuzz.proptest-regressions` and re-run first. Inputs that were once mishandled live in
//! `tests/fuzz-regressions/*.toml`, each with the outcome it must have on its first line
//! (see the README there).

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use towfleet_sim::config::{ConfigError, load_str};

/// Mutated files per run (default; `PROPTEST_CASES` overrides it).
const FUZZ_CASES: u32 = 4096;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every `.toml` file under `dir`, sorted (deterministic order).
fn tomls(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The shipped scenario files, read once (`configs/sweeps/` holds sweep specs, not scenarios:
/// `tests/sweep.rs` loads and mutates those).
fn corpus() -> &'static [(String, String)] {
    static CORPUS: std::sync::OnceLock<Vec<(String, String)>> = std::sync::OnceLock::new();
    CORPUS.get_or_init(|| {
        let r = root();
        let mut files = tomls(&r.join("configs"));
        files.retain(|p| !p.starts_with(r.join("configs/sweeps")));
        files.extend(tomls(&r.join("crates/sim/scenarios")));
        files
            .into_iter()
            .map(|p| {
                let text = std::fs::read_to_string(&p).expect("a shipped config reads");
                (p.display().to_string(), text)
            })
            .collect()
    })
}

/// Values a number may be replaced with: extremes, non-finite, non-numbers, other types.
const EXTREMES: &[&str] = &[
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "5e-324",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "0",
    "-0.0",
    "-1",
    "1e6",
    "1e7",
    "-1e7",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551616",
    "\"nan\"",
    "\"1.0\"",
    "true",
    "[]",
    "[1.0]",
    "{}",
    "\"\"",
];

/// One edit of a file, chosen by proptest.
#[derive(Clone, Debug)]
enum Mutation {
    /// The `nth` number of line `line` becomes `EXTREMES[value]`.
    Number {
        line: usize,
        nth: usize,
        value: usize,
    },
    /// One more item (`EXTREMES[value]`) before the first `]` of the line.
    Lengthen { line: usize, value: usize },
    /// The last item before the first `]` of the line removed.
    Shorten { line: usize },
    /// Everything after the line's `=` becomes `EXTREMES[value]`.
    Retype { line: usize, value: usize },
    /// The line deleted (a key dropped, a table header lost).
    Delete { line: usize },
    /// The line written twice (a duplicate key).
    Duplicate { line: usize },
    /// The line and the next swapped.
    Swap { line: usize },
    /// The file cut after this fraction (in thousandths) of its bytes.
    Truncate { permille: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let line = 0usize..400;
    let value = 0..EXTREMES.len();
    prop_oneof![
        4 => (line.clone(), 0usize..4, value.clone())
            .prop_map(|(line, nth, value)| Mutation::Number { line, nth, value }),
        2 => (line.clone(), value.clone()).prop_map(|(line, value)| Mutation::Lengthen { line, value }),
        2 => line.clone().prop_map(|line| Mutation::Shorten { line }),
        2 => (line.clone(), value).prop_map(|(line, value)| Mutation::Retype { line, value }),
        1 => line.clone().prop_map(|line| Mutation::Delete { line }),
        1 => line.clone().prop_map(|line| Mutation::Duplicate { line }),
        1 => line.prop_map(|line| Mutation::Swap { line }),
        1 => (0usize..1000).prop_map(|permille| Mutation::Truncate { permille }),
    ]
}

/// Byte ranges of the number tokens of `s`.
fn numbers(s: &str) -> Vec<std::ops::Range<usize>> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            || ((b[i] == b'-' || b[i] == b'+') && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        let after_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && !after_word {
            let start = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b"._+-".contains(&b[i])) {
                i += 1;
            }
            out.push(start..i);
        } else {
            i += 1;
        }
    }
    out
}

/// `text` with `m` applied (lines are picked modulo the line count, so every mutation applies
/// to some line).
fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    if lines.is_empty() {
        return text.to_string();
    }
    let n = lines.len();
    let at = |line: usize| line % n;
    match *m {
        Mutation::Number { line, nth, value } => {
            let l = &mut lines[at(line)];
            let nums = numbers(l);
            if let Some(r) = nums.get(nth % nums.len().max(1)) {
                l.replace_range(r.clone(), EXTREMES[value]);
            }
        }
        Mutation::Lengthen { line, value } => {
            let l = &mut lines[at(line)];
            if let Some(k) = l.find(']') {
                l.insert_str(k, &format!(", {}", EXTREMES[value]));
            }
        }
        Mutation::Shorten { line } => {
            let l = &mut lines[at(line)];
            if let Some(k) = l.find(']')
                && let Some(c) = l[..k].rfind([',', '['])
            {
                let keep = if l.as_bytes()[c] == b'[' { c + 1 } else { c };
                l.replace_range(keep..k, "");
            }
        }
        Mutation::Retype { line, value } => {
            let l = &mut lines[at(line)];
            if let Some(k) = l.find('=') {
                l.replace_range(k + 1.., &format!(" {}", EXTREMES[value]));
            }
        }
        Mutation::Delete { line } => {
            lines.remove(at(line));
        }
        Mutation::Duplicate { line } => {
            let l = lines[at(line)].clone();
            lines.insert(at(line), l);
        }
        Mutation::Swap { line } => {
            let i = at(line);
            lines.swap(i, (i + 1) % n);
        }
        Mutation::Truncate { permille } => {
            let mut cut = text.len() * permille / 1000;
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            return text[..cut].to_string();
        }
    }
    lines.join("\n") + "\n"
}

/// The loader's contract on any text: no panic; a scenario (whose warnings can be computed)
/// or a typed error naming `origin`, with a line inside the text where it has one.
fn check_loads_or_fails_cleanly(text: &str, origin: &str) -> Result<(), TestCaseError> {
    match load_str(text, origin) {
        Ok(s) => {
            let _ = s.warnings();
        }
        Err(e) => {
            let shown = e.to_string();
            prop_assert!(shown.starts_with(origin), "{shown}");
            prop_assert!(
                matches!(
                    e,
                    ConfigError::Parse { .. }
                        | ConfigError::Invalid { .. }
                        | ConfigError::TooLarge { .. }
                ),
                "{e:?}"
            );
            if let Some(line) = e.line() {
                prop_assert!(
                    line >= 1 && line <= text.lines().count().max(1) + 1,
                    "{shown}"
                );
            }
        }
    }
    Ok(())
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(FUZZ_CASES)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    /// One to three mutations of one shipped file.
    #[test]
    fn mutated_configs_load_or_fail_with_a_typed_error(
        file in any::<prop::sample::Index>(),
        edits in prop::collection::vec(mutation(), 1..=3),
    ) {
        let corpus = corpus();
        let (path, text) = &corpus[file.index(corpus.len())];
        let mut mutated = text.clone();
        for m in &edits {
            mutated = apply(&mutated, m);
        }
        check_loads_or_fails_cleanly(&mutated, path)?;
    }
}

#[test]
fn the_corpus_is_the_shipped_configs() {
    let corpus = corpus();
    assert!(corpus.len() >= 10, "{} files", corpus.len());
    for (path, text) in corpus {
        load_str(text, path).unwrap_or_else(|e| panic!("a shipped config fails: {e}"));
    }
}

#[test]
fn the_mutations_change_what_they_say() {
    let t = "initial = [3.0, 0.0, 0.0]   # x\n";
    let n = |m| apply(t, &m);
    assert_eq!(
        n(Mutation::Number {
            line: 0,
            nth: 1,
            value: 4
        }),
        "initial = [3.0, nan, 0.0]   # x\n"
    );
    assert_eq!(
        n(Mutation::Lengthen { line: 0, value: 0 }),
        "initial = [3.0, 0.0, 0.0, 1e308]   # x\n"
    );
    assert_eq!(
        n(Mutation::Shorten { line: 0 }),
        "initial = [3.0, 0.0]   # x\n"
    );
    assert_eq!(
        n(Mutation::Retype { line: 0, value: 17 }),
        "initial = \"nan\"\n"
    );
    assert_eq!(n(Mutation::Truncate { permille: 0 }), "");
}

/// Every file of `tests/fuzz-regressions` has the outcome its first line states.
#[test]
fn regression_inputs_load_as_expected() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz-regressions");
    let files = tomls(&dir);
    assert!(files.len() >= 8, "{} regression files", files.len());
    for path in files {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(&path).expect("reads");
        let expect = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{name}: no `# expect:` first line"));
        let result = load_str(&text, &name);
        match (expect.split_once(' ').unwrap_or((expect, "")), &result) {
            (("ok", _), Ok(_)) => {}
            (("parse", key), Err(ConfigError::Parse { message, .. })) => {
                assert!(message.contains(&format!("`{key}`")), "{name}: {message}");
            }
            (("invalid", field), Err(ConfigError::Invalid { field: f, .. })) => {
                assert_eq!(f, field, "{name}");
            }
            _ => panic!(
                "{name}: expected {expect}, got {:?}",
                result
                    .as_ref()
                    .map(|_| "a scenario")
                    .map_err(|e| e.to_string())
            ),
        }
        // And through the file loader too.
        let from_file = towfleet_sim::config::load_file(&path);
        assert_eq!(from_file.is_ok(), result.is_ok(), "{name}");
    }
}
