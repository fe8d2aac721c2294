//! Every system call the cycle thread makes, caught and counted in the
//! thread itself: Linux's syscall user dispatch (`PR_SET_SYSCALL_USER_DISPATCH`,
//! 5.11+, x86-64 here).
//!
//! Why this and not seccomp or ptrace: a seccomp user-notification filter
//! needs a supervisor process and is process-wide once installed (it cannot
//! be taken off after the last cycle); ptrace stops the thread for the
//! tracer on every call, so only a lockstep run could be traced. Syscall
//! user dispatch is per thread and switched by one byte of our own memory
//! (the *selector*): [`install`] sets it up before the first cycle with the
//! selector at "allow", [`arm`] and [`disarm`] flip the byte (no syscall),
//! and without `--audit-syscalls` nothing of this runs at all, so the cycle
//! is the one it always was. While armed, every syscall of the thread from
//! outside one allowed range raises SIGSYS in that thread before it runs;
//! the handler stamps it (CLOCK_MONOTONIC, vDSO), runs it itself and hands
//! its result back. The allowed range is glibc's signal restorer (the
//! `rt_sigreturn` that ends every handler), found by reading back the
//! action glibc installed and checked byte for byte.
//!
//! The log is a pre-faulted static array (no allocation in the handler).
//! After the run, [`tally`] maps each call to its cycle by time against the
//! cycle's own stamps: the handler runs synchronously in the cycle, so a
//! call stamped between `t_recv` and `t_send` was made between them.
//!
//! A call that cannot be run from inside a handler (a thread created, an
//! exec, a signal mask changed) ends the audit instead: it is logged, the
//! selector stays at "allow" and the call runs as if no audit were there;
//! [`Log::gave_up`] says which.

use std::cell::UnsafeCell;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, AtomicUsize, Ordering};

use serde::{Deserialize, Serialize};

use crate::time::now_ns;

/// Calls the log holds; past it they are counted as dropped.
pub const CAPACITY: usize = 1 << 18;

const ALLOW: u8 = 0;
const BLOCK: u8 = 1;

/// One caught call: its number and when it was made.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(C)]
pub struct Call {
    pub nr: u64,
    pub t_ns: u64,
}

struct Calls(UnsafeCell<[Call; CAPACITY]>);

// SAFETY: written only by the audited thread's SIGSYS handler while armed,
// read only by the same thread after `disarm`.
unsafe impl Sync for Calls {}

static CALLS: Calls = Calls(UnsafeCell::new([Call { nr: 0, t_ns: 0 }; CAPACITY]));
static LEN: AtomicUsize = AtomicUsize::new(0);
static DROPPED: AtomicU64 = AtomicU64::new(0);
/// The byte the kernel reads on every syscall of the audited thread.
static SELECTOR: AtomicU8 = AtomicU8::new(ALLOW);
static INSTALLED: AtomicBool = AtomicBool::new(false);
/// 1 + the number of the call that ended the audit (0: none did).
static GAVE_UP: AtomicU64 = AtomicU64::new(0);
static ARMED_AT: AtomicU64 = AtomicU64::new(0);

/// Why the audit could not be set up.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum AuditError {
    #[error("the syscall audit needs Linux on x86-64 (syscall user dispatch)")]
    Unsupported,
    #[error("the syscall audit is installed already (one thread a process)")]
    Installed,
    #[error("installing the SIGSYS handler: {0}")]
    Handler(String),
    #[error("glibc's signal restorer is not the expected `mov $15, %rax; syscall` (found {0}): the handler could not return")]
    Restorer(String),
    #[error("prctl(PR_SET_SYSCALL_USER_DISPATCH): {0} (needs Linux 5.11 or later)")]
    Prctl(String),
}

/// Sets up the audit on the calling thread, the selector at "allow": the
/// cycle runs as before until [`arm`].
pub fn install() -> Result<(), AuditError> {
    if INSTALLED.load(Ordering::Acquire) {
        return Err(AuditError::Installed);
    }
    imp::install()?;
    prefault();
    INSTALLED.store(true, Ordering::Release);
    Ok(())
}

