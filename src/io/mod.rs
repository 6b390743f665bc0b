//! File output that never damages what it writes to.
//!
//! Every output goes through [`Output`]. What it does depends on what the path names:
//! - **a regular file, or nothing yet:** the data go to a temporary file in the same folder
//!   (`.NAME.sorofit-tmp-XXXXXX`, so a user who finds one after a power cut knows whose it is),
//!   which is flushed, synced if asked (see *Durability*) and renamed over the target on
//!   [`Output::commit`]. A crash of the process or Ctrl-C leaves either the old file or the new
//!   one, never half of one, and an error or an early return removes the temporary file.
//! - **a symbolic link:** the chain of links is followed to its final target, which is replaced
//!   as above in *its* folder; the link stays a link (renaming over the link itself would turn it
//!   into a plain file, and a temporary file beside the link may be on another file system).
//! - **a device, FIFO or socket** (`--out /dev/null`, `--out /dev/stdout`, a named pipe): written
//!   in place, opened for writing without truncation. Renaming a regular file over `/dev/null`,
//!   as root, would replace the system's null device.
//! - **a folder:** an error, before anything is written.
//!
//! No write error is swallowed: each is an [`Error::Io`] naming the file.
//!
//! # Durability
//! Renaming a completely written file over the target is what keeps half a file from ever
//! bearing the target's name while the machine runs: whatever happens to the process, the
//! kernel holds the whole new file or none of it. Only a power cut or a kernel crash can lose
//! data the kernel has not written yet, and only a sync before the rename makes the rename wait
//! for it (otherwise some file systems may commit the new name before the data, leaving an
//! empty file there after the reboot). That sync is a wait for the disk: 2.0–5.6 ms for a
//! 450-KB CSV on this project's ext4 test machine (`strace -T`), against about 5 ms of CPU for
//! the whole `simulate inchworm` process that writes it. So what an output survives is chosen
//! by what it costs to remake ([`Durability`]): fit and optimisation results, reports and
//! synthetic datasets, seconds to hours of work, are synced; the trajectories of `simulate`,
//! recomputed in milliseconds and written by scripts in the thousands, are not.

pub mod csv;

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Component, Path, PathBuf};

use crate::error::{Error, Result};

/// How many symbolic links are followed before giving up (Linux's own limit, `MAXSYMLINKS`).
const MAX_LINKS: usize = 40;

/// The longest file name most file systems take (ext4, xfs, btrfs, APFS, NTFS: 255 bytes).
const MAX_NAME: usize = 255;

/// What a committed file survives (module docs, *Durability*).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// Synced before the rename: a power cut too leaves the old file or the new one.
    PowerCut,
    /// Renamed once complete, not synced: an error, Ctrl-C or a killed process leaves the old
    /// file or the new one; after a power cut, what the file system had written.
    Process,
}

/// A file being written: see the module docs for what happens with each kind of target.
///
/// Writes are buffered. Nothing replaces the target until [`Output::commit`]; dropping an
/// `Output` without committing removes its temporary file and leaves the target as it was (a
/// device or FIFO written in place has of course already received what was written).
#[derive(Debug)]
pub struct Output {
    /// The path the caller gave, for messages.
    path: PathBuf,
    sink: Sink,
    durability: Durability,
}

#[derive(Debug)]
enum Sink {
    /// A temporary file beside `dest`, renamed over it on commit.
    Atomic {
        file: BufWriter<tempfile::NamedTempFile>,
        dest: PathBuf,
    },
    /// A device, FIFO or socket, written as it is.
    InPlace(BufWriter<File>),
}

/// What a path names once symbolic links are followed.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Target {
    /// A regular file, or nothing: replaced atomically at this (link-free) path.
    Replace(PathBuf),
    /// A device, FIFO or socket: written in place at this path.
    InPlace(PathBuf),
    /// A regular file reached only through a link the kernel resolves itself (`/proc/self/fd`):
    /// truncated and written in place at this path.
    Truncate(PathBuf),
    /// The process's own standard output (`--out /dev/stdout`, `/dev/fd/1`): written through
    /// it, so that the file and the lines sorofit prints share one offset and keep their order.
    #[cfg(unix)]
    Stdout,
}

