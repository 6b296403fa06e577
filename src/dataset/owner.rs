//! Who writes a dataset: the host (overridden by `BIMANUS_HOSTNAME`, so tests can play several
//! hosts on one machine), the kernel's boot id, the pid namespace, the process id and a random
//! run token. Staging folders and leases carry their owner; a run calls another dead only when
//! it shares host, boot and pid namespace and its pid is gone, so containers that share a host
//! name but not a pid namespace never take each other's work. Everything else is freed by the
//! lease heartbeat: a lease not refreshed for the lease timeout is taken over, on any host.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, SystemTime};

/// Environment variable that overrides the host name used in staging and lease names.
pub const HOST_ENV: &str = "BIMANUS_HOSTNAME";
/// Test-only: overrides the pid namespace, so a test can play containers sharing a host name.
pub const PID_NAMESPACE_ENV: &str = "BIMANUS_TEST_PID_NAMESPACE";
/// How long a lease may go without a heartbeat before another run takes it over, by default.
pub const DEFAULT_LEASE_TIMEOUT: Duration = Duration::from_secs(600);
/// A holder whose lease was refreshed this recently is taken to be working on it.
const LIVE_HEARTBEAT: Duration = Duration::from_secs(30);

/// A writing process: host, boot, pid namespace, pid and run token.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Owner {
    pub host: String,
    pub pid: u32,
    /// `/proc/sys/kernel/random/boot_id`; empty when unknown (and in older versions' records).
    #[serde(default)]
    pub boot_id: String,
    /// The pid namespace (`readlink /proc/self/ns/pid`); empty when unknown.
    #[serde(default)]
    pub pid_namespace: String,
    /// Random, one per process: tells runs apart that share everything else.
    #[serde(default)]
    pub token: String,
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
        .take(64)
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

fn pid_namespace() -> String {
    std::env::var(PID_NAMESPACE_ENV)
        .ok()
        .or_else(|| {
            std::fs::read_link("/proc/self/ns/pid")
                .ok()
                .map(|p| p.display().to_string())
        })
        .unwrap_or_default()
}

/// 16 random hex digits from the kernel, else from the clock and pid.
fn run_token() -> String {
    let mut bytes = [0u8; 8];
    let random = std::fs::File::open("/dev/urandom").and_then(|mut f| std::io::Read::read_exact(&mut f, &mut bytes));
    if random.is_err() {
        let now = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .unwrap_or_default();
        let seed = format!("{now:?}{}", std::process::id());
        return super::sha256_hex(seed.as_bytes())[..16].to_string();
    }
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

impl Owner {
    /// This process on this host (the same value for the whole process).
    pub fn current() -> Self {
        static CURRENT: std::sync::OnceLock<Owner> = std::sync::OnceLock::new();
        let base = CURRENT.get_or_init(|| Self {
            host: String::new(),
            pid: std::process::id(),
            boot_id: std::fs::read_to_string("/proc/sys/kernel/random/boot_id")
                .map(|s| s.trim().to_string())
                .unwrap_or_default(),
            pid_namespace: pid_namespace(),
            token: run_token(),
        });
        Self {
            host: host_name(),
            ..base.clone()
        }
    }

    /// True when `self` shares `me`'s host, boot and pid namespace (all known), so that its
    /// pid can be looked up here.
    pub fn shares_pids_with(&self, me: &Owner) -> bool {
        self.host == me.host
            && !me.boot_id.is_empty()
            && !me.pid_namespace.is_empty()
            && self.boot_id == me.boot_id
            && self.pid_namespace == me.pid_namespace
    }

    /// True when `self` is another run than `me` that shares its pids and no longer runs:
    /// its pid is gone, or is `me`'s own. Anything else is left to the lease timeout.
    pub fn is_dead_seen_by(&self, me: &Owner) -> bool {
        self.token != me.token && self.shares_pids_with(me) && pid_gone(self.pid, me)
    }

    /// The name of this run's staging folder below `.staging/<host>/`: pid, a short key of
    /// boot id and pid namespace, and token.
    pub fn staging_name(&self) -> String {
        format!("{}.{}.{}", self.pid, self.machine_key(), self.token)
    }

    /// True when `name` is a staging folder (of `me`'s host) of a run [`Owner::is_dead_seen_by`]
    /// `me` would call dead. A bare pid, as older versions named it, counts as `me`'s boot and
    /// namespace, as they assumed.
    pub fn staging_is_dead(name: &str, me: &Owner) -> bool {
        let parts: Vec<&str> = name.split('.').collect();
        match parts[..] {
            [pid] => pid.parse().is_ok_and(|pid| pid != me.pid && pid_gone(pid, me)),
            [pid, key, token] => {
                token != me.token
                    && key == me.machine_key()
                    && !me.boot_id.is_empty()
                    && !me.pid_namespace.is_empty()
                    && pid.parse().is_ok_and(|pid| pid_gone(pid, me))
            }
            _ => false,
        }
    }

    fn machine_key(&self) -> String {
        let both = format!("{}\n{}", self.boot_id, self.pid_namespace);
        super::sha256_hex(both.as_bytes())[..12].to_string()
    }
}

/// True when `pid`, of `me`'s pid namespace, no longer runs (or is `me`'s own, so the run that
/// had it has ended). Without `/proc` nothing is called gone.
fn pid_gone(pid: u32, me: &Owner) -> bool {
    pid == me.pid || (Path::new("/proc/self").exists() && !Path::new(&format!("/proc/{pid}")).exists())
}

impl std::fmt::Display for Owner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "process {} on host {}", self.pid, self.host)?;
        if !self.token.is_empty() {
            write!(f, " (run {})", self.token)?;
        }
        Ok(())
    }
}

