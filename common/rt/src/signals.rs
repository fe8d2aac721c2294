//! The stop flag that SIGINT and SIGTERM raise.

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

/// Installs SIGINT and SIGTERM handlers that only raise the stop flag, so the
/// loop ends at a cycle boundary and writes what it recorded.
pub fn install_stop_handler() {
    // SAFETY: the handler is async-signal-safe (one relaxed atomic store).
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_signal as *const () as usize;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(libc::SIGINT, &action, std::ptr::null_mut());
        libc::sigaction(libc::SIGTERM, &action, std::ptr::null_mut());
        // Past a file-size limit (`ulimit -f`) a write then fails with
        // EFBIG and the file is named, instead of the process being killed
        // with its results unwritten.
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
}

/// Whether SIGINT or SIGTERM arrived.
#[inline(always)]
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// Spawns a thread named `name` that no signal is delivered to, so that
/// SIGALRM, SIGINT and SIGTERM interrupt another thread's blocking call
/// (a launcher's waitpid), not it. The mask is inherited: it is set around
/// the spawn and restored after.
pub fn spawn_deaf<T: Send + 'static>(
    name: String,
    f: impl FnOnce() -> T + Send + 'static,
) -> std::io::Result<std::thread::JoinHandle<T>> {
    // SAFETY: plain sigset and pthread_sigmask calls on this thread's mask,
    // restored right after the spawn.
    unsafe {
        let mut all: libc::sigset_t = std::mem::zeroed();
        let mut old: libc::sigset_t = std::mem::zeroed();
        libc::sigfillset(&mut all);
        libc::pthread_sigmask(libc::SIG_BLOCK, &all, &mut old);
        let spawned = std::thread::Builder::new().name(name).spawn(f);
        libc::pthread_sigmask(libc::SIG_SETMASK, &old, std::ptr::null_mut());
        spawned
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    /// The only test of this binary that touches RLIMIT_FSIZE (no other
    /// test here writes files).
    #[test]
    fn past_a_file_size_limit_a_write_fails_with_efbig_instead_of_killing() {
        install_stop_handler();
        let path = std::env::temp_dir().join(format!("fsize-{}", std::process::id()));
        let mut f = std::fs::File::create(&path).unwrap();
        // SAFETY: getrlimit/setrlimit on this process with valid pointers.
        let mut old: libc::rlimit = unsafe { std::mem::zeroed() };
        unsafe { libc::getrlimit(libc::RLIMIT_FSIZE, &mut old) };
        let small = libc::rlimit {
            rlim_cur: 1024,
            rlim_max: old.rlim_max,
        };
        assert_eq!(unsafe { libc::setrlimit(libc::RLIMIT_FSIZE, &small) }, 0);
        let written = f.write_all(&[0u8; 4096]).and_then(|_| f.flush());
        unsafe { libc::setrlimit(libc::RLIMIT_FSIZE, &old) };
        let _ = std::fs::remove_file(&path);
        let e = written.expect_err("a write past the limit must fail");
        assert_eq!(e.raw_os_error(), Some(libc::EFBIG), "{e}");
    }
}
