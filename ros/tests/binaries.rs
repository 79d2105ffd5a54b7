//! Each node binary links only what it uses: the bag readers, and the SQLite they bundle,
//! are in the stimulus node (it replays bags) and not in the cochlea or the readout.

#![allow(clippy::expect_used)]

/// True when the file holds `needle` (SQLite's file header string is compiled into its code).
fn contains(path: &str, needle: &[u8]) -> bool {
    let bytes = std::fs::read(path).expect("reading a node binary");
    bytes.windows(needle.len()).any(|w| w == needle)
}

#[test]
fn only_the_stimulus_node_links_sqlite() {
    const SQLITE: &[u8] = b"SQLite format 3";
    assert!(contains(env!("CARGO_BIN_EXE_corti_stimulus"), SQLITE), "the stimulus node reads sqlite3 bags");
    assert!(!contains(env!("CARGO_BIN_EXE_corti_cochlea"), SQLITE), "corti_cochlea links SQLite");
    assert!(!contains(env!("CARGO_BIN_EXE_corti_readout"), SQLITE), "corti_readout links SQLite");
}