/// An exclusive claim on one piece of work (an object, the normalisation): a file created
/// exclusively, whose modification time a background thread refreshes while it is held.
/// Dropping it stops the heartbeat and removes the file, if it is still this run's.
#[derive(Debug)]
pub struct Lease {
    path: PathBuf,
    text: Vec<u8>,
    stop: Option<mpsc::Sender<()>>,
    heartbeat: Option<std::thread::JoinHandle<()>>,
}

/// Who holds a lease that could not be taken.
#[derive(Clone, Debug)]
pub struct Held {
    pub path: PathBuf,
    /// `None` while the holder is still writing its name, or when the file is unreadable.
    pub by: Option<Owner>,
    /// Time since the holder last refreshed it.
    pub age: Option<Duration>,
    /// The timeout after which it is taken over.
    pub timeout: Duration,
}

impl Held {
    /// True when the holder refreshed the lease recently enough to be taken as working.
    pub fn is_live(&self) -> bool {
        self.age.is_some_and(|a| a <= LIVE_HEARTBEAT.min(self.timeout))
    }
}

impl std::fmt::Display for Held {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.by {
            Some(o) => write!(f, "{} is held by {o}", self.path.display())?,
            None => write!(f, "{} is held by an unknown process", self.path.display())?,
        }
        if let Some(a) = self.age {
            write!(f, ", last refreshed {} s ago", a.as_secs())?;
        }
        write!(
            f,
            "; it is taken over once not refreshed for {} s (--lease-timeout), or release it now with \
             `rm {}` if that run is gone",
            self.timeout.as_secs(),
            shell_quote(&self.path)
        )
    }
}

/// `path` in single quotes for a POSIX shell.
fn shell_quote(path: &Path) -> String {
    format!("'{}'", path.display().to_string().replace('\'', r"'\''"))
}

/// A lease file that cannot be parsed (damaged by hand or by the file system) and is older
/// than this (or the lease timeout, if shorter) is taken over.
const UNREADABLE_LEASE_AGE: Duration = Duration::from_secs(30);

/// How often a held lease is refreshed: a quarter of the timeout, at most every 10 s.
fn heartbeat_interval(timeout: Duration) -> Duration {
    (timeout / 4).clamp(Duration::from_millis(50), Duration::from_secs(10))
}