/// Whether `m` describes the file the process's standard output is.
#[cfg(unix)]
fn is_stdout(m: &std::fs::Metadata) -> bool {
    use std::os::fd::AsFd;
    std::io::stdout()
        .as_fd()
        .try_clone_to_owned()
        .ok()
        .and_then(|fd| File::from(fd).metadata().ok())
        .is_some_and(|out| same_file(m, &out))
}

/// Whether two metadata describe the same file.
#[cfg(unix)]
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    (a.dev(), a.ino()) == (b.dev(), b.ino())
}

/// Whether two metadata describe the same file (without inode numbers: assumed so).
#[cfg(not(unix))]
fn same_file(_: &std::fs::Metadata, _: &std::fs::Metadata) -> bool {
    true
}

/// Follows `path` through any chain of symbolic links (dangling ones included: the file is then
/// created where the last link points) and says how it must be written.
fn resolve(path: &Path) -> Result<Target> {
    check_name(path)?;
    // What the kernel finds at the end of the links. Links under /proc (`/dev/stdout` →
    // `/proc/self/fd/1` → `pipe:[…]`) do not name paths that can be followed by hand, so a
    // non-regular end is written through the path as given, and so is a regular file that the
    // hand-followed chain does not reach (`--out /dev/stdout > file`), truncated as a shell would.
    let end = std::fs::metadata(path).ok();
    #[cfg(unix)]
    if end.as_ref().is_some_and(is_stdout) {
        return Ok(Target::Stdout);
    }
    if end.as_ref().is_some_and(|m| !m.is_file() && !m.is_dir()) {
        return Ok(Target::InPlace(path.to_path_buf()));
    }
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        let meta = match std::fs::symlink_metadata(&p) {
            Ok(m) => m,
            Err(e) if missing(&e) => return Ok(Target::Replace(p)),
            Err(e) => return Err(Error::io(&p, &e)),
        };
        let ft = meta.file_type();
        if ft.is_symlink() {
            let link = std::fs::read_link(&p).map_err(|e| Error::io(&p, &e))?;
            p = if link.is_absolute() {
                link
            } else {
                parent_of(&p).join(link)
            };
        } else if ft.is_dir() {
            return Err(Error::Io {
                path: path.to_path_buf(),
                message: if p == path {
                    "is a folder; expected a file name".into()
                } else {
                    format!("links to the folder {}; expected a file name", p.display())
                },
            });
        } else if ft.is_file() {
            return Ok(match &end {
                Some(e) if !same_file(e, &meta) => Target::Truncate(path.to_path_buf()),
                _ => Target::Replace(p),
            });
        } else {
            return Ok(Target::InPlace(p));
        }
    }
    Err(Error::Io {
        path: path.to_path_buf(),
        message: format!("more than {MAX_LINKS} symbolic links in a chain (a loop?)"),
    })
}

/// Whether `e` says the path is not there: absent, or under a file (`file.txt/x`, ENOTDIR),
/// which the checks then name more helpfully.
fn missing(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory
    )
}

/// The folder `path` is in (`.` for a bare name).
fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// Refuses a path that cannot name a file: empty, ending in `/`, `.` or `..`, or with a
/// component longer than the file system takes.
fn check_name(path: &Path) -> Result<()> {
    check_components(path)?;
    if path.as_os_str().as_encoded_bytes().ends_with(b"/")
        || !matches!(path.components().next_back(), Some(Component::Normal(_)))
    {
        return Err(Error::Io {
            path: path.to_path_buf(),
            message: "does not end in a file name".into(),
        });
    }
    Ok(())
}

/// Refuses an empty path or one with a component longer than the file system takes.
fn check_components(path: &Path) -> Result<()> {
    let bad = |message: String| Error::Io {
        path: path.to_path_buf(),
        message,
    };
    if path.as_os_str().is_empty() {
        return Err(bad("an empty path; expected a name".into()));
    }
    if let Some(long) = path.components().find_map(|c| match c {
        Component::Normal(n) if n.len() > MAX_NAME => Some(n.len()),
        _ => None,
    }) {
        return Err(bad(format!(
            "a name of {long} bytes; file systems take at most {MAX_NAME}"
        )));
    }
    Ok(())
}

