//! An output folder claimed for one run: `--out` checked (a folder, creatable, writable,
//! not a kernel file system), created, and locked against a second run into it.
//!
//! The lock is a file, `.vbisweep.lock`, created exclusively (`O_EXCL`) and holding the
//! holder's process id and host. A second claim of the folder is refused, naming the
//! holder. A lock whose process is gone on this host (a run killed by SIGKILL or the power)
//! is taken over with a note; one written on another host (a shared file system) cannot be
//! checked and is refused, with the file to remove once that run is known to be dead. The
//! lock is removed when the run ends, by success, error, Ctrl-C or SIGTERM.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::error::{Error, InputError, Result};

/// The lock file's name inside the folder.
pub const LOCK_FILE: &str = ".vbisweep.lock";

/// Folders locked by this process, so that a forced exit (a second Ctrl-C) can unlock them.
static HELD: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// A claimed output folder; dropping it releases the lock.
#[derive(Debug)]
pub struct FolderLock {
    file: PathBuf,
    /// The folders the claim created, deepest first: removed again if the run left them
    /// empty (a refusal found after the claim leaves nothing behind).
    created: Vec<PathBuf>,
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.file);
        if let Ok(mut held) = HELD.lock() {
            held.retain(|f| f != &self.file);
        }
        // Fails, as it should, on a folder that holds anything.
        remove_empty(&self.created);
    }
}

/// Removes every lock this process holds (before `std::process::exit`, which runs no drops).
pub fn release_all() {
    if let Ok(held) = HELD.lock() {
        for f in held.iter() {
            let _ = std::fs::remove_file(f);
        }
    }
}

fn bad_out(out: &Path, expected: impl Into<String>) -> Error {
    Error::Input(InputError::new(
        "(command line)",
        "--out",
        out.display(),
        expected,
    ))
}

/// The kernel's file system an absolute path lies in, if any: no place for outputs.
fn kernel_file_system(absolute: &Path) -> Option<&'static str> {
    ["/proc", "/sys", "/dev"]
        .into_iter()
        .find(|k| absolute.starts_with(k))
}

/// Checks `--out` without creating anything: an existing folder, or a path whose nearest
/// existing ancestor is a folder; never inside /proc, /sys or /dev.
pub fn check_out(out: &Path) -> Result<()> {
    if out.as_os_str().is_empty() {
        return Err(bad_out(out, "a folder path"));
    }
    let absolute = std::path::absolute(out).unwrap_or_else(|_| out.to_path_buf());
    if let Some(kernel) = kernel_file_system(&absolute) {
        return Err(bad_out(
            out,
            format!("a folder on a file system for data, not under {kernel}"),
        ));
    }
    let mut p: &Path = &absolute;
    loop {
        match std::fs::metadata(p) {
            Ok(m) if m.is_dir() => return Ok(()),
            Ok(_) if p == absolute => {
                return Err(bad_out(out, "a folder (this is an existing file)"));
            }
            Ok(_) => {
                return Err(bad_out(
                    out,
                    format!("a folder path (the parent {} is a file)", p.display()),
                ));
            }
            Err(_) => match p.parent() {
                Some(parent) => p = parent,
                None => return Ok(()),
            },
        }
    }
}

/// Prepares an output file's path (`history --out`, `modes --export`, …): checked as
/// [`check_file`] does, and its folder created.
pub fn prepare_file(path: &Path, key: &str) -> Result<()> {
    check_file(path, key)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| {
            Error::Input(InputError::new(
                "(command line)",
                key,
                path.display(),
                format!("a file in a folder this user can create ({e})"),
            ))
        })?;
    }
    Ok(())
}

/// Checks an output file's path without creating anything: not a folder, not under /proc,
/// /sys or /dev, in a folder that exists or can be made. `key` is the option that named it.
pub fn check_file(path: &Path, key: &str) -> Result<()> {
    let bad = |expected: String| {
        Error::Input(InputError::new(
            "(command line)",
            key,
            path.display(),
            expected,
        ))
    };
    if path.as_os_str().is_empty() || path.is_dir() {
        return Err(bad("a file path (not a folder)".into()));
    }
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    if let Some(kernel) = kernel_file_system(&absolute) {
        return Err(bad(format!(
            "a file on a file system for data, not under {kernel}"
        )));
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        check_out(dir).map_err(|_| {
            bad(format!(
                "a path whose folder {} can be a folder",
                dir.display()
            ))
        })?;
    }
    Ok(())
}

/// Claims `out` for this run: checks it, creates it and takes its lock.
pub fn claim(out: &Path) -> Result<FolderLock> {
    check_out(out)?;
    let created: Vec<PathBuf> = out
        .ancestors()
        .take_while(|d| !d.as_os_str().is_empty() && !d.exists())
        .map(Path::to_path_buf)
        .collect();
    std::fs::create_dir_all(out)
        .map_err(|e| bad_out(out, format!("a folder this user can create ({e})")))?;
    let file = out.join(LOCK_FILE);
    if let Err(e) = take_lock(out, &file) {
        remove_empty(&created);
        return Err(e);
    }
    if let Ok(mut held) = HELD.lock() {
        held.push(file.clone());
    }
    Ok(FolderLock { file, created })
}

