//! Where a play request may read sound files: under the node's `sound_roots` only.
//!
//! `stimulus/play` is open to every DDS participant (DDS has no authentication unless
//! DDS-Security is on), so a `uri` is a path chosen by the network. A request is resolved
//! before any file is touched:
//!
//! 1. no roots configured: refused (the default; the node plays synthetic stimuli only);
//! 2. a relative `uri` is taken relative to the first root; a `..` component is refused;
//! 3. the path must lie lexically under a root (as configured or as resolved at start-up);
//! 4. if it exists, its real path (symlinks resolved) must lie under a root's real path too,
//!    so a link inside a root cannot lead out of it.
//!
//! The caller of a refused request gets one generic message ([`REFUSED`]), the same whether
//! the file exists or not, so the service cannot be used to probe the file system; the reason
//! goes to the node's local log only. Files under a root are meant to be played, and errors
//! about them (missing, not a WAV) name the file as before.

use std::path::{Component, Path, PathBuf};

/// The one reply to a request outside the roots.
pub const REFUSED: &str =
    "uri is not under the stimulus node's sound_roots: only files there can be played (parameter sound_roots)";

/// A configured root as given and as resolved at start-up.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Root {
    given: PathBuf,
    real: PathBuf,
}

/// The stimulus node's sound roots (folders, or single files), checked at start-up.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SoundRoots {
    roots: Vec<Root>,
}

/// Why a configured root is unusable (a start-up error naming the parameter).
#[derive(Debug, thiserror::Error)]
pub enum RootsError {
    /// A root is relative.
    #[error("parameter `sound_roots`: {0:?} is not an absolute path")]
    Relative(PathBuf),
    /// A root does not resolve.
    #[error("parameter `sound_roots`: {path:?}: {why}")]
    Missing {
        /// The root.
        path: PathBuf,
        /// Why it does not resolve.
        why: std::io::Error,
    },
}

/// Why a request's path was refused (for the local log; the caller gets [`REFUSED`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// No roots are configured.
    #[error("no sound_roots are configured, so no file may be played on request")]
    NoRoots,
    /// The path climbs with `..`.
    #[error("{0:?} has a `..` component")]
    Parent(PathBuf),
    /// The path is not under any root.
    #[error("{0:?} is not under any of the sound_roots")]
    Outside(PathBuf),
    /// The path resolves (through a symlink) to a file outside every root.
    #[error("{path:?} resolves to {real:?}, outside the sound_roots")]
    Escapes {
        /// The requested path.
        path: PathBuf,
        /// Where it leads.
        real: PathBuf,
    },
}

