//! Running a Cortex-M7 program under QEMU (`mps2-an500`, semihosting) for the firmware and C ABI tests.

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The emulator.
pub const QEMU: &str = "qemu-system-arm";
/// How long one program may run.
pub const QEMU_TIMEOUT: Duration = Duration::from_secs(120);

/// Runs the ELF `elf` on an emulated mps2-an500 (Cortex-M7) with semihosting
/// and `extra` QEMU arguments; its standard output. Panics (the test fails)
/// saying what to install if QEMU is missing, or if the program exits non-zero
/// or runs longer than [`QEMU_TIMEOUT`].
pub fn run_qemu(elf: &Path, extra: &[&str]) -> String {
    let mut child = match Command::new(QEMU)
        .args(extra)
        .args([
            "-cpu",
            "cortex-m7",
            "-machine",
            "mps2-an500",
            "-nographic",
            "-monitor",
            "none",
            "-serial",
            "none",
            "-semihosting-config",
            "enable=on,target=native",
            "-kernel",
        ])
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
    {
        Ok(c) => c,
        Err(e) => panic!(
            "cannot run {QEMU} ({e}): QEMU is required for this test; \
             install it with `apt-get install -y qemu-system-arm`"
        ),
    };
    let mut stdout = child.stdout.take().expect("stdout");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        stdout.read_to_string(&mut s).map(|_| s)
    });
    let start = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().expect("wait qemu") {
            break st;
        }
        if start.elapsed() > QEMU_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{QEMU} did not exit within {QEMU_TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let out = reader.join().expect("reader").expect("read qemu stdout");
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut err);
    }
    assert!(
        status.success(),
        "firmware exited with {status}\nstdout:\n{out}\nstderr:\n{err}"
    );
    out
}
