//! What the machine has: the memory available to a new job, so that a fit that would not fit
//! in it is refused before it starts rather than killed (or swapping) halfway.

/// The bytes available to a new job: `MemAvailable` of `/proc/meminfo` (Linux); `None` where
/// it cannot be read.
///
/// ```
/// if let Some(bytes) = neolung::memory::available_bytes() {
///     assert!(bytes > 0);
/// }
/// ```
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    parse_available(&text)
}

/// `MemAvailable` (kB) of a `/proc/meminfo` text, in bytes.
fn parse_available(text: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kb.checked_mul(1024)
}

/// The peak resident memory of this process so far (`VmHWM` of `/proc/self/status`, bytes);
/// `None` where it cannot be read.
///
/// ```
/// if let Some(bytes) = neolung::memory::peak_resident_bytes() {
///     assert!(bytes > 0);
/// }
/// ```
pub fn peak_resident_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kb.checked_mul(1024)
}

/// Resets [`peak_resident_bytes`] to the current resident memory (Linux ≥ 4.0); false where it
/// cannot.
///
/// ```
/// let _ = neolung::memory::reset_peak();
/// ```
pub fn reset_peak() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mem_available_is_read_in_bytes() {
        let text = "MemTotal:       24000000 kB\nMemFree:  100 kB\nMemAvailable:   12345 kB\n";
        assert_eq!(parse_available(text), Some(12345 * 1024));
        assert_eq!(parse_available("MemTotal: 1 kB\n"), None);
        assert_eq!(parse_available("MemAvailable: many kB\n"), None);
    }
}
