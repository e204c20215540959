//! The C ABI (`core/capi`, `include/railgreen.h`) from a C program: the
//! example `examples/c/` built around the paper table (V = 80 m/s,
//! `--accuracy 1e-2`, modal tail) agrees bit for bit with the Rust kernel on
//! the same table bytes and loads, and refuses bad input with the codes of
//! the Rust reader.
//!
//! On the host (`cc`, the system C compiler) the test runs in `cargo test
//! --workspace`. The Cortex-M7 build (`arm-none-eabi-gcc`, Debian package
//! `gcc-arm-none-eabi`; the `thumbv7em-none-eabihf` target; QEMU) is
//! ignored there and runs with `cargo test --workspace --test integration --
//! --ignored c_abi::` (`.ci/run` does); without those tools it fails saying what
//! to install.

use std::path::{Path, PathBuf};
use std::process::Command;

use railgreen_core::{HeapState, Kernel, Table};
use railgreen_precompute::run::simulate::AlignedBytes;
use railgreen_precompute::table::scenario::Scenario;
use railgreen_tests::qemu::run_qemu;

/// Steps the example runs (its default, `RG_EXAMPLE_STEPS`).
const STEPS: usize = 200;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

/// `librailgreen.a` for `target` (None: the host), built by a nested cargo
/// into its own target folder.
fn static_library(target: Option<&str>) -> PathBuf {
    let target_dir = root().join("target/c-abi");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(root())
        .args(["build", "--release", "-p", "railgreen-capi", "--target-dir"])
        .arg(&target_dir);
    if let Some(t) = target {
        cmd.args(["--target", t]);
    }
    let status = cmd
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .env_remove("CARGO_BUILD_TARGET")
        .env_remove("CARGO_TARGET_DIR")
        .status()
        .expect("run cargo build -p railgreen-capi");
    assert!(
        status.success(),
        "building librailgreen.a failed ({status}){}",
        target.map_or(String::new(), |t| format!(
            "; is the target installed? rustup target add {t}"
        ))
    );
    match target {
        Some(t) => target_dir.join(t).join("release/librailgreen.a"),
        None => target_dir.join("release/librailgreen.a"),
    }
}

/// The paper table at 80 m/s, `--accuracy 1e-2`, written to `dir`.
fn paper_table(dir: &Path) -> (PathBuf, Vec<u8>) {
    let mut scenario = Scenario::paper(80.0);
    scenario.accuracy = 1e-2;
    let built = railgreen_tests::build(&railgreen_precompute::Track::paper(), &scenario);
    assert!(
        built.report.modes > 0,
        "a modal-tail table: {}",
        built.report
    );
    let bytes = built.bytes.bytes().to_vec();
    let path = dir.join("paper_v80.rgt");
    std::fs::write(&path, &bytes).expect("write the table");
    (path, bytes)
}

/// The example's load of `wheel` at `step` (N), as `examples/c/example.c` makes it.
fn load_n(step: usize, wheel: usize) -> f32 {
    let level = ((step * 7 + wheel * 3) % 11) as i32 - 5;
    75e3 + 5e3 * level as f32
}

/// The Rust kernel on the same bytes: prefilled with 75 kN, then the example's loads.
fn rust_displacements(bytes: &[u8]) -> Vec<Vec<u32>> {
    let aligned = AlignedBytes::new(bytes);
    let table = Table::from_bytes(aligned.bytes()).expect("table");
    let kernel = Kernel::new(&table);
    let n = kernel.n_loads();
    let mut state = HeapState::new(&kernel);
    let mut view = state.view();
    kernel.prefill(&mut view, &vec![75e3; n]).expect("prefill");
    let mut w = vec![0.0f32; n];
    (0..STEPS)
        .map(|k| {
            let loads: Vec<f32> = (0..n).map(|i| load_n(k, i)).collect();
            kernel.step(&mut view, &loads, &mut w).expect("step");
            w.iter().map(|x| x.to_bits()).collect()
        })
        .collect()
}