impl SoundRoots {
    /// The roots of the parameter: each absolute and existing (resolved once, here).
    pub fn new(configured: &[PathBuf]) -> Result<Self, RootsError> {
        let roots = configured
            .iter()
            .map(|given| {
                if !given.is_absolute() {
                    return Err(RootsError::Relative(given.clone()));
                }
                let real = given.canonicalize().map_err(|why| RootsError::Missing { path: given.clone(), why })?;
                Ok(Root { given: given.clone(), real })
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { roots })
    }

    /// True if no root is configured.
    pub fn is_empty(&self) -> bool {
        self.roots.is_empty()
    }

    /// The path to open for a request's `uri` path, or why not.
    pub fn resolve(&self, requested: &Path) -> Result<PathBuf, Refusal> {
        let first = self.roots.first().ok_or(Refusal::NoRoots)?;
        if requested.components().any(|c| c == Component::ParentDir) {
            return Err(Refusal::Parent(requested.to_path_buf()));
        }
        let path = if requested.is_absolute() { requested.to_path_buf() } else { first.given.join(requested) };
        if !self.roots.iter().any(|r| path.starts_with(&r.given) || path.starts_with(&r.real)) {
            return Err(Refusal::Outside(path));
        }
        match path.canonicalize() {
            // Missing (or unreadable): the loader names the file under the root.
            Err(_) => Ok(path),
            Ok(real) if self.roots.iter().any(|r| real.starts_with(&r.real)) => Ok(real),
            Ok(real) => Err(Refusal::Escapes { path, real }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("corti-roots-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("sounds/speech")).unwrap();
        std::fs::create_dir_all(dir.join("private")).unwrap();
        std::fs::write(dir.join("sounds/speech/a.wav"), b"RIFF").unwrap();
        std::fs::write(dir.join("private/secret.wav"), b"RIFF").unwrap();
        dir
    }

    #[test]
    fn without_roots_every_path_is_refused() {
        let roots = SoundRoots::new(&[]).unwrap();
        for p in ["/etc/passwd", "a.wav", "/nonexistent/x.wav"] {
            assert_eq!(roots.resolve(Path::new(p)), Err(Refusal::NoRoots), "{p}");
        }
    }

    #[test]
    fn paths_under_a_root_resolve_and_others_are_refused_alike() {
        let dir = scratch("under");
        let roots = SoundRoots::new(&[dir.join("sounds")]).unwrap();
        let real = dir.join("sounds/speech/a.wav").canonicalize().unwrap();
        assert_eq!(roots.resolve(&dir.join("sounds/speech/a.wav")), Ok(real.clone()));
        assert_eq!(roots.resolve(Path::new("speech/a.wav")), Ok(real));
        // Missing under a root: passed on, so that the loader names the missing file.
        let missing = dir.join("sounds/none.wav");
        assert_eq!(roots.resolve(&missing), Ok(missing));
        // Outside: existing or not, the same refusal kind, and nothing is opened.
        for p in [dir.join("private/secret.wav"), dir.join("private/none.wav"), PathBuf::from("/dev/zero")] {
            assert!(matches!(roots.resolve(&p), Err(Refusal::Outside(_))), "{p:?}");
        }
        let climb = dir.join("sounds/../private/secret.wav");
        assert!(matches!(roots.resolve(&climb), Err(Refusal::Parent(_))));
        assert!(matches!(roots.resolve(Path::new("../private/secret.wav")), Err(Refusal::Parent(_))));
        // A sibling whose name starts like the root is not under it.
        std::fs::create_dir_all(dir.join("sounds2")).unwrap();
        assert!(matches!(roots.resolve(&dir.join("sounds2/x.wav")), Err(Refusal::Outside(_))));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_symlink_out_of_a_root_is_refused() {
        let dir = scratch("link");
        let link = dir.join("sounds/leak.wav");
        std::os::unix::fs::symlink(dir.join("private/secret.wav"), &link).unwrap();
        std::os::unix::fs::symlink("/dev", dir.join("sounds/devices")).unwrap();
        let roots = SoundRoots::new(&[dir.join("sounds")]).unwrap();
        assert!(matches!(roots.resolve(&link), Err(Refusal::Escapes { .. })));
        assert!(matches!(roots.resolve(&dir.join("sounds/devices/zero")), Err(Refusal::Escapes { .. })));
        // A link that stays inside is fine.
        std::os::unix::fs::symlink(dir.join("sounds/speech/a.wav"), dir.join("sounds/b.wav")).unwrap();
        assert!(roots.resolve(&dir.join("sounds/b.wav")).is_ok());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_root_may_be_one_file_and_must_exist_and_be_absolute() {
        let dir = scratch("file");
        let file = dir.join("sounds/speech/a.wav");
        let roots = SoundRoots::new(std::slice::from_ref(&file)).unwrap();
        assert!(roots.resolve(&file).is_ok());
        assert!(matches!(roots.resolve(&dir.join("sounds/speech/other.wav")), Err(Refusal::Outside(_))));
        assert!(matches!(SoundRoots::new(&[PathBuf::from("sounds")]), Err(RootsError::Relative(_))));
        assert!(matches!(SoundRoots::new(&[dir.join("absent")]), Err(RootsError::Missing { .. })));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
