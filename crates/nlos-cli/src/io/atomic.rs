//! Outputs that never destroy what the user has: path checks before any work, atomic
//! replacement, all-or-nothing multi-output runs, and clean interrupts.
//!
//! - [`Outputs`] checks every output path of a run before it computes: a file name in an
//!   existing directory, not a directory, not a block device or socket, not an input of the run
//!   (same file by device and inode, so `./in.npy`, a symbolic link or a hard link to the input
//!   are caught too, and an NPY capture's JSON sidecar counts as an input), and not another
//!   output of the same run.
//! - [`write_atomic`] is the one place files are written. A regular target is written to a
//!   temporary file `.{name}.tmp.{pid}.{n}` beside it, fsynced and renamed over the target; a
//!   character device or FIFO (`/dev/null`, `/dev/stdout`, a pipe) is written directly, so the
//!   device node is never replaced by a regular file.
//! - A [`Transaction`] (one per command run) holds every renamed-to-be temporary until
//!   [`Transaction::commit`], which renames them one after the other with the interrupt handler
//!   locked out: an interrupted or failed run leaves the old set of files or the new set, never
//!   a mix (only a SIGKILL or a power cut inside the renames themselves, microseconds, can
//!   split a set).
//! - [`install_signal_handlers`]: SIGINT and SIGTERM remove every temporary file and exit with
//!   130 and 143.

use std::ffi::OsString;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

/// Temporaries alive in this process, and the staged renames of the open transaction.
#[derive(Debug, Default)]
struct State {
    /// Every temporary file created and not yet renamed or removed.
    temps: Vec<PathBuf>,
    /// `(temporary, target)` renames waiting for [`Transaction::commit`], when one is open.
    staged: Option<Vec<(PathBuf, PathBuf)>>,
}

static STATE: Mutex<State> = Mutex::new(State {
    temps: Vec::new(),
    staged: None,
});

fn state() -> MutexGuard<'static, State> {
    // A panic while holding the lock leaves consistent data (plain pushes and removals).
    STATE.lock().unwrap_or_else(|e| e.into_inner())
}

/// How a path is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// Absent or a regular file: temporary file and rename.
    Regular,
    /// Character device or FIFO: written in place.
    Stream,
}

/// Classifies `path` (following symbolic links); refuses what cannot be an output.
fn kind(path: &Path) -> io::Result<Kind> {
    match fs::metadata(path) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(Kind::Regular),
        Err(e) => Err(e),
        Ok(m) => {
            let t = m.file_type();
            if t.is_file() {
                return Ok(Kind::Regular);
            }
            if t.is_dir() {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidInput,
                    "is a directory",
                ));
            }
            #[cfg(unix)]
            {
                use std::os::unix::fs::FileTypeExt;
                if t.is_char_device() || t.is_fifo() {
                    return Ok(Kind::Stream);
                }
                if t.is_block_device() {
                    return Err(io::Error::new(
                        io::ErrorKind::InvalidInput,
                        "is a block device (refused: writing would overwrite the device)",
                    ));
                }
                if t.is_socket() {
                    return Err(io::Error::new(io::ErrorKind::InvalidInput, "is a socket"));
                }
            }
            Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "is not a regular file, a character device or a FIFO",
            ))
        }
    }
}

/// The directory a temporary for `path` goes into, and the file name.
fn dir_and_name(path: &Path) -> io::Result<(&Path, &std::ffi::OsStr)> {
    let name = path.file_name().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            "path does not name a file (no file name component)",
        )
    })?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    Ok((dir, name))
}

/// Creates a new, registered temporary file beside `path` (removed by an interrupt, a failed
/// write or a dropped transaction).
pub fn create_temp(path: &Path) -> io::Result<(PathBuf, fs::File)> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let (dir, name) = dir_and_name(path)?;
    let mut attempt = 0;
    loop {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let mut tmp_name = OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".tmp.{}.{n}", std::process::id()));
        let tmp = dir.join(tmp_name);
        // Registered before it exists, so that an interrupt between the two removes it.
        state().temps.push(tmp.clone());
        match fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
        {
            Ok(file) => return Ok((tmp, file)),
            Err(e) => {
                unregister(&tmp);
                // A stale file from a crashed run with the same pid: try the next name.
                if e.kind() == io::ErrorKind::AlreadyExists && attempt < 100 {
                    attempt += 1;
                } else {
                    return Err(e);
                }
            }
        }
    }
}

fn unregister(tmp: &Path) {
    let mut s = state();
    if let Some(i) = s.temps.iter().position(|p| p == tmp) {
        s.temps.swap_remove(i);
    }
}

