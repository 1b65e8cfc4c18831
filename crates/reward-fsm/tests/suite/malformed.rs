//! Every file in `tests/malformed/` must fail to load with exactly the text of its `.expected` sibling.
//! The origin given to the loader is `malformed/<file>`, so the expected texts do not depend on the
//! directory the tests run from.

use std::fs;
use std::path::Path;

use reward_fsm::Machine;

#[test]
fn every_malformed_file_gives_its_exact_error() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/malformed");
    let mut files: Vec<_> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    assert!(files.len() >= 25, "the corpus has only {} files", files.len());
    let mut failures = Vec::new();
    for file in &files {
        let name = file.file_name().unwrap().to_string_lossy().to_string();
        let src = fs::read_to_string(file).unwrap();
        let actual = match Machine::from_ron_str(&src, &format!("malformed/{name}")) {
            Ok(_) => "<loaded without error>".to_string(),
            Err(error) => error.to_string(),
        };
        let expected_path = file.with_extension("expected");
        match fs::read_to_string(&expected_path) {
            Ok(expected) if expected.trim_end() == actual => {}
            Ok(expected) => failures.push(format!(
                "{name}\n  expected: {}\n  actual:   {actual}",
                expected.trim_end()
            )),
            Err(_) => {
                fs::write(file.with_extension("actual"), format!("{actual}\n")).unwrap();
                failures.push(format!(
                    "{name}: no .expected file; wrote .actual to review\n  actual:   {actual}"
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} files differ:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}
