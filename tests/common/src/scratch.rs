//! Scratch folders for tests: `corti-<prefix>-<pid>-<name>` under the temporary folder (the
//! process id keeps parallel runs apart).

use std::path::PathBuf;

fn path(prefix: &str, name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("corti-{prefix}-{}-{name}", std::process::id()))
}

/// The folder, created if missing (a test may ask for it again to add files).
pub fn dir(prefix: &str, name: &str) -> PathBuf {
    let d = path(prefix, name);
    std::fs::create_dir_all(&d).expect("creating a scratch folder");
    d
}

/// The folder, empty: whatever an earlier run left there is removed first.
pub fn fresh(prefix: &str, name: &str) -> PathBuf {
    // A leftover of an earlier run with the same pid is stale; a missing folder is fine.
    let _ = std::fs::remove_dir_all(path(prefix, name));
    dir(prefix, name)
}

#[cfg(test)]
mod tests {
    #[test]
    fn fresh_empties_and_dir_keeps() {
        let d = super::fresh("testkit", "scratch");
        std::fs::write(d.join("x"), b"1").expect("write");
        assert!(super::dir("testkit", "scratch").join("x").exists(), "dir keeps what is there");
        let again = super::fresh("testkit", "scratch");
        assert_eq!(d, again);
        assert_eq!(std::fs::read_dir(&again).expect("read").count(), 0, "fresh empties it");
        let _ = std::fs::remove_dir_all(again);
    }
}