impl Output {
    /// Opens `path` for writing as the module docs describe, creating missing parent folders of
    /// a new file (report folders are created as they are written; a command checks an explicit
    /// `--out` with [`check_output_file`] first, which refuses a missing folder).
    ///
    /// # Errors
    /// [`Error::Io`] naming `path` when it names a folder or an unusable name, or when the folder
    /// or the file cannot be created or opened.
    pub fn create(path: &Path, durability: Durability) -> Result<Self> {
        let target = resolve(path)?;
        let sink = match target.clone() {
            #[cfg(unix)]
            Target::Stdout => {
                use std::os::fd::AsFd;
                // Lines printed before are in stdout's own buffer: flush them first.
                let mut out = std::io::stdout();
                out.flush().map_err(|e| Error::io(path, &e))?;
                let fd = out
                    .as_fd()
                    .try_clone_to_owned()
                    .map_err(|e| Error::io(path, &e))?;
                Sink::InPlace(BufWriter::new(File::from(fd)))
            }
            Target::InPlace(p) | Target::Truncate(p) => {
                let truncate = matches!(target, Target::Truncate(_));
                let f = OpenOptions::new()
                    .write(true)
                    .truncate(truncate)
                    .open(&p)
                    .map_err(|e| Error::io(path, &e))?;
                Sink::InPlace(BufWriter::new(f))
            }
            Target::Replace(dest) => {
                let dir = parent_of(&dest);
                std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, &e))?;
                let name = dest
                    .file_name()
                    .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
                let prefix = format!(".{name}.sorofit-tmp-");
                let mut builder = tempfile::Builder::new();
                builder.prefix(&prefix);
                // tempfile creates owner-only (0600) files; an output should get the mode a
                // plain `File::create` gives it (0666 less the umask), so the group can read a
                // shared fit.
                #[cfg(unix)]
                {
                    use std::os::unix::fs::PermissionsExt;
                    builder.permissions(std::fs::Permissions::from_mode(0o666));
                }
                let tmp = builder.tempfile_in(dir).map_err(|e| Error::io(dir, &e))?;
                Sink::Atomic {
                    file: BufWriter::new(tmp),
                    dest,
                }
            }
        };
        Ok(Output {
            path: path.to_path_buf(),
            sink,
            durability,
        })
    }

    /// An [`Error::Io`] naming this output, for a failed `write!` into it.
    pub fn error(&self, err: &std::io::Error) -> Error {
        Error::io(&self.path, err)
    }

    /// Flushes the data and, for a file, syncs it to disk ([`Durability::PowerCut`]) and renames
    /// it over the target.
    ///
    /// # Errors
    /// [`Error::Io`] naming the path when a write, the sync or the rename fails (the temporary
    /// file is then removed).
    pub fn commit(self) -> Result<()> {
        let path = self.path;
        match self.sink {
            Sink::InPlace(mut w) => w.flush().map_err(|e| Error::io(&path, &e)),
            Sink::Atomic { file, dest } => {
                let tmp = file.into_inner().map_err(|e| Error::io(&path, e.error()))?;
                if self.durability == Durability::PowerCut {
                    tmp.as_file().sync_all().map_err(|e| Error::io(&path, &e))?;
                }
                tmp.persist(&dest).map_err(|e| Error::io(&path, &e.error))?;
                Ok(())
            }
        }
    }
}

impl Write for Output {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.sink {
            Sink::Atomic { file, .. } => file.write(buf),
            Sink::InPlace(w) => w.write(buf),
        }
    }

    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        match &mut self.sink {
            Sink::Atomic { file, .. } => file.write_all(buf),
            Sink::InPlace(w) => w.write_all(buf),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.sink {
            Sink::Atomic { file, .. } => file.flush(),
            Sink::InPlace(w) => w.flush(),
        }
    }
}

