//! Who writes a dataset: the host (overridden by `BIMANUS_HOSTNAME`, so tests can play several
//! hosts on one machine) and the process. Staging folders and leases carry their owner, so a
//! run cleans up only its own host's dead processes and leaves other hosts' files alone, which
//! is what makes one dataset directory on a shared file system safe for many nodes.

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

/// Environment variable that overrides the host name used in staging and lease names.
pub const HOST_ENV: &str = "BIMANUS_HOSTNAME";

/// A writing process: host name and process id.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Owner {
    pub host: String,
    pub pid: u32,
}

/// The host name as a safe file name: `BIMANUS_HOSTNAME`, else the kernel's, else `localhost`.
pub fn host_name() -> String {
    let nonempty = |s: String| Some(s.trim().to_string()).filter(|s| !s.is_empty());
    let raw = std::env::var(HOST_ENV)
        .ok()
        .and_then(nonempty)
        .or_else(|| {
            std::fs::read_to_string("/proc/sys/kernel/hostname")
                .ok()
                .and_then(nonempty)
        })
        .or_else(|| std::env::var("HOSTNAME").ok().and_then(nonempty))
        .unwrap_or_else(|| "localhost".into());
    let safe: String = raw
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    safe.trim_start_matches('.').to_string()
}

impl Owner {
    /// This process on this host.
    pub fn current() -> Self {
        Self {
            host: host_name(),
            pid: std::process::id(),
        }
    }

    /// True when `self` is a process of `me`'s host, other than `me`, that no longer runs.
    /// Processes of other hosts are never called dead: their liveness cannot be seen from
    /// here. Without `/proc` nothing is called dead.
    pub fn is_dead_seen_by(&self, me: &Owner) -> bool {
        self.host == me.host
            && self.pid != me.pid
            && Path::new("/proc/self").exists()
            && !Path::new(&format!("/proc/{}", self.pid)).exists()
    }
}

impl std::fmt::Display for Owner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "process {} on host {}", self.pid, self.host)
    }
}

/// An exclusive claim on one piece of work (an object, the normalisation): a file created with
/// `create_new`, which is atomic on local and NFSv3+ file systems. Dropping it removes the file.
#[derive(Debug)]
pub struct Lease {
    path: PathBuf,
}

/// Who holds a lease that could not be taken.
#[derive(Clone, Debug)]
pub struct Held {
    pub path: PathBuf,
    /// `None` while the holder is still writing its name, or when the file is unreadable.
    pub by: Option<Owner>,
}

impl std::fmt::Display for Held {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.by {
            Some(o) => write!(
                f,
                "held by {o} ({}; delete it if that run is gone)",
                self.path.display()
            ),
            None => write!(f, "held by an unknown process ({})", self.path.display()),
        }
    }
}

/// A lease file that cannot be parsed (damaged by hand or by the file system) and is older
/// than this is taken over.
const UNREADABLE_LEASE_AGE: Duration = Duration::from_secs(30);

impl Lease {
    /// Takes the lease at `path`, or returns who holds it. A lease of a dead process of this
    /// host is taken over. The holder's name is written to `scratch` first and hard-linked to
    /// `path` (which fails when `path` exists), so a lease is never seen half written, even when
    /// its writer is killed; link(2) is atomic on local file systems and NFS alike.
    pub fn try_take(path: &Path, scratch: &Path, me: &Owner) -> Result<std::result::Result<Lease, Held>> {
        let dir = path.parent().expect("lease files have a parent");
        std::fs::create_dir_all(dir).map_err(|e| Error::write(dir, "the lease folder", e))?;
        let text = serde_json::to_vec(me).expect("owners serialise");
        std::fs::File::create(scratch)
            .and_then(|mut f| f.write_all(&text))
            .map_err(|e| Error::write(scratch, "a lease", e))?;
        let taken = Self::link_or_holder(path, scratch, me);
        let _ = std::fs::remove_file(scratch);
        taken
    }

    fn link_or_holder(path: &Path, scratch: &Path, me: &Owner) -> Result<std::result::Result<Lease, Held>> {
        for _ in 0..3 {
            match std::fs::hard_link(scratch, path) {
                Ok(()) => {
                    return Ok(Ok(Lease {
                        path: path.to_path_buf(),
                    }))
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let by = std::fs::read(path)
                        .ok()
                        .and_then(|b| serde_json::from_slice::<Owner>(&b).ok());
                    let stale = match &by {
                        Some(o) => o.is_dead_seen_by(me),
                        None => age(path).is_some_and(|a| a > UNREADABLE_LEASE_AGE),
                    };
                    if !stale {
                        return Ok(Err(Held {
                            path: path.to_path_buf(),
                            by,
                        }));
                    }
                    let _ = std::fs::remove_file(path);
                }
                Err(e) => return Err(Error::write(path, "a lease", e)),
            }
        }
        Ok(Err(Held {
            path: path.to_path_buf(),
            by: None,
        }))
    }

    /// Takes the lease at `path`, waiting up to `patience` for its holder to let go.
    pub fn take_waiting(
        path: &Path,
        scratch: &Path,
        me: &Owner,
        patience: Duration,
    ) -> Result<std::result::Result<Lease, Held>> {
        let start = std::time::Instant::now();
        loop {
            match Lease::try_take(path, scratch, me)? {
                Err(_) if start.elapsed() < patience => std::thread::sleep(Duration::from_millis(100)),
                other => return Ok(other),
            }
        }
    }
}

impl Drop for Lease {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

fn age(path: &Path) -> Option<Duration> {
    let modified = std::fs::metadata(path).ok()?.modified().ok()?;
    SystemTime::now().duration_since(modified).ok()
}