impl Lease {
    /// Takes the lease at `path`, or returns who holds it. A lease of a dead run (see
    /// [`Owner::is_dead_seen_by`]) or one not refreshed for `timeout` is taken over. The
    /// holder's name is published with [`create_exclusive`](super::io::create_exclusive), so
    /// two processes never both take it.
    pub fn try_take(
        path: &Path,
        scratch: &Path,
        me: &Owner,
        timeout: Duration,
    ) -> Result<std::result::Result<Lease, Held>> {
        let dir = path.parent().expect("lease files have a parent");
        std::fs::create_dir_all(dir).map_err(|e| Error::write(dir, "the lease folder", e))?;
        let text = serde_json::to_vec(me).expect("owners serialise");
        for _ in 0..3 {
            if super::io::create_exclusive(path, scratch, &text, "a lease")? {
                return Ok(Ok(Lease::hold(path, text, timeout)));
            }
            let Some((held, seen)) = read_held(path, timeout) else {
                continue;
            };
            let stale = match (&held.by, held.age) {
                (Some(o), _) if o.is_dead_seen_by(me) => true,
                (Some(_), age) => age.is_some_and(|a| a > timeout),
                (None, age) => age.is_some_and(|a| a > UNREADABLE_LEASE_AGE.min(timeout)),
            };
            if !stale || !take_over(path, scratch, &seen) {
                return Ok(Err(held));
            }
        }
        Ok(Err(Lease::holder(path, timeout).unwrap_or(Held {
            path: path.to_path_buf(),
            by: None,
            age: None,
            timeout,
        })))
    }

    /// Who holds the lease at `path`, `None` when nobody does.
    pub fn holder(path: &Path, timeout: Duration) -> Option<Held> {
        read_held(path, timeout).map(|(held, _)| held)
    }

    fn hold(path: &Path, text: Vec<u8>, timeout: Duration) -> Lease {
        let (stop, stopped) = mpsc::channel::<()>();
        let (file, mine) = (path.to_path_buf(), text.clone());
        let every = heartbeat_interval(timeout);
        let heartbeat = std::thread::Builder::new()
            .name("lease heartbeat".into())
            .spawn(move || {
                while let Err(mpsc::RecvTimeoutError::Timeout) = stopped.recv_timeout(every) {
                    if std::fs::read(&file).ok().as_ref() != Some(&mine) {
                        return;
                    }
                    let _ = std::fs::File::options()
                        .write(true)
                        .open(&file)
                        .and_then(|f| f.set_modified(SystemTime::now()));
                }
            })
            .ok();
        Lease {
            path: path.to_path_buf(),
            text,
            stop: Some(stop),
            heartbeat,
        }
    }

    /// True while the lease file still names this run (another run may have taken it over
    /// after this one's heartbeat stopped, for example while the machine was suspended).
    pub fn is_held(&self) -> bool {
        std::fs::read(&self.path).ok().as_ref() == Some(&self.text)
    }
}

/// A lease file's bytes and modification time, as read.
type Seen = (Vec<u8>, Option<SystemTime>);

/// What a lease file holds: its holder, and what was read.
fn read_held(path: &Path, timeout: Duration) -> Option<(Held, Seen)> {
    let bytes = std::fs::read(path).ok()?;
    let time = modified(path);
    let held = Held {
        path: path.to_path_buf(),
        by: serde_json::from_slice::<Owner>(&bytes).ok(),
        age: time.map(|t| SystemTime::now().duration_since(t).unwrap_or_default()),
        timeout,
    };
    Some((held, (bytes, time)))
}

/// Moves the stale lease at `path` aside and removes it, unless what was moved is no longer
/// what was judged stale (`seen`: its bytes and time), in which case it is put back. Removing
/// in place could delete a lease another run took over meanwhile.
fn take_over(path: &Path, scratch: &Path, seen: &Seen) -> bool {
    let aside = scratch.with_extension("stale");
    if std::fs::rename(path, &aside).is_err() {
        return true;
    }
    let same = std::fs::read(&aside).ok().as_ref() == Some(&seen.0) && modified(&aside) == seen.1;
    if !same {
        // Put the successor's lease back, the way any lease is published (a file system
        // without hard links included); a newer lease already there wins.
        if let Ok(bytes) = std::fs::read(&aside) {
            let _ = super::io::create_exclusive(path, &scratch.with_extension("back"), &bytes, "a lease");
        }
    }
    let _ = std::fs::remove_file(&aside);
    same
}

impl Drop for Lease {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(h) = self.heartbeat.take() {
            let _ = h.join();
        }
        if self.is_held() {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

fn modified(path: &Path) -> Option<SystemTime> {
    std::fs::metadata(path).ok()?.modified().ok()
}

/// Time since `path` was last modified; zero for a time in the future (another host's clock).
pub(super) fn age(path: &Path) -> Option<Duration> {
    Some(SystemTime::now().duration_since(modified(path)?).unwrap_or_default())
}