/// Whether [`install`] succeeded in this process.
pub fn installed() -> bool {
    INSTALLED.load(Ordering::Acquire)
}

/// Touches every page of the log, so that the handler never faults one in.
fn prefault() {
    // SAFETY: not armed yet: no handler writes the log meanwhile.
    let calls = unsafe { &mut *CALLS.0.get() };
    for c in calls.iter_mut() {
        // SAFETY: a valid, aligned pointer into the log.
        unsafe { std::ptr::write_volatile(c, Call::default()) };
    }
}

/// Empties the log and starts catching this thread's calls (a no-op
/// unless [`install`] succeeded). One byte written, no syscall.
#[inline]
pub fn arm() {
    if !INSTALLED.load(Ordering::Relaxed) || GAVE_UP.load(Ordering::Relaxed) != 0 {
        return;
    }
    LEN.store(0, Ordering::Relaxed);
    DROPPED.store(0, Ordering::Relaxed);
    ARMED_AT.store(now_ns(), Ordering::Relaxed);
    SELECTOR.store(BLOCK, Ordering::SeqCst);
}

/// Stops catching (a no-op unless installed).
#[inline]
pub fn disarm() {
    SELECTOR.store(ALLOW, Ordering::SeqCst);
}

/// What the audit caught between the last [`arm`] and [`disarm`].
#[derive(Clone, Copy, Debug)]
pub struct Log {
    pub calls: &'static [Call],
    pub dropped: u64,
    /// The call that ended the audit early, if one did.
    pub gave_up: Option<u64>,
    /// When the last [`arm`] was.
    pub armed_at_ns: u64,
}

/// The log, if the audit was installed; call it after [`disarm`].
pub fn log() -> Option<Log> {
    if !installed() {
        return None;
    }
    disarm();
    let len = LEN.load(Ordering::Acquire).min(CAPACITY);
    // SAFETY: disarmed: no handler writes the log any more; `len` entries
    // were written.
    let calls = unsafe { &(&*CALLS.0.get())[..len] };
    Some(Log {
        calls,
        dropped: DROPPED.load(Ordering::Relaxed),
        gave_up: GAVE_UP.load(Ordering::Relaxed).checked_sub(1),
        armed_at_ns: ARMED_AT.load(Ordering::Relaxed),
    })
}

/// The name of syscall `nr` on this architecture (`syscall 999` if unknown).
pub fn name(nr: u64) -> String {
    usize::try_from(nr)
        .ok()
        .and_then(syscalls::Sysno::new)
        .map_or_else(|| format!("syscall {nr}"), |s| s.name().to_string())
}

/// One syscall's count over the audited cycles.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PerCycle {
    /// Calls in all.
    pub calls: u64,
    /// Cycles with at least one.
    pub cycles_with: u64,
    /// The most calls in one cycle, and the first cycle (seq) that made them.
    pub most: u64,
    pub most_at_seq: u64,
    /// The first cycle (seq) with one.
    pub first_seq: u64,
}

/// The calls of one cycle, by name, and how many cycles made just those.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CycleShape {
    /// Calls by name (empty: a cycle without a syscall).
    pub calls: BTreeMap<String, u64>,
    pub cycles: u64,
    /// The first cycle (seq) of this shape.
    pub first_seq: u64,
}

/// A call made inside a timed leg (it would be in the leg's latency).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct InLeg {
    pub syscall: String,
    pub seq: u64,
}

/// The audit's result: each syscall of the cycle thread by cycle.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SyscallTally {
    /// Cycles audited (from the first measured cycle's stamp on).
    pub cycles: u64,
    /// Calls between the arming and the first audited cycle's stamp (the
    /// wait for it), by name.
    pub lead_in: BTreeMap<String, u64>,
    /// Calls from the first audited cycle's stamp to the end, by name.
    pub per_cycle: BTreeMap<String, PerCycle>,
    /// The cycles by the calls each made, most frequent first.
    pub shapes: Vec<CycleShape>,
    /// Calls inside a timed leg that must make none (the controller's
    /// compute leg, `t_recv` to `t_send`): the first few.
    pub in_legs: Vec<InLeg>,
    /// All calls inside such legs.
    pub in_legs_total: u64,
    /// Calls past the log's capacity (not counted above).
    pub dropped: u64,
    /// The call that ended the audit early (a thread created, ...), by name.
    pub gave_up: Option<String>,
}