/// Checks the example's output against the Rust kernel: the refusals' codes,
/// the state size, every displacement's bits, the final step count.
fn check_example_output(out: &str, bytes: &[u8]) {
    let expected_status = [
        ("truncated", 4), // RG_ERR_TRUNCATED
        ("shifted", 2),   // RG_ERR_BAD_MAGIC
        ("unopened", 13), // RG_ERR_NOT_INITIALISED
        ("open", 0),      // RG_OK
        ("small", 11),    // RG_ERR_STORAGE_TOO_SMALL
        ("init", 0),      // RG_OK
        ("prefill", 0),   // RG_OK
        ("nan", 9),       // RG_ERR_NON_FINITE_LOAD
        ("shape", 10),    // RG_ERR_SHAPE_MISMATCH
    ];
    for (what, code) in expected_status {
        let line = out
            .lines()
            .find(|l| l.split(' ').next() == Some(what))
            .unwrap_or_else(|| panic!("no `{what}` line in the example's output:\n{out}"));
        assert_eq!(
            line.split(' ').nth(1),
            Some(code.to_string().as_str()),
            "`{what}`: {line}"
        );
    }
    let aligned = AlignedBytes::new(bytes);
    let table = Table::from_bytes(aligned.bytes()).expect("table");
    // the header, N·(2H + 2M) floats and N·2H int16 load quanta, to 8 bytes
    let (n, h, m) = (table.n_loads(), table.n_lags(), table.n_modes());
    let state_bytes = (64 + 4 * n * (2 * h + 2 * m) + 2 * n * 2 * h).next_multiple_of(8);
    let shape = format!(
        "table n_loads {} n_lags {} n_modes {} state_bytes {state_bytes}",
        table.n_loads(),
        table.n_lags(),
        table.n_modes()
    );
    assert!(out.lines().any(|l| l == shape), "no `{shape}` line:\n{out}");
    let c: Vec<Vec<u32>> = out
        .lines()
        .filter_map(|l| l.strip_prefix("w "))
        .map(|l| {
            l.split(' ')
                .map(|h| u32::from_str_radix(h, 16).expect("hex bits"))
                .collect()
        })
        .collect();
    let rust = rust_displacements(bytes);
    assert_eq!(c.len(), STEPS, "steps printed by the example");
    for (k, (c, r)) in c.iter().zip(&rust).enumerate() {
        assert_eq!(c, r, "step {k}: C {c:08x?} vs Rust {r:08x?}");
    }
    assert!(
        out.lines().any(|l| l == format!("done {STEPS}")),
        "no `done {STEPS}` line"
    );
}

/// The example's C sources, with the table embedded from `table`.
fn compile(compiler: &str, flags: &[&str], sources: &[&str], table: &Path, lib: &Path, out: &Path) {
    let ex = root().join("examples/c");
    let status = Command::new(compiler)
        .args(["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror"])
        .args(flags)
        .arg("-I")
        .arg(root().join("core/capi/include"))
        .arg(format!("-DRG_TABLE_FILE=\"{}\"", table.display()))
        .args(sources.iter().map(|s| ex.join(s)))
        .arg(lib)
        .args(["-o"])
        .arg(out)
        .args(match compiler {
            "cc" => &["-lpthread", "-ldl", "-lm"][..],
            _ => &["-lgcc"][..],
        })
        .status()
        .unwrap_or_else(|e| {
            panic!(
                "cannot run {compiler} ({e}){}",
                if compiler == "cc" {
                    ""
                } else {
                    ": install it with `apt-get install -y gcc-arm-none-eabi`"
                }
            )
        });
    assert!(status.success(), "{compiler} failed ({status})");
}

#[test]
fn c_example_on_the_host_matches_the_rust_kernel_bit_for_bit() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (table, bytes) = paper_table(dir.path());
    let lib = static_library(None);
    let exe = dir.path().join("example");
    compile(
        "cc",
        &[],
        &["example.c", "host.c", "table.S"],
        &table,
        &lib,
        &exe,
    );
    let run = Command::new(&exe).output().expect("run the C example");
    let out = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "C example failed: {}\n{out}",
        run.status
    );
    check_example_output(&out, &bytes);
}

#[test]
#[ignore = "needs arm-none-eabi-gcc, the thumbv7em-none-eabihf target and qemu-system-arm: run with `cargo test --workspace --test integration -- --ignored c_abi::`"]
fn firmware_c_example_under_qemu_matches_the_rust_kernel_bit_for_bit() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (table, bytes) = paper_table(dir.path());
    let lib = static_library(Some("thumbv7em-none-eabihf"));
    let elf = dir.path().join("example.elf");
    let ld = root().join("examples/c/m7/link.ld");
    let script = format!("-T{}", ld.display());
    compile(
        "arm-none-eabi-gcc",
        &[
            "-mcpu=cortex-m7",
            "-mthumb",
            "-mfpu=fpv4-sp-d16",
            "-mfloat-abi=hard",
            "-ffreestanding",
            "-ffunction-sections",
            "-fdata-sections",
            "-nostdlib",
            &script,
            // unreachable code (and the panic handler's undefined symbol) dropped
            "-Wl,--gc-sections",
            "-Wl,-z,noexecstack",
        ],
        &["example.c", "m7/startup.c", "table.S"],
        &table,
        &lib,
        &elf,
    );
    let out = run_qemu(&elf, &[]);
    check_example_output(&out, &bytes);
}