/// Writes `path` through an [`Output`]: `fill` streams the content into it, then it is
/// committed. A CSV of millions of rows never has to be held as one string.
///
/// # Errors
/// [`Error::Io`] naming `path` when it cannot be opened, a write in `fill` fails or the commit
/// fails; the target is then left as it was.
pub fn write_with(
    path: &Path,
    durability: Durability,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let mut out = Output::create(path, durability)?;
    fill(&mut out).map_err(|e| out.error(&e))?;
    out.commit()
}

/// Writes `bytes` to `path` safely (module docs; synced, [`Durability::PowerCut`]), creating
/// parent folders of a new file.
///
/// # Errors
/// [`Error::Io`] naming `path` when the folder cannot be created or the file written.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_with(path, Durability::PowerCut, |w| w.write_all(bytes))
}

/// Writes `value` as pretty JSON (with a final newline) to `path`, safely.
///
/// # Errors
/// [`Error::Io`] naming the file; [`Error::Invalid`] if `value` cannot be serialised.
pub fn write_json<T: serde::Serialize>(value: &T, path: &Path) -> Result<()> {
    let mut text =
        serde_json::to_string_pretty(value).map_err(|e| Error::Invalid(e.to_string()))?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

/// Checks, before any work, that `path` can take an output file (`--out`): a usable name, not
/// a folder (nor a link to one), in a folder that exists.
///
/// A missing folder is an error rather than created: `--out reslts/fit.json` with a typo would
/// otherwise put the result where nobody looks.
///
/// # Errors
/// [`Error::Io`] naming `path` and what is wrong with it.
pub fn check_output_file(path: &Path) -> Result<()> {
    let Target::Replace(dest) = resolve(path)? else {
        // Written in place: it exists, so its folder does.
        return Ok(());
    };
    let dir = parent_of(&dest);
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(_) => Err(Error::Io {
            path: path.to_path_buf(),
            message: format!("{} is not a folder", dir.display()),
        }),
        Err(e) if missing(&e) => Err(Error::Io {
            path: path.to_path_buf(),
            message: format!(
                "the folder {} does not exist (sorofit creates report folders, not the folder \
                 of an output file)",
                dir.display()
            ),
        }),
        Err(e) => Err(Error::io(dir, &e)),
    }
}

/// Checks, before any work, that `dir` can be (or become) a folder of outputs (`--report`,
/// `--out-dir`): a usable name, and either a folder already or a new path whose nearest
/// existing ancestor is a folder (missing folders are created when the outputs are written).
///
/// # Errors
/// [`Error::Io`] naming `dir` and what is wrong with it.
pub fn check_output_dir(dir: &Path) -> Result<()> {
    // `reports/` and `.` are fine names for a folder, unlike for a file.
    check_components(dir)?;
    for a in dir.ancestors().filter(|a| !a.as_os_str().is_empty()) {
        match std::fs::metadata(a) {
            Ok(m) if m.is_dir() => return Ok(()),
            Ok(_) => {
                return Err(Error::Io {
                    path: dir.to_path_buf(),
                    message: if a == dir {
                        "exists and is not a folder".into()
                    } else {
                        format!("{} exists and is not a folder", a.display())
                    },
                })
            }
            Err(e) if missing(&e) => {}
            Err(e) => return Err(Error::io(a, &e)),
        }
    }
    Ok(())
}