/// Most [`InLeg`] entries kept.
const IN_LEGS_KEPT: usize = 16;

/// The tally being built, one cycle at a time.
#[derive(Default)]
struct Walk {
    t: SyscallTally,
    /// The cycle being walked: its calls by number.
    current: BTreeMap<u64, u64>,
    shapes: BTreeMap<Vec<(String, u64)>, (u64, u64)>,
}

impl Walk {
    /// Cycle `seq` is over: its calls into the counts.
    fn end_cycle(&mut self, seq: u64) {
        let mut shape = Vec::new();
        for (&nr, &n) in &self.current {
            let e = self.t.per_cycle.entry(name(nr)).or_default();
            if e.cycles_with == 0 {
                e.first_seq = seq;
            }
            e.calls += n;
            e.cycles_with += 1;
            if n > e.most {
                e.most = n;
                e.most_at_seq = seq;
            }
            shape.push((name(nr), n));
        }
        self.shapes.entry(shape).or_insert((0, seq)).0 += 1;
        self.current.clear();
    }

    fn finish(mut self) -> SyscallTally {
        let mut shapes: Vec<CycleShape> = std::mem::take(&mut self.shapes)
            .into_iter()
            .map(|(calls, (cycles, first_seq))| CycleShape {
                calls: calls.into_iter().collect(),
                cycles,
                first_seq,
            })
            .collect();
        shapes.sort_by(|a, b| b.cycles.cmp(&a.cycles).then(a.first_seq.cmp(&b.first_seq)));
        self.t.shapes = shapes;
        self.t
    }
}

/// Maps the log's calls to cycles: cycle `seq` runs from its stamp to the
/// next cycle's (the last one to the end of the log); `stamps` are
/// `(seq, t_ns)` in time order. `legs` are `(seq, from_ns, to_ns)` spans,
/// in time order, that must hold no call.
pub fn tally(log: &Log, stamps: &[(u64, u64)], legs: &[(u64, u64, u64)]) -> SyscallTally {
    let mut w = Walk {
        t: SyscallTally {
            cycles: stamps.len() as u64,
            dropped: log.dropped,
            gave_up: log.gave_up.map(name),
            ..Default::default()
        },
        ..Default::default()
    };
    let mut next = 0usize;
    let mut leg = 0usize;
    for c in log.calls {
        while next < stamps.len() && stamps[next].1 <= c.t_ns {
            if next > 0 {
                w.end_cycle(stamps[next - 1].0);
            }
            next += 1;
        }
        if next == 0 {
            *w.t.lead_in.entry(name(c.nr)).or_default() += 1;
        } else {
            *w.current.entry(c.nr).or_default() += 1;
        }
        while leg < legs.len() && legs[leg].2 < c.t_ns {
            leg += 1;
        }
        if let Some(&(seq, from, to)) = legs.get(leg) {
            if from < c.t_ns && c.t_ns < to {
                w.t.in_legs_total += 1;
                if w.t.in_legs.len() < IN_LEGS_KEPT {
                    w.t.in_legs.push(InLeg {
                        syscall: name(c.nr),
                        seq,
                    });
                }
            }
        }
    }
    // The cycles after the last call, the last one included.
    while next < stamps.len() {
        if next > 0 {
            w.end_cycle(stamps[next - 1].0);
        }
        next += 1;
    }
    if let Some(last) = stamps.last() {
        w.end_cycle(last.0);
    }
    w.finish()
}

#[cfg(all(target_os = "linux", target_arch = "x86_64"))]
mod imp {
    use super::*;

    const PR_SET_SYSCALL_USER_DISPATCH: libc::c_int = 59;
    const PR_SYS_DISPATCH_ON: libc::c_ulong = 1;
    /// glibc's `__restore_rt`: `mov $15, %rax; syscall`.
    const RESTORER: [u8; 9] = [0x48, 0xc7, 0xc0, 0x0f, 0x00, 0x00, 0x00, 0x0f, 0x05];

