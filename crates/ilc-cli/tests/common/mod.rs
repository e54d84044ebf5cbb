//! What the `ilc` binary's tests share: folder snapshots.

use std::path::{Path, PathBuf};

/// Every file under `dir` (relative path, bytes), but the lock file, which holds who last
/// held the folder and is no part of the run's state.
pub fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if !p.ends_with(".ilc/lock") {
                out.push((p.strip_prefix(dir).unwrap().to_owned(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// Panics naming the files that differ between two snapshots (never their bytes).
pub fn assert_same(now: &[(PathBuf, Vec<u8>)], before: &[(PathBuf, Vec<u8>)], what: &str) {
    let names = |s: &[(PathBuf, Vec<u8>)]| s.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>();
    let changed: Vec<_> = now
        .iter()
        .filter(|(p, b)| before.iter().any(|(q, c)| p == q && b != c))
        .map(|(p, _)| p.display().to_string())
        .collect();
    assert!(
        names(now) == names(before) && changed.is_empty(),
        "{what}: the folder changed: files now {:?}, before {:?}, changed {changed:?}",
        names(now),
        names(before)
    );
}
