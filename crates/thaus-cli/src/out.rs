//! Output directories that appear whole or not at all.
//!
//! Every command that writes files ([`Staged`]) checks its destination before any work,
//! writes every file into one temporary directory beside the destination (so on the
//! same file system, whatever `/tmp` is), and makes the result visible with one rename.
//! On any error the temporary directory and every parent directory it created are
//! removed again, so nothing new is left behind.
//!
//! The destination may not exist (its missing parents are created), or be an empty
//! directory, or — only with `--force` — a non-empty directory, which is then replaced
//! as a whole: old and new files are never mixed. A symlink is followed to the
//! directory it names, and the temporary directory goes beside that directory. A
//! destination that is a file, a dangling symlink, or a mount point (where no rename
//! can land) is refused before any work.
//!
//! The temporary directory's name is the destination's name, cut to 200 bytes (plus a
//! hash of the whole name when cut) between a leading `.` and a `.thaus-…` suffix, so it
//! stays within the 255-byte limit of a file name for any legal destination name.
//!
//! For the tests only, the environment variable `THAUS_TEST_FAULT` injects a failure:
//! `write:NAME` fails the write of file `NAME` half-way with "no space left on device",
//! `rename` fails the commit before anything moves, `rename-after-aside` fails the final
//! rename after an old destination was moved aside (which must then be moved back). No
//! other value has any effect.

use std::ffi::{OsStr, OsString};
use std::io::Write as _;
use std::os::unix::ffi::{OsStrExt, OsStringExt};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};

/// The longest part of the destination's name kept in the temporary name (bytes).
const NAME_PREFIX: usize = 200;

/// How the temporary directory is named and reused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Temp {
    /// Private to this process (`.NAME.thaus-tmp-PID`): any leftover is another run's.
    Private,
    /// A campaign's journal (`.NAME.thaus-partial`): found again by `--resume`. `resume`
    /// reuses an existing one; without it an existing one is refused (or, with
    /// `--force`, discarded).
    Journal {
        /// Reuse an existing journal directory.
        resume: bool,
    },
}

/// A destination directory being written: files go to [`Staged::path`] until
/// [`Staged::commit`]. Dropped without a commit (an error), it removes what it made (a
/// resumed journal directory, made by an earlier run, stays); [`Staged::keep`] leaves the
/// temporary directory for a later `--resume`.
#[derive(Debug)]
pub struct Staged {
    /// The directory the result appears as (symlinks resolved).
    dest: PathBuf,
    /// The temporary directory beside it.
    tmp: PathBuf,
    /// The parent directories this run created, outermost first.
    created: Vec<PathBuf>,
    /// Replace a non-empty destination.
    force: bool,
    /// Whether the temporary directory existed before (a resumed journal).
    reused: bool,
    /// Committed or kept: nothing to clean up.
    done: bool,
}

/// `name` cut to fit a temporary name: at most [`NAME_PREFIX`] bytes, with a hash of
/// the whole name appended when cut.
fn short_name(name: &OsStr) -> OsString {
    let bytes = name.as_bytes();
    if bytes.len() <= NAME_PREFIX {
        return name.to_owned();
    }
    // FNV-1a: a stable hash, so a resumed run finds the same journal directory.
    let hash = bytes.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
    });
    let mut out = bytes[..NAME_PREFIX].to_vec();
    out.extend_from_slice(format!("-{hash:016x}").as_bytes());
    OsString::from_vec(out)
}

/// `.` + `name` (cut) + `suffix`, beside `dest`.
fn beside(parent: &Path, name: &OsStr, suffix: &str) -> PathBuf {
    let mut n = OsString::from(".");
    n.push(short_name(name));
    n.push(suffix);
    parent.join(n)
}

/// The injected fault at `point`, if the tests asked for it (see the module docs).
fn fault(point: &str) -> std::io::Result<()> {
    match std::env::var("THAUS_TEST_FAULT") {
        Ok(v) if v == point => Err(std::io::Error::new(
            std::io::ErrorKind::StorageFull,
            "no space left on device (injected by THAUS_TEST_FAULT)",
        )),
        _ => Ok(()),
    }
}

/// Whether directory `d` has no entries.
fn is_empty_dir(d: &Path) -> Result<bool> {
    Ok(std::fs::read_dir(d)
        .with_context(|| format!("reading {}", d.display()))?
        .next()
        .is_none())
}

