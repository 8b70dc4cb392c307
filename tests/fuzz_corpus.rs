//! Replays every committed fuzz input (fuzz/corpus/<target>/, the seeds and what `cargo xtask
//! fuzz` kept, and fuzz/regressions/<target>/, every crash it found) through the same entry
//! points the fuzz targets call: none may panic or abort.

use std::path::Path;

fn inputs(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .map(|d| {
            d.flatten()
                .map(|e| e.path())
                .filter(|p| p.is_file())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn every_fuzz_corpus_and_regression_input_runs_without_a_panic() {
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut total = 0;
    for &(name, target) in iblbake::fuzzing::TARGETS {
        let corpus = inputs(&fuzz.join("corpus").join(name));
        let regressions = inputs(&fuzz.join("regressions").join(name));
        // Every target has its seeds committed: an empty corpus would test nothing.
        assert!(!corpus.is_empty(), "fuzz/corpus/{name} is empty");
        for f in corpus.iter().chain(&regressions) {
            let bytes = std::fs::read(f).unwrap();
            let r = std::panic::catch_unwind(|| target(&bytes));
            assert!(r.is_ok(), "{} panicked", f.display());
        }
        println!(
            "{name}: {} corpus, {} regression inputs",
            corpus.len(),
            regressions.len()
        );
        total += corpus.len() + regressions.len();
    }
    println!("{total} inputs replayed");
}
