//! Loopback ports for tests, all below 32768: FlightGear keeps MP ports in a
//! signed short and the daemon's config refuses larger ones, so the kernel's
//! ephemeral ports (what binding port 0 gives) are no use for MP addresses.
//!
//! Two tests must never get the same port, neither under nextest (a process
//! per test, many processes at once) nor under plain `cargo test` (the tests
//! of a binary are threads of one process). So ports come from blocks of
//! `BLOCK` consecutive ports; a process owns a block by an exclusive lock on
//! the block's file in `$TMPDIR/aar-hil-test-ports/`, kept until the process
//! exits, and inside the process a cursor walks its blocks and never hands out
//! a port twice. A port handed out and then closed (an address nobody listens
//! on) therefore stays unused by every other test until the process ends.

use std::fs::{File, TryLockError};
use std::net::{TcpListener, UdpSocket};
use std::path::PathBuf;
use std::sync::{Mutex, PoisonError};

/// The first port of block 0.
const FIRST: u16 = 20_000;
/// Ports per block: a test binary under `cargo test` uses a few dozen.
const BLOCK: u16 = 16;
/// Blocks up to port 32 000.
const BLOCKS: u16 = 750;

/// The blocks this process owns (their lock files, held open) and the next
/// port of the current block.
struct Owned {
    locks: Vec<File>,
    next: u16,
    end: u16,
    last_block: Option<u16>,
}

static OWNED: Mutex<Owned> = Mutex::new(Owned { locks: Vec::new(), next: 0, end: 0, last_block: None });

fn lock_dir() -> PathBuf {
    let dir = std::env::temp_dir().join("aar-hil-test-ports");
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("cannot create {}: {e}", dir.display()));
    dir
}

/// Claims a block no other process owns: the first after the last one this
/// process claimed, or, for the first, one chosen from the PID so that
/// processes starting together usually get theirs at the first try.
fn claim_block(owned: &mut Owned) {
    let dir = lock_dir();
    let start = owned.last_block.map_or((std::process::id() % u32::from(BLOCKS)) as u16, |b| b + 1);
    for i in 0..BLOCKS {
        let block = (start + i) % BLOCKS;
        let path = dir.join(format!("{block}.lock"));
        let file = super::lock_file(&path);
        match file.try_lock() {
            Ok(()) => {
                owned.locks.push(file);
                owned.last_block = Some(block);
                owned.next = FIRST + block * BLOCK;
                owned.end = owned.next + BLOCK;
                return;
            }
            Err(TryLockError::WouldBlock) => {}
            Err(TryLockError::Error(e)) => panic!("cannot lock {}: {e}", path.display()),
        }
    }
    panic!("all {BLOCKS} test port blocks are owned by other processes");
}

/// The next port of this process's blocks, never returned before.
fn next_port() -> u16 {
    let mut owned = OWNED.lock().unwrap_or_else(PoisonError::into_inner);
    if owned.next == owned.end {
        claim_block(&mut owned);
    }
    let port = owned.next;
    owned.next += 1;
    port
}

/// A UDP socket on 127.0.0.1 on a port no other test gets.
pub fn udp() -> UdpSocket {
    for _ in 0..u32::from(BLOCKS) * u32::from(BLOCK) {
        if let Ok(sock) = UdpSocket::bind(("127.0.0.1", next_port())) {
            return sock;
        }
    }
    panic!("no free UDP port below 32000 on 127.0.0.1");
}

/// A port that is free now on 127.0.0.1 for both UDP and TCP, for a peer
/// (FlightGear) to bind; no other test gets it.
pub fn free() -> u16 {
    for _ in 0..u32::from(BLOCKS) * u32::from(BLOCK) {
        let port = next_port();
        if UdpSocket::bind(("127.0.0.1", port)).is_ok() && TcpListener::bind(("127.0.0.1", port)).is_ok() {
            return port;
        }
    }
    panic!("no free port below 32000 on 127.0.0.1");
}
