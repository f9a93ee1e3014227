//! The disk under a path: how much room is left, as `df` counts it for an unprivileged
//! writer (`statvfs`'s `f_bavail`, which leaves out the blocks reserved for root).

use std::path::Path;

/// Size and free bytes of the file system holding `path`.
pub fn space_bytes(path: &Path) -> std::io::Result<(u64, u64)> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes())
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e))?;
    // SAFETY: an all-zero statvfs is a valid value of the plain C struct.
    let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: `c` is NUL-terminated and outlives the call; `s` is a valid out-pointer.
    if unsafe { libc::statvfs(c.as_ptr(), &mut s) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    let bytes = |blocks: u64| blocks.saturating_mul(s.f_frsize);
    Ok((bytes(s.f_blocks), bytes(s.f_bavail)))
}

/// Free bytes of the file system holding `path`.
pub fn free_space_bytes(path: &Path) -> std::io::Result<u64> {
    space_bytes(path).map(|(_, free)| free)
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;

    #[test]
    fn the_free_space_of_a_directory_is_within_its_size_and_a_missing_path_is_an_error() {
        let (size, free) = space_bytes(Path::new("/")).unwrap();
        assert!(size > 0 && free <= size, "{size} {free}");
        let e = free_space_bytes(Path::new("/no/such/dir")).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::NotFound);
        assert!(free_space_bytes(Path::new("a\0b")).is_err());
    }
}