impl Staged {
    /// Checks destination `dest` of flag `flag` and creates the temporary directory
    /// beside it (and any missing parent).
    ///
    /// # Errors
    /// `dest` is a file, a dangling symlink, a mount point, a non-empty directory without
    /// `force`; a journal directory exists without `resume` or `force`; or a directory
    /// cannot be created there.
    pub fn prepare(flag: &str, dest: &Path, force: bool, temp: Temp) -> Result<Staged> {
        let shown = || format!("{flag} {}", dest.display());
        let mut dest = dest.to_path_buf();
        if dest.file_name().is_none() || dest.ends_with(".") {
            dest = std::fs::canonicalize(&dest).with_context(shown)?;
        }
        match std::fs::symlink_metadata(&dest) {
            Ok(m) if m.file_type().is_symlink() => {
                dest = std::fs::canonicalize(&dest)
                    .with_context(|| format!("{}: a symlink to nothing", shown()))?;
                if !dest.is_dir() {
                    bail!("{}: a symlink to a file, not a directory", shown());
                }
            }
            Ok(m) if !m.is_dir() => bail!("{}: exists and is not a directory", shown()),
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(anyhow!(e).context(shown())),
        }
        let name = dest
            .file_name()
            .ok_or_else(|| anyhow!("{}: not a directory name", shown()))?
            .to_owned();
        let parent = match dest.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if dest.is_dir() {
            if !force && !is_empty_dir(&dest)? {
                bail!(
                    "{}: exists and is not empty (pass --force to replace it as a whole)",
                    shown()
                );
            }
            let (d, p) = (std::fs::metadata(&dest)?, std::fs::metadata(&parent)?);
            if d.dev() != p.dev() {
                bail!(
                    "{}: a mount point (another file system than {}), which no rename can \
                     replace; give a directory inside it",
                    shown(),
                    parent.display()
                );
            }
        }
        let mut staged = Staged {
            dest: dest.clone(),
            tmp: PathBuf::new(),
            created: Vec::new(),
            force,
            reused: false,
            done: false,
        };
        // The missing parents, outermost first; each is removed again on failure.
        let missing: Vec<PathBuf> = parent
            .ancestors()
            .take_while(|a| !a.as_os_str().is_empty() && std::fs::symlink_metadata(a).is_err())
            .map(Path::to_path_buf)
            .collect();
        for p in missing.into_iter().rev() {
            std::fs::create_dir(&p)
                .with_context(|| format!("{}: creating {}", shown(), p.display()))?;
            staged.created.push(p);
        }
        let tmp = match temp {
            Temp::Private => beside(
                &parent,
                &name,
                &format!(".thaus-tmp-{}", std::process::id()),
            ),
            Temp::Journal { .. } => beside(&parent, &name, ".thaus-partial"),
        };
        if let Temp::Journal { resume } = temp
            && tmp.exists()
        {
            if resume {
                staged.reused = true;
            } else if force {
                std::fs::remove_dir_all(&tmp)
                    .with_context(|| format!("{}: removing {}", shown(), tmp.display()))?;
            } else {
                bail!(
                    "{}: an interrupted campaign's journal is at {}; continue it with \
                     --resume, or pass --force to discard it",
                    shown(),
                    tmp.display()
                );
            }
        } else if temp == Temp::Private {
            let _ = std::fs::remove_dir_all(&tmp);
        }
        if !staged.reused {
            std::fs::create_dir(&tmp)
                .with_context(|| format!("{}: creating {}", shown(), tmp.display()))?;
        }
        staged.tmp = tmp;
        Ok(staged)
    }

    /// The temporary directory the files are written into.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Whether the temporary directory is a journal left by an interrupted run.
    pub fn resumed(&self) -> bool {
        self.reused
    }

    /// Writes file `name` into the temporary directory and flushes it to the disk.
    ///
    /// # Errors
    /// The write fails (a full disk, …).
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<()> {
        let path = self.tmp.join(name);
        let written = (|| -> std::io::Result<()> {
            let mut f = std::fs::File::create(&path)?;
            if let Err(e) = fault(&format!("write:{name}")) {
                f.write_all(&bytes[..bytes.len() / 2])?;
                return Err(e);
            }
            f.write_all(bytes)?;
            f.sync_all()
        })();
        written.with_context(|| format!("writing {}", path.display()))
    }

    /// Makes the result visible: one rename of the temporary directory onto the
    /// destination (with `--force`, the old destination is moved aside first, then
    /// removed; if the rename fails it is moved back).
    ///
    /// # Errors
    /// The rename fails; nothing new is left behind and an old destination is intact.
    pub fn commit(mut self) -> Result<()> {
        let into = || format!("moving {} to {}", self.tmp.display(), self.dest.display());
        fault("rename").with_context(into)?;
        let old = if self.dest.is_dir() && !is_empty_dir(&self.dest)? {
            if !self.force {
                bail!(
                    "{}: became non-empty while this ran (pass --force to replace it)",
                    self.dest.display()
                );
            }
            let parent = self.tmp.parent().unwrap_or(Path::new("."));
            let name = self.dest.file_name().unwrap_or(OsStr::new("out"));
            let old = beside(parent, name, &format!(".thaus-old-{}", std::process::id()));
            std::fs::rename(&self.dest, &old)
                .with_context(|| format!("moving {} aside to replace it", self.dest.display()))?;
            Some(old)
        } else {
            None
        };
        let renamed =
            fault("rename-after-aside").and_then(|()| std::fs::rename(&self.tmp, &self.dest));
        if let Err(e) = renamed {
            if let Some(old) = &old {
                let _ = std::fs::rename(old, &self.dest);
            }
            return Err(anyhow!(e).context(into()));
        }
        self.done = true;
        if let Some(old) = old
            && let Err(e) = std::fs::remove_dir_all(&old)
        {
            eprintln!(
                "warning: the results are in {}, but the replaced directory, moved to {}, \
                 could not be removed: {e}",
                self.dest.display(),
                old.display()
            );
        }
        Ok(())
    }

    /// Leaves the temporary directory where it is (an interrupted campaign's journal,
    /// for `--resume`), and returns its path.
    pub fn keep(mut self) -> PathBuf {
        self.done = true;
        std::mem::take(&mut self.tmp)
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if self.done {
            return;
        }
        // A resumed journal is not this run's: it stays for the next --resume.
        if !self.tmp.as_os_str().is_empty() && !self.reused {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
        for p in self.created.iter().rev() {
            let _ = std::fs::remove_dir(p);
        }
    }
}