    /// Calls a handler cannot run for its thread: they create or replace
    /// threads and processes, or change what the handler's return restores.
    fn must_run_outside(nr: i64) -> bool {
        [
            libc::SYS_clone,
            libc::SYS_clone3,
            libc::SYS_fork,
            libc::SYS_vfork,
            libc::SYS_execve,
            libc::SYS_execveat,
            libc::SYS_exit,
            libc::SYS_exit_group,
            libc::SYS_rt_sigreturn,
            libc::SYS_rt_sigprocmask,
            libc::SYS_sigaltstack,
        ]
        .contains(&nr)
    }

    /// The call itself, with the caller's registers.
    ///
    /// # Safety
    /// Any syscall: the caller passes on exactly what the thread asked for.
    #[inline(never)]
    unsafe fn syscall6(nr: i64, a: [i64; 6]) -> i64 {
        let ret: i64;
        std::arch::asm!(
            "syscall",
            inlateout("rax") nr => ret,
            in("rdi") a[0], in("rsi") a[1], in("rdx") a[2],
            in("r10") a[3], in("r8") a[4], in("r9") a[5],
            lateout("rcx") _, lateout("r11") _,
            options(nostack),
        );
        ret
    }

    extern "C" fn on_sigsys(_: libc::c_int, _: *mut libc::siginfo_t, ctx: *mut libc::c_void) {
        // First: a call made by this handler would raise SIGSYS again.
        SELECTOR.store(ALLOW, Ordering::SeqCst);
        // SAFETY: the kernel hands an SA_SIGINFO handler its ucontext_t.
        let g = unsafe { &mut (*(ctx as *mut libc::ucontext_t)).uc_mcontext.gregs };
        let r = |reg: libc::c_int| g[reg as usize];
        // The dispatch rolled the call back: rax holds its number again.
        let nr = r(libc::REG_RAX);
        let i = LEN.load(Ordering::Relaxed);
        if i < CAPACITY {
            // SAFETY: only this handler writes the log, one call at a time.
            unsafe {
                (*CALLS.0.get())[i] = Call {
                    nr: nr as u64,
                    t_ns: now_ns(),
                }
            };
            LEN.store(i + 1, Ordering::Release);
        } else {
            DROPPED.fetch_add(1, Ordering::Relaxed);
        }
        if must_run_outside(nr) {
            // Back to the `syscall` instruction (2 bytes) with the selector
            // left at allow: it runs as usual, and the audit is over.
            GAVE_UP.store(nr as u64 + 1, Ordering::Relaxed);
            g[libc::REG_RIP as usize] -= 2;
            return;
        }
        let args = [
            r(libc::REG_RDI),
            r(libc::REG_RSI),
            r(libc::REG_RDX),
            r(libc::REG_R10),
            r(libc::REG_R8),
            r(libc::REG_R9),
        ];
        // SAFETY: the very call the thread made, with its arguments.
        g[libc::REG_RAX as usize] = unsafe { syscall6(nr, args) };
        SELECTOR.store(BLOCK, Ordering::SeqCst);
    }

    pub(super) fn install() -> Result<(), AuditError> {
        let errno = || std::io::Error::last_os_error().to_string();
        // SAFETY: a valid sigaction for an async-signal-safe handler (no
        // lock, no allocation: atomics, the vDSO clock and the call itself).
        let restorer = unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_sigsys as *const () as usize;
            action.sa_flags = libc::SA_SIGINFO;
            libc::sigemptyset(&mut action.sa_mask);
            if libc::sigaction(libc::SIGSYS, &action, std::ptr::null_mut()) != 0 {
                return Err(AuditError::Handler(errno()));
            }
            let mut set: libc::sigaction = std::mem::zeroed();
            libc::sigaction(libc::SIGSYS, std::ptr::null(), &mut set);
            set.sa_restorer
        };
        let Some(restorer) = restorer else {
            return Err(AuditError::Restorer("none".into()));
        };
        let at = restorer as usize;
        // SAFETY: the restorer is code of glibc's, mapped and readable.
        let bytes = unsafe { std::slice::from_raw_parts(at as *const u8, RESTORER.len()) };
        if bytes != RESTORER {
            return Err(AuditError::Restorer(format!("{bytes:02x?}")));
        }
        // The kernel compares the address after the `syscall` instruction:
        // the range ends one byte past it.
        let len = RESTORER.len() as libc::c_ulong + 1;
        // SAFETY: SELECTOR is a static byte that outlives the thread.
        let rc = unsafe {
            libc::prctl(
                PR_SET_SYSCALL_USER_DISPATCH,
                PR_SYS_DISPATCH_ON,
                at as libc::c_ulong,
                len,
                SELECTOR.as_ptr() as libc::c_ulong,
            )
        };
        if rc != 0 {
            return Err(AuditError::Prctl(errno()));
        }
        Ok(())
    }
}

