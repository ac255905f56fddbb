//! Inputs the loader's fuzz target (`fuzz/`) once crashed on: each must now load or be
//! refused with an error, without panicking. As in the fuzzer (`fuzz/prepare.sh`),
//! relative URIs resolve in a folder holding every buffer and image of the shipped
//! scenes and the corpus, so that inputs derived from them reach past their buffers.

mod common;

use std::path::Path;

/// Copies every .bin/.png/.jpg under `from` into `to`, flattened, first name wins.
fn gather(from: &Path, to: &Path) {
    for entry in std::fs::read_dir(from).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            gather(&path, to);
        } else if path
            .extension()
            .is_some_and(|e| e == "bin" || e == "png" || e == "jpg")
        {
            let dest = to.join(path.file_name().unwrap());
            if !dest.exists() {
                std::fs::copy(&path, dest).unwrap();
            }
        }
    }
}

#[test]
fn fuzz_findings_load_or_fail_cleanly() {
    let scene_dir = tempfile::tempdir().unwrap();
    gather(&common::root().join("scenes"), scene_dir.path());
    gather(&common::root().join("tests/corpus"), scene_dir.path());
    let dir = common::root().join("tests/fuzz-regressions");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let bytes = std::fs::read(&path).unwrap();
        let name = path.file_name().unwrap().to_owned();
        let as_if = scene_dir.path().join(&name);
        let result = std::panic::catch_unwind(|| {
            halfway::scene::load_bytes(&as_if, &bytes, &Default::default()).map(|_| ())
        });
        match result {
            Ok(Ok(())) => {}
            Ok(Err(e)) => assert!(
                e.to_string().contains(name.to_str().unwrap()),
                "{}: the error does not name the file: {e}",
                path.display()
            ),
            Err(_) => panic!("{}: the loader panicked", path.display()),
        }
        n += 1;
    }
    assert!(n >= 1, "no regression inputs in {}", dir.display());
}