/// Removes a temporary made by [`create_temp`] (after a failed write).
pub fn discard_temp(tmp: &Path) {
    let _ = fs::remove_file(tmp);
    unregister(tmp);
}

/// Puts a complete, synced temporary in place of `target`: now, or at the commit of the open
/// [`Transaction`].
pub fn finish_temp(tmp: &Path, target: &Path) -> io::Result<()> {
    let mut s = state();
    if let Some(staged) = s.staged.as_mut() {
        // Two writes to one file in a run: the first result would be lost without a word.
        let norm = normalised(target);
        if let Some((_, t)) = staged
            .iter()
            .find(|(_, t)| t == target || (norm.is_some() && normalised(t) == norm))
        {
            let msg = format!(
                "{} is written twice by this run (also as {}): each output needs its own path",
                target.display(),
                t.display()
            );
            drop(s);
            discard_temp(tmp);
            return Err(io::Error::new(io::ErrorKind::InvalidInput, msg));
        }
        staged.push((tmp.to_path_buf(), target.to_path_buf()));
        return Ok(());
    }
    let r = fs::rename(tmp, target);
    if r.is_err() {
        let _ = fs::remove_file(tmp);
    }
    s.temps.retain(|p| p != tmp);
    drop(s);
    if r.is_ok() {
        sync_dir(target);
    }
    r
}

/// Replaces the file at `path` with `bytes` atomically (or writes a character device / FIFO
/// in place); see the module docs. On error an existing target is left untouched and the
/// temporary file is removed. A symbolic link at `path` to a regular file is replaced, not
/// followed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let k = kind(path)?;
    if k == Kind::Regular
        && let Some(input) = written_input(path)
    {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("refusing to overwrite {input}, which this run reads"),
        ));
    }
    if k == Kind::Stream {
        let mut f = fs::OpenOptions::new().write(true).open(path)?;
        f.write_all(bytes)?;
        return f.flush();
    }
    let (tmp, mut file) = create_temp(path)?;
    let written = file
        .write_all(bytes)
        .and_then(|()| file.flush())
        .and_then(|()| file.sync_all());
    drop(file);
    match written {
        Ok(()) => finish_temp(&tmp, path),
        Err(e) => {
            discard_temp(&tmp);
            Err(e)
        }
    }
}

/// Where `target`'s newest content is during this run: the temporary staged for it in the open
/// [`Transaction`] (the last one, if it was written more than once), else `target` itself. For a
/// command that reads back what it wrote before committing (`nlos paper all`).
pub fn current_path(target: &Path) -> PathBuf {
    state()
        .staged
        .as_ref()
        .and_then(|v| v.iter().rev().find(|(_, t)| t == target))
        .map_or_else(|| target.to_path_buf(), |(tmp, _)| tmp.clone())
}

/// The targets staged so far in the open [`Transaction`] (none without one), in order.
pub fn staged_targets() -> Vec<PathBuf> {
    state()
        .staged
        .as_ref()
        .map(|v| v.iter().map(|(_, t)| t.clone()).collect())
        .unwrap_or_default()
}