#[cfg(not(all(target_os = "linux", target_arch = "x86_64")))]
mod imp {
    use super::*;

    pub(super) fn install() -> Result<(), AuditError> {
        Err(AuditError::Unsupported)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log_of(calls: &[(u64, u64)]) -> Log {
        let v: Vec<Call> = calls.iter().map(|&(nr, t_ns)| Call { nr, t_ns }).collect();
        Log {
            calls: Vec::leak(v),
            dropped: 0,
            gave_up: None,
            armed_at_ns: 0,
        }
    }

    #[test]
    fn calls_fall_into_the_cycle_whose_stamp_precedes_them() {
        let nanosleep = libc::SYS_clock_nanosleep as u64;
        let write = libc::SYS_write as u64;
        // lead-in at 5; cycle 10 from 10, cycle 11 from 20, cycle 12 from 30.
        let log = log_of(&[
            (nanosleep, 5),
            (nanosleep, 12),
            (nanosleep, 25),
            (write, 26),
            (nanosleep, 27),
            (nanosleep, 40),
        ]);
        let t = tally(&log, &[(10, 10), (11, 20), (12, 30)], &[]);
        assert_eq!(t.cycles, 3);
        assert_eq!(t.lead_in, BTreeMap::from([("clock_nanosleep".into(), 1)]));
        let n = &t.per_cycle["clock_nanosleep"];
        assert_eq!(
            (n.calls, n.cycles_with, n.most, n.most_at_seq, n.first_seq),
            (4, 3, 2, 11, 10)
        );
        let w = &t.per_cycle["write"];
        assert_eq!((w.calls, w.cycles_with, w.most, w.first_seq), (1, 1, 1, 11));
        assert!(t.in_legs.is_empty());
        let shape = |calls: &[(&str, u64)], cycles, first_seq| CycleShape {
            calls: calls.iter().map(|&(n, c)| (n.to_string(), c)).collect(),
            cycles,
            first_seq,
        };
        assert_eq!(
            t.shapes,
            vec![
                shape(&[("clock_nanosleep", 1)], 2, 10),
                shape(&[("clock_nanosleep", 2), ("write", 1)], 1, 11)
            ]
        );
        // Cycles without a call are a shape too, the last one included.
        let quiet = tally(
            &log_of(&[(nanosleep, 12)]),
            &[(10, 10), (11, 20), (12, 30)],
            &[],
        );
        assert_eq!(
            quiet.shapes,
            vec![shape(&[], 2, 11), shape(&[("clock_nanosleep", 1)], 1, 10)]
        );
    }

    #[test]
    fn a_call_inside_a_leg_is_named_with_its_cycle() {
        let getrusage = libc::SYS_getrusage as u64;
        let log = log_of(&[(getrusage, 15), (getrusage, 25), (getrusage, 31)]);
        let legs = [(1, 10, 20), (2, 30, 32)];
        let t = tally(&log, &[(1, 10), (2, 30)], &legs);
        assert_eq!(t.in_legs_total, 2);
        assert_eq!(
            t.in_legs,
            vec![
                InLeg {
                    syscall: "getrusage".into(),
                    seq: 1
                },
                InLeg {
                    syscall: "getrusage".into(),
                    seq: 2
                }
            ]
        );
    }

    #[test]
    fn unknown_numbers_are_named_by_number() {
        assert_eq!(name(libc::SYS_futex as u64), "futex");
        assert_eq!(name(100_000), "syscall 100000");
    }
}