/// Creates `file` exclusively with this process's id and host; a lock left by a process
/// that no longer runs on this host is taken over once.
fn take_lock(out: &Path, file: &Path) -> Result<()> {
    for attempt in 0..2 {
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(file)
        {
            Ok(mut f) => {
                let _ = writeln!(f, "{} {}", std::process::id(), host());
                return Ok(());
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && attempt == 0 => {
                let text = std::fs::read_to_string(file).unwrap_or_default();
                let mut words = text.split_whitespace();
                let pid: Option<u32> = words.next().and_then(|w| w.parse().ok());
                let holder_host = words.next().unwrap_or("").to_string();
                let here = holder_host == host();
                match pid {
                    Some(pid) if here && pid != std::process::id() && !alive(pid) => {
                        eprintln!(
                            "note: {} was left by process {pid}, which no longer runs; taking it over",
                            file.display()
                        );
                        let _ = std::fs::remove_file(file);
                    }
                    // An unreadable or empty lock is being written right now, or is damaged:
                    // either way it is not ours to take.
                    _ => {
                        let holder = match pid {
                            Some(pid) if here => format!("process {pid}"),
                            Some(pid) => format!("process {pid} on host {holder_host}"),
                            None => "another run".into(),
                        };
                        return Err(bad_out(
                            out,
                            format!(
                                "a folder no other run is writing: {holder} holds {} (wait for it, or choose another --out; if that run is dead, remove the file)",
                                file.display()
                            ),
                        ));
                    }
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                return Err(bad_out(
                    out,
                    format!(
                        "a folder no other run is writing: another run took {} first",
                        file.display()
                    ),
                ));
            }
            Err(e) => {
                return Err(bad_out(out, format!("a folder this user can write ({e})")));
            }
        }
    }
    unreachable!("the loop returns on its second attempt")
}

fn remove_empty(created: &[PathBuf]) {
    for d in created {
        let _ = std::fs::remove_dir(d);
    }
}

/// This machine's name, as the lock records it (never empty, never with whitespace).
fn host() -> String {
    let name = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .unwrap_or_default();
    let name: String = name.split_whitespace().collect();
    if name.is_empty() {
        "localhost".into()
    } else {
        name
    }
}

/// Whether process `pid` exists on this host.
fn alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(pid) = libc::pid_t::try_from(pid) else {
            return false;
        };
        // SAFETY: signal 0 sends nothing; it only asks whether the process exists.
        let r = unsafe { libc::kill(pid, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

pub use crate::config::plot_spec::plain_name;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_claim_is_refused_and_a_dead_holder_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run");
        let lock = claim(&out).unwrap();
        let e = claim(&out).unwrap_err().to_string();
        assert!(e.contains(&std::process::id().to_string()), "{e}");
        assert!(e.contains("--out"), "{e}");
        drop(lock);
        // The claim made the folder, and the run left it empty: it is gone with the lock.
        assert!(!out.exists());
        std::fs::create_dir(&out).unwrap();
        let lock = claim(&out).unwrap();
        drop(lock);
        assert!(out.is_dir() && !out.join(LOCK_FILE).exists());
        // A process id that cannot exist (above Linux's pid_max limit of 2^22).
        std::fs::write(out.join(LOCK_FILE), format!("99999999 {}\n", host())).unwrap();
        let lock = claim(&out).unwrap();
        assert!(
            std::fs::read_to_string(out.join(LOCK_FILE))
                .unwrap()
                .starts_with(&std::process::id().to_string())
        );
        drop(lock);
        // Another host's lock cannot be checked, so it holds.
        std::fs::write(out.join(LOCK_FILE), "1 some-other-host\n").unwrap();
        let e = claim(&out).unwrap_err().to_string();
        assert!(e.contains("some-other-host"), "{e}");
    }

    #[test]
    fn out_must_be_a_folder_outside_the_kernel_file_systems() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("f");
        std::fs::write(&file, "x").unwrap();
        for bad in [
            file.clone(),
            file.join("sub"),
            "/proc/vbisweep".into(),
            "/proc".into(),
        ] {
            let e = claim(&bad).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{bad:?}: {e}");
        }
    }

    #[test]
    fn names_stay_inside_the_folder() {
        for bad in [
            "",
            "../victim",
            "/tmp/x",
            "a/b",
            ".hidden",
            "..",
            "a\nb",
            "a\\b",
        ] {
            assert!(plain_name(bad).is_err(), "{bad:?}");
        }
        for good in ["plot-daf-speed_ratio", "fig 10", "daf…"] {
            assert!(plain_name(good).is_ok(), "{good:?}");
        }
    }
}