/// Makes a rename into `target`'s directory durable where the platform allows it (best
/// effort).
fn sync_dir(target: &Path) {
    #[cfg(unix)]
    if let Ok((dir, _)) = dir_and_name(target)
        && let Ok(d) = fs::File::open(dir)
    {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = target;
}

/// All-or-nothing outputs of one run: every [`write_atomic`] between [`Transaction::begin`] and
/// [`Transaction::commit`] is staged; dropping the transaction uncommitted (an error, a panic)
/// removes the staged temporaries and leaves the old files. One open at a time per process.
#[derive(Debug)]
pub struct Transaction {
    open: bool,
}

impl Transaction {
    /// Opens the process's transaction. Fails if one is already open.
    pub fn begin() -> io::Result<Self> {
        let mut s = state();
        if s.staged.is_some() {
            return Err(io::Error::other("an output transaction is already open"));
        }
        s.staged = Some(Vec::new());
        Ok(Self { open: true })
    }

    /// The targets staged so far, in order.
    pub fn staged(&self) -> Vec<PathBuf> {
        state()
            .staged
            .as_ref()
            .map(|v| v.iter().map(|(_, t)| t.clone()).collect())
            .unwrap_or_default()
    }

    /// Renames every staged temporary onto its target, holding the lock that the interrupt
    /// handler needs, so that an interrupt waits for the set to be complete. On a failed rename
    /// the remaining temporaries are removed and the error says which targets were already
    /// replaced.
    pub fn commit(mut self) -> io::Result<()> {
        self.open = false;
        let mut s = state();
        let staged = s.staged.take().unwrap_or_default();
        let mut done: Vec<&Path> = Vec::new();
        let mut result = Ok(());
        for (tmp, target) in &staged {
            if result.is_err() {
                let _ = fs::remove_file(tmp);
                continue;
            }
            match fs::rename(tmp, target) {
                Ok(()) => done.push(target),
                Err(e) => {
                    let _ = fs::remove_file(tmp);
                    let list: Vec<String> = done.iter().map(|p| p.display().to_string()).collect();
                    result = Err(io::Error::new(
                        e.kind(),
                        format!(
                            "{}: cannot rename the finished output into place ({e}); already \
                             replaced: [{}]",
                            target.display(),
                            list.join(", ")
                        ),
                    ));
                }
            }
        }
        for (tmp, _) in &staged {
            s.temps.retain(|p| p != tmp);
        }
        drop(s);
        for t in done {
            sync_dir(t);
        }
        result
    }
}

impl Drop for Transaction {
    fn drop(&mut self) {
        if self.open {
            let mut s = state();
            for (tmp, _) in s.staged.take().unwrap_or_default() {
                let _ = fs::remove_file(&tmp);
                s.temps.retain(|p| p != &tmp);
            }
        }
    }
}

/// Removes every temporary file of this process (the interrupt path).
pub fn remove_all_temps() {
    let mut s = state();
    for p in s.temps.drain(..) {
        let _ = fs::remove_file(p);
    }
    s.staged = None;
}

/// Installs handlers for SIGINT and SIGTERM that remove every temporary file and exit with
/// `128 + signal` (130, 143), after an output commit in progress has finished.
#[cfg(unix)]
pub fn install_signal_handlers() -> io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
    std::thread::Builder::new()
        .name("nlos-signals".into())
        .spawn(move || {
            if let Some(sig) = signals.forever().next() {
                remove_all_temps();
                let name = if sig == SIGINT { "SIGINT" } else { "SIGTERM" };
                let _ = writeln!(
                    io::stderr(),
                    "nlos: interrupted ({name}): temporary files removed, no output replaced \
                     by this run's partial results"
                );
                std::process::exit(128 + sig);
            }
        })?;
    Ok(())
}

/// Installs nothing where there are no POSIX signals.
#[cfg(not(unix))]
pub fn install_signal_handlers() -> io::Result<()> {
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Output path checks

/// Identity of an existing file: device and inode (follows symbolic links).
#[cfg(unix)]
fn file_id(path: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
}

#[cfg(not(unix))]
fn file_id(_path: &Path) -> Option<(u64, u64)> {
    None
}

/// `path` made absolute with its directory's symbolic links resolved (the file name itself
/// kept), for comparing paths that may not exist yet.
fn normalised(path: &Path) -> Option<PathBuf> {
    let (dir, name) = dir_and_name(path).ok()?;
    Some(fs::canonicalize(dir).ok()?.join(name))
}

/// One path a run reads or writes, as compared.
#[derive(Debug, Clone)]
struct Entry {
    /// `--output`, `input`, `the input's sidecar`, ...
    label: String,
    path: PathBuf,
    id: Option<(u64, u64)>,
    norm: Option<PathBuf>,
}

impl Entry {
    fn new(label: &str, path: &Path) -> Self {
        Self {
            label: label.to_string(),
            path: path.to_path_buf(),
            id: file_id(path),
            norm: normalised(path),
        }
    }

    fn same_file(&self, other: &Entry) -> bool {
        (self.id.is_some() && self.id == other.id)
            || (self.norm.is_some() && self.norm == other.norm)
    }
}

/// Why an output path is refused.
#[derive(Debug, thiserror::Error)]
#[error("invalid {flag} {}: {why}", path.display())]
pub struct OutputPathError {
    /// The flag that named it.
    pub flag: String,
    /// The path.
    pub path: PathBuf,
    /// What is wrong, in words.
    pub why: String,
}

/// The inputs and outputs of one run, checked as they are added (see the module docs).
#[derive(Debug, Default)]
pub struct Outputs {
    inputs: Vec<Entry>,
    outputs: Vec<Entry>,
    stdout_taken: Option<String>,
}

impl Outputs {
    /// No paths yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Records a file the run reads (`label` names it in messages, e.g. `"the input"`).
    pub fn input(&mut self, label: &str, path: &Path) -> &mut Self {
        self.inputs.push(Entry::new(label, path));
        self
    }

    /// Checks and records output `path` of flag `flag`. `-` is standard output (once per run).
    pub fn output(&mut self, flag: &str, path: &Path) -> Result<&mut Self, OutputPathError> {
        let err = |why: String| OutputPathError {
            flag: flag.to_string(),
            path: path.to_path_buf(),
            why,
        };
        if path == Path::new("-") {
            if let Some(other) = &self.stdout_taken {
                return Err(err(format!(
                    "standard output is already taken by {other}; give one of them a file"
                )));
            }
            self.stdout_taken = Some(flag.to_string());
            return Ok(self);
        }
        let (dir, _) = dir_and_name(path).map_err(|_| err("not a file path".into()))?;
        if !dir.is_dir() {
            return Err(err(format!(
                "the directory {} does not exist",
                dir.display()
            )));
        }
        let k = kind(path).map_err(|e| err(e.to_string()))?;
        let e = Entry::new(flag, path);
        for i in &self.inputs {
            if e.same_file(i) {
                return Err(err(format!(
                    "it is {} ({}): refusing to overwrite what this run reads",
                    i.label,
                    i.path.display()
                )));
            }
        }
        if k == Kind::Regular {
            for o in &self.outputs {
                if e.same_file(o) {
                    return Err(err(format!(
                        "the same file is also given for {} ({}): each output needs its own path",
                        o.label,
                        o.path.display()
                    )));
                }
            }
        }
        self.outputs.push(e);
        Ok(self)
    }
}

/// The paths of this process's run: inputs noted by the readers and the commands, outputs
/// checked by the commands.
static RUN: Mutex<Outputs> = Mutex::new(Outputs {
    inputs: Vec::new(),
    outputs: Vec::new(),
    stdout_taken: None,
});

fn run() -> MutexGuard<'static, Outputs> {
    RUN.lock().unwrap_or_else(|e| e.into_inner())
}

