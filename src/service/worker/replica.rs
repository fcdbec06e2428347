//! A replica's name in job leases and attempts.

use std::fmt;

/// This process's name in job leases and attempts: `host:pidns:pid:nonce`. The host name and
/// the pid namespace tell whether a lease's replica ran where this one runs, and then its pid
/// whether it is alive; the random nonce tells apart two processes that had one pid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplicaName {
    host: String,
    /// The inode `/proc/self/ns/pid` names; 0 when unknown.
    pid_namespace: u64,
    pid: u32,
    nonce: String,
    /// The name as leases store it.
    text: String,
}

impl ReplicaName {
    /// This process's name (a new nonce each call).
    pub fn of_this_process() -> Self {
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .ok()
            .map(|h| h.trim().replace(':', "_"))
            .filter(|h| !h.is_empty())
            .unwrap_or_else(|| "localhost".into());
        let nonce = uuid::Uuid::new_v4().simple().to_string()[..8].to_string();
        Self::new(host, pid_namespace(), std::process::id(), nonce)
    }

    fn new(host: String, pid_namespace: u64, pid: u32, nonce: String) -> Self {
        let text = format!("{host}:{pid_namespace}:{pid}:{nonce}");
        Self { host, pid_namespace, pid, nonce, text }
    }

    /// A name as a lease stores it; `None` for text that is no replica's name.
    pub fn parse(text: &str) -> Option<Self> {
        // From the right: the fields after the host have no `:`.
        let mut parts = text.rsplitn(4, ':');
        let (nonce, pid, pid_namespace, host) =
            (parts.next()?, parts.next()?, parts.next()?, parts.next()?);
        Some(Self::new(
            host.to_string(),
            pid_namespace.parse().ok()?,
            pid.parse().ok()?,
            nonce.to_string(),
        ))
    }

    /// The name as leases store it.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// This replica's pid when it ran where `me` runs: the same host name and a known,
    /// equal pid namespace.
    pub fn local_pid(&self, me: &ReplicaName) -> Option<u32> {
        let here = self.host == me.host && self.pid_namespace == me.pid_namespace;
        (here && self.pid_namespace != 0).then_some(self.pid)
    }
}

impl fmt::Display for ReplicaName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

/// This process's pid namespace (the inode `/proc/self/ns/pid` names); 0 when unknown.
fn pid_namespace() -> u64 {
    std::fs::read_link("/proc/self/ns/pid")
        .ok()
        .and_then(|link| {
            let text = link.to_string_lossy().to_string();
            text.trim_start_matches("pid:[").trim_end_matches(']').parse().ok()
        })
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lease_names_its_replica_and_where_it_ran() {
        let me = ReplicaName::of_this_process();
        let parts: Vec<&str> = me.as_str().split(':').collect();
        assert_eq!(parts.len(), 4, "{me}");
        assert_eq!(parts[2], std::process::id().to_string());
        assert_eq!(ReplicaName::parse(me.as_str()), Some(me.clone()));
        let name = |text: String| ReplicaName::parse(&text).unwrap();
        let here = name(format!("{}:{}:4242:0badcafe", parts[0], parts[1]));
        assert_eq!(here.local_pid(&me), Some(4242));
        let elsewhere = name(format!("other-host:{}:4242:0badcafe", parts[1]));
        assert_eq!(elsewhere.local_pid(&me), None);
        let other_namespace = name(format!("{}:1:4242:0badcafe", parts[0]));
        assert_eq!(other_namespace.local_pid(&me), None);
        assert_eq!(ReplicaName::parse("garbage"), None);
        assert_eq!(ReplicaName::parse("h:ns:12:abc"), None, "a pid namespace is a number");
    }
}