/// SHA-256 of `bytes` as lower-case hex (provenance of every input file).
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    format!("{:x}", Sha256::digest(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn writes_and_replaces() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub/out.json");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        // No temporary files are left behind.
        assert_eq!(names(p.parent().unwrap()), ["out.json"]);
    }

    #[cfg(unix)]
    #[test]
    fn output_gets_the_mode_of_a_plain_create() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("plain");
        std::fs::File::create(&plain).unwrap();
        let atomic = dir.path().join("atomic");
        write_atomic(&atomic, b"x").unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&atomic), mode(&plain));
    }

    #[test]
    fn nothing_replaces_the_target_until_commit_and_a_dropped_output_leaves_no_trace() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("fit.json");
        std::fs::write(&p, b"old").unwrap();
        let mut out = Output::create(&p, Durability::PowerCut).unwrap();
        out.write_all(b"new, half written").unwrap();
        out.flush().unwrap();
        // The temporary file is beside the target, under a name that says whose it is.
        let during = names(dir.path());
        assert_eq!(during.len(), 2, "{during:?}");
        assert!(
            during[0].starts_with(".fit.json.sorofit-tmp-"),
            "{during:?}"
        );
        drop(out);
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(names(dir.path()), ["fit.json"]);
    }

    #[test]
    fn a_failed_fill_leaves_the_old_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("run.csv");
        std::fs::write(&p, b"old").unwrap();
        let err = write_with(&p, Durability::Process, |w| {
            w.write_all(b"t [s]\n")?;
            Err(std::io::Error::other("disk on fire"))
        })
        .unwrap_err();
        assert!(err.to_string().contains("run.csv: disk on fire"), "{err}");
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(names(dir.path()), ["run.csv"]);
    }

    #[cfg(unix)]
    #[test]
    fn a_symlink_stays_a_link_and_its_target_is_replaced_in_the_target_folder() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a"), dir.path().join("b"));
        std::fs::create_dir_all(&a).unwrap();
        std::fs::create_dir_all(&b).unwrap();
        let target = b.join("real.json");
        std::fs::write(&target, b"old").unwrap();
        let link = a.join("link.json");
        // A relative link, resolved against the link's own folder.
        std::os::unix::fs::symlink("../b/real.json", &link).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        assert_eq!(names(&a), ["link.json"]);
        assert_eq!(names(&b), ["real.json"]);
    }

    #[cfg(unix)]
    #[test]
    fn a_dangling_symlink_creates_its_target_and_a_link_loop_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("link.csv");
        std::os::unix::fs::symlink("made.csv", &link).unwrap();
        write_atomic(&link, b"x").unwrap();
        assert_eq!(std::fs::read(dir.path().join("made.csv")).unwrap(), b"x");
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());

        let (l1, l2) = (dir.path().join("l1"), dir.path().join("l2"));
        std::os::unix::fs::symlink("l2", &l1).unwrap();
        std::os::unix::fs::symlink("l1", &l2).unwrap();
        let err = write_atomic(&l1, b"x").unwrap_err().to_string();
        assert!(err.contains("symbolic links"), "{err}");
    }

    #[cfg(unix)]
    #[test]
    fn dev_null_is_written_in_place_and_stays_a_device() {
        use std::os::unix::fs::FileTypeExt;
        let null = Path::new("/dev/null");
        write_atomic(null, b"discarded").unwrap();
        assert!(std::fs::metadata(null)
            .unwrap()
            .file_type()
            .is_char_device());
    }

    #[test]
    fn folders_and_unusable_names_are_refused_before_writing() {
        let dir = tempfile::tempdir().unwrap();
        let err = write_atomic(dir.path(), b"x").unwrap_err().to_string();
        assert!(err.contains("is a folder"), "{err}");
        let slash = format!("{}/new/", dir.path().display());
        let err = check_output_file(Path::new(&slash))
            .unwrap_err()
            .to_string();
        assert!(err.contains("does not end in a file name"), "{err}");
        let long = dir.path().join("x".repeat(300));
        let err = check_output_file(&long).unwrap_err().to_string();
        assert!(err.contains("300 bytes"), "{err}");
        assert!(check_output_file(Path::new("")).is_err());
    }

    #[test]
    fn an_output_file_needs_an_existing_folder_but_a_report_folder_is_created() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("f.txt");
        std::fs::write(&file, b"x").unwrap();
        check_output_file(&dir.path().join("new.json")).unwrap();
        check_output_file(&file).unwrap();
        let err = check_output_file(&dir.path().join("a/b/c.json"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("does not exist"), "{err}");
        let err = check_output_file(&file.join("c.json"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("is not a folder"), "{err}");

        check_output_dir(&dir.path().join("reports/new")).unwrap();
        check_output_dir(dir.path()).unwrap();
        let err = check_output_dir(&file.join("sub")).unwrap_err().to_string();
        assert!(err.contains("f.txt exists and is not a folder"), "{err}");
        let err = check_output_dir(&file).unwrap_err().to_string();
        assert!(err.contains("exists and is not a folder"), "{err}");
    }
}