/// Notes that this process reads `path` (`label` names it in messages): no output of the run
/// may replace it, and [`write_atomic`] refuses to.
pub fn note_input(label: &str, path: &Path) {
    run().input(label, path);
}

/// Checks output `path` of `flag` against the inputs noted so far and the outputs already
/// checked in this process ([`Outputs::output`]), and records it.
pub fn check_output(flag: &str, path: &Path) -> Result<(), OutputPathError> {
    run().output(flag, path).map(|_| ())
}

/// The noted input that `path` is, if any (checked by every write).
fn written_input(path: &Path) -> Option<String> {
    let e = Entry::new("", path);
    run()
        .inputs
        .iter()
        .find(|i| e.same_file(i))
        .map(|i| format!("{} ({})", i.label, i.path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scratch directory, uniquely named and removed on drop, also when the test panics.
    fn tmpdir(name: &str) -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix(&format!("nlos-atomic-{name}-"))
            .tempdir()
            .unwrap()
    }

    #[test]
    fn refuses_inputs_links_and_duplicates() {
        let dir = tmpdir("paths");
        let d = dir.path();
        let input = d.join("in.npy");
        fs::write(&input, b"data").unwrap();
        let link = d.join("link.npy");
        let hard = d.join("hard.npy");
        #[cfg(unix)]
        std::os::unix::fs::symlink(&input, &link).unwrap();
        fs::hard_link(&input, &hard).unwrap();
        let dotted = d.join(".").join("in.npy");
        let mut o = Outputs::new();
        o.input("the input", &input);
        for p in [&input, &dotted, &hard] {
            let e = o.output("--output", p).unwrap_err().to_string();
            assert!(e.contains("refusing to overwrite"), "{e}");
        }
        #[cfg(unix)]
        assert!(o.output("--output", &link).is_err());
        o.output("--output", &d.join("out.npy")).unwrap();
        let e = o
            .output("--complex", &d.join(".").join("out.npy"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("also given for --output"), "{e}");
        o.output("--json", Path::new("-")).unwrap();
        assert!(o.output("--report", Path::new("-")).is_err());
        // Character devices may repeat and are never "the same output".
        o.output("--exr", Path::new("/dev/null")).unwrap();
        o.output("--mip", Path::new("/dev/null")).unwrap();
        assert!(o.output("--x", d).is_err());
        assert!(o.output("--x", &d.join("missing").join("f")).is_err());
    }

    #[test]
    fn devices_are_written_in_place_not_replaced() {
        write_atomic(Path::new("/dev/null"), b"hello").unwrap();
        let m = fs::metadata("/dev/null").unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            assert!(m.file_type().is_char_device());
        }
        let _ = m;
    }
}
