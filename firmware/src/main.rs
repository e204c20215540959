//! railgreen-core on a Cortex-M7 (QEMU `mps2-an500`): the table (chosen at
//! build time by `RAILGREEN_TABLE`, default `tables/small.rgt`) is read in
//! place from flash (`include_bytes!`, 4-byte aligned), a kernel state
//! `State<N, 2·H, M>` of the table's shape runs `STEPS` steps of
//! deterministic loads, and each step is printed over semihosting as f32 bit
//! patterns, for bit-exact comparison with the host (`tests/tests/firmware.rs`):
//!
//! ```text
//! railgreen-firmware n=2 p=4 l=128 m=0 state_bytes=2072
//! step <n> <P0> .. <w0> ..     (hex f32 bits: loads N, displacements m)
//! done <steps>
//! ```
//!
//! Exit status: semihosting `EXIT_SUCCESS`, or `EXIT_FAILURE` on any error.
#![no_std]
#![no_main]

use core::panic::PanicInfo;

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use railgreen_core::{Kernel, KernelError, State, Table};

mod scenario;

/// Shape of the embedded table and step count, written by `build.rs`.
mod shape {
    include!(concat!(env!("OUT_DIR"), "/shape.rs"));
}
use shape::{M, N, R, STEPS};

/// `include_bytes!` gives no alignment guarantee; the table is read in place
/// as `f32`/`u32`, so it must be 4-byte aligned.
#[repr(C, align(4))]
struct Aligned<T: ?Sized>(T);

static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/table.rgt")));

type S = State<N, R, M>;

/// One kernel step, kept out of line so that its instructions can be counted
/// (QEMU `-d exec` filtered to this function's address range).
#[inline(never)]
#[unsafe(no_mangle)]
fn railgreen_step(k: &Kernel<'static>, s: &mut S, p: [f32; N]) -> Result<[f32; N], KernelError> {
    s.step(k, p)
}

fn fail() -> ! {
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

#[entry]
fn main() -> ! {
    let table = match Table::from_bytes(&TABLE.0) {
        Ok(t) => t,
        Err(e) => {
            hprintln!("error table {}", e);
            fail()
        }
    };
    let kernel = Kernel::new(&table);
    let state = match S::new(&kernel) {
        Ok(s) => s,
        Err(e) => {
            hprintln!("error kernel {}", e);
            fail()
        }
    };
    // A static, not the stack: the ring can be tens of KiB.
    let state = cortex_m::singleton!(: S = state);
    let Some(state) = state else { fail() };
    hprintln!(
        "railgreen-firmware n={} p={} l={} m={} state_bytes={}",
        table.n_loads(),
        table.n_phases(),
        table.n_lags(),
        table.n_modes(),
        core::mem::size_of::<S>()
    );
    if let Err(e) = state.prefill(&kernel, [scenario::STATIC_N; N]) {
        hprintln!("error prefill {}", e);
        fail()
    }
    let dt = table.dt_s();
    for n in 0..STEPS {
        let p = scenario::loads::<N>(n, dt);
        match railgreen_step(&kernel, state, p) {
            Ok(w) => {
                let mut line: heapless::String<256> = heapless::String::new();
                for x in p.iter().chain(&w) {
                    let _ = core::fmt::Write::write_fmt(
                        &mut line,
                        format_args!(" {:08x}", x.to_bits()),
                    );
                }
                hprintln!("step {}{}", n, line)
            }
            Err(e) => {
                hprintln!("error step {} {}", n, e);
                fail()
            }
        }
    }
    hprintln!("done {}", state.steps());
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(info: &PanicInfo) -> ! {
    hprintln!("panic {}", info);
    fail()
}
