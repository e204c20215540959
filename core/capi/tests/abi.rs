//! The C functions called from Rust: every refusal has its code and changes
//! nothing, and a state driven through the C ABI is the Rust kernel's bit for bit.

use railgreen::*;
use railgreen_core::{HeapState, Kernel, Table};
use std::ptr;

/// `tests/data/modal_f32.rgt` of core (N = 1, P = 2, H = 2, M = 1), 8-byte aligned.
#[repr(C, align(8))]
struct Aligned<B: ?Sized>(B);
static MODAL: &Aligned<[u8]> = &Aligned(*include_bytes!("../../tests/data/modal_f32.rgt"));
static TINY: &Aligned<[u8]> = &Aligned(*include_bytes!("../../tests/data/tiny_i16.rgt"));

fn blank_table() -> Box<rg_table> {
    // SAFETY: rg_table is plain words; all zero is "not opened".
    Box::new(unsafe { std::mem::zeroed() })
}

fn open(bytes: &'static [u8]) -> Box<rg_table> {
    let mut t = blank_table();
    // SAFETY: valid pointers and length; the bytes are static.
    let s = unsafe { rg_table_open(bytes.as_ptr(), bytes.len(), &mut *t) };
    assert_eq!(s, rg_status::RG_OK);
    t
}

/// 8-aligned state storage of `bytes` bytes.
fn storage(bytes: usize) -> Vec<u64> {
    vec![0u64; bytes.div_ceil(8)]
}

#[test]
fn table_refusals_name_the_reader_error() {
    let bytes = &TINY.0;
    let mut t = blank_table();
    let mut flipped = Aligned(*include_bytes!("../../tests/data/tiny_i16.rgt"));
    flipped.0[300] ^= 1; // one payload bit
    let cases: [(&[u8], rg_status); 5] = [
        (&flipped.0, rg_status::RG_ERR_CRC_MISMATCH),
        (&bytes[..bytes.len() - 1], rg_status::RG_ERR_TRUNCATED),
        (&bytes[..100], rg_status::RG_ERR_TRUNCATED),
        (&bytes[1..], rg_status::RG_ERR_BAD_MAGIC),
        (&[0u8; 16], rg_status::RG_ERR_TRUNCATED),
    ];
    for (b, expected) in cases {
        // SAFETY: valid pointers and lengths.
        let s = unsafe { rg_table_open(b.as_ptr(), b.len(), &mut *t) };
        assert_eq!(s, expected, "{} bytes", b.len());
        // SAFETY: `t` is a readable rg_table.
        assert_eq!(unsafe { rg_table_n_loads(&*t) }, 0, "not opened");
    }
    // the same bytes one byte off a 4-byte boundary
    let mut shifted = Aligned([0u8; 560]);
    shifted.0[1..=bytes.len()].copy_from_slice(bytes);
    let b = &shifted.0[1..=bytes.len()];
    // SAFETY: valid pointers and length.
    let s = unsafe { rg_table_open(b.as_ptr(), b.len(), &mut *t) };
    assert_eq!(s, rg_status::RG_ERR_MISALIGNED);
    // NULLs
    // SAFETY: NULL is refused before any access.
    unsafe {
        assert_eq!(
            rg_table_open(ptr::null(), 0, &mut *t),
            rg_status::RG_ERR_NULL_POINTER
        );
        assert_eq!(
            rg_table_open(bytes.as_ptr(), bytes.len(), ptr::null_mut()),
            rg_status::RG_ERR_NULL_POINTER
        );
        assert_eq!(rg_table_n_lags(ptr::null()), 0);
        assert_eq!(rg_kernel_state_bytes(ptr::null()), 0);
    }
}

#[test]
fn a_failed_open_unmarks_an_opened_table() {
    let mut t = open(&MODAL.0);
    // SAFETY: `t` is a readable rg_table.
    assert_eq!(unsafe { rg_table_n_loads(&*t) }, 1);
    let bad = &MODAL.0[..8];
    // SAFETY: valid pointers.
    let s = unsafe { rg_table_open(bad.as_ptr(), bad.len(), &mut *t) };
    assert_ne!(s, rg_status::RG_OK);
    // SAFETY: as above.
    assert_eq!(unsafe { rg_table_n_loads(&*t) }, 0);
}

#[test]
fn state_storage_is_checked() {
    let t = open(&MODAL.0);
    // SAFETY: `t` is opened.
    let need = unsafe { rg_kernel_state_bytes(&*t) };
    assert_eq!(
        need,
        // N·(2H + 2M) floats and N·2H i16 quanta (N = 1, H = 2, M = 1), to 8 bytes
        (RG_KERNEL_STATE_HEADER_BYTES + 4 * (2 * 2 + 2) + 2 * (2 * 2)).next_multiple_of(8)
    );
    let mut mem = storage(need + 8);
    let base = mem.as_mut_ptr().cast::<u8>();
    let mut k: *mut rg_kernel = ptr::null_mut();
    let blank = blank_table();
    // SAFETY: every pointer is valid for the sizes given.
    unsafe {
        assert_eq!(
            rg_kernel_init(&*t, base, need - 1, &mut k),
            rg_status::RG_ERR_STORAGE_TOO_SMALL
        );
        assert_eq!(
            rg_kernel_init(&*t, base.add(4), need, &mut k),
            rg_status::RG_ERR_STORAGE_MISALIGNED
        );
        assert_eq!(
            rg_kernel_init(&*blank, base, need, &mut k),
            rg_status::RG_ERR_NOT_INITIALISED
        );
        assert_eq!(
            rg_kernel_init(&*t, ptr::null_mut(), need, &mut k),
            rg_status::RG_ERR_NULL_POINTER
        );
        assert!(k.is_null(), "no handle from a refused init");
        // a block that was never initialised
        let loads = [1e5f32];
        let mut w = [0f32];
        assert_eq!(
            rg_kernel_step(&*t, base.cast(), loads.as_ptr(), w.as_mut_ptr(), 1),
            rg_status::RG_ERR_NOT_INITIALISED
        );
        assert_eq!(
            rg_kernel_reset(base.cast()),
            rg_status::RG_ERR_NOT_INITIALISED
        );
        assert_eq!(rg_kernel_init(&*t, base, need, &mut k), rg_status::RG_OK);
        assert_eq!(k.cast::<u8>(), base);
        assert_eq!(rg_kernel_steps(k), 0);
    }
}

#[test]
fn two_states_on_one_table_match_the_rust_kernel_bit_for_bit() {
    let t = open(&MODAL.0);
    // SAFETY: `t` is opened.
    let need = unsafe { rg_kernel_state_bytes(&*t) };
    let (mut a, mut b) = (storage(need), storage(need));
    let (mut ka, mut kb): (*mut rg_kernel, *mut rg_kernel) = (ptr::null_mut(), ptr::null_mut());
    // SAFETY: valid storage of `need` bytes each.
    unsafe {
        assert_eq!(
            rg_kernel_init(&*t, a.as_mut_ptr().cast(), need, &mut ka),
            rg_status::RG_OK
        );
        assert_eq!(
            rg_kernel_init(&*t, b.as_mut_ptr().cast(), need, &mut kb),
            rg_status::RG_OK
        );
    }
    let table = Table::from_bytes(&MODAL.0).expect("table");
    let kernel = Kernel::new(&table);
    let mut state = HeapState::new(&kernel);
    let mut view = state.view();
    for k in 0..50 {
        let p = [1e5 * (0.3 * k as f32).cos()];
        let (mut wa, mut wr) = ([0f32], [0f32]);
        kernel.step(&mut view, &p, &mut wr).expect("rust step");
        // SAFETY: valid handles and arrays of N = 1.
        unsafe {
            assert_eq!(
                rg_kernel_step(&*t, ka, p.as_ptr(), wa.as_mut_ptr(), 1),
                rg_status::RG_OK
            );
            // the other state sees only zeros
            let mut wb = [1f32];
            assert_eq!(
                rg_kernel_step(&*t, kb, [0f32].as_ptr(), wb.as_mut_ptr(), 1),
                rg_status::RG_OK
            );
            assert_eq!(wb, [0.0]);
        }
        assert_eq!(wa[0].to_bits(), wr[0].to_bits(), "step {k}");
    }
    // SAFETY: valid handles; refused calls change nothing.
    unsafe {
        let mut w = [0f32];
        assert_eq!(
            rg_kernel_step(&*t, ka, [f32::NAN].as_ptr(), w.as_mut_ptr(), 1),
            rg_status::RG_ERR_NON_FINITE_LOAD
        );
        assert_eq!(
            rg_kernel_push(&*t, ka, [0f32; 2].as_ptr(), 2),
            rg_status::RG_ERR_SHAPE_MISMATCH
        );
        assert_eq!(
            rg_kernel_step(&*t, ka, ptr::null(), w.as_mut_ptr(), 1),
            rg_status::RG_ERR_NULL_POINTER
        );
        assert_eq!(rg_kernel_steps(ka), 50);
        assert_eq!(
            rg_kernel_push(&*t, ka, [1e5f32].as_ptr(), 1),
            rg_status::RG_OK
        );
        assert_eq!(rg_kernel_steps(ka), 51);
        assert_eq!(rg_kernel_reset(ka), rg_status::RG_OK);
        assert_eq!(rg_kernel_steps(ka), 0);
        // after a reset: the unloaded track again, as a fresh Rust state
        let mut fresh = HeapState::new(&kernel);
        let mut fresh_view = fresh.view();
        let mut wr = [0f32];
        kernel
            .step(&mut fresh_view, &[2e5], &mut wr)
            .expect("rust step");
        assert_eq!(
            rg_kernel_step(&*t, ka, [2e5f32].as_ptr(), w.as_mut_ptr(), 1),
            rg_status::RG_OK
        );
        assert_eq!(w[0].to_bits(), wr[0].to_bits());
    }
}

#[test]
fn a_table_of_another_shape_is_refused_by_a_state() {
    let (modal, tiny) = (open(&MODAL.0), open(&TINY.0));
    // SAFETY: opened tables, valid storage.
    unsafe {
        let need = rg_kernel_state_bytes(&*modal);
        let mut mem = storage(need);
        let mut k = ptr::null_mut();
        assert_eq!(
            rg_kernel_init(&*modal, mem.as_mut_ptr().cast(), need, &mut k),
            rg_status::RG_OK
        );
        let mut w = [0f32; 3];
        assert_eq!(
            rg_kernel_step(&*tiny, k, [0f32; 3].as_ptr(), w.as_mut_ptr(), 3),
            rg_status::RG_ERR_SHAPE_MISMATCH
        );
        assert_eq!(rg_kernel_steps(k), 0);
    }
}

#[test]
fn every_status_has_a_message() {
    for code in 0..=15 {
        let m = rg_status_message(code);
        // SAFETY: a static NUL-terminated string.
        let m = unsafe { std::ffi::CStr::from_ptr(m) }
            .to_str()
            .expect("utf-8");
        assert!(
            !m.is_empty() && m != "unknown railgreen status",
            "code {code}"
        );
    }
    // SAFETY: as above.
    let unknown = unsafe { std::ffi::CStr::from_ptr(rg_status_message(99)) };
    assert_eq!(unknown.to_str(), Ok("unknown railgreen status"));
}

#[test]
fn finite_loads_with_a_non_finite_displacement_are_reported() {
    let t = open(&MODAL.0);
    // SAFETY: an opened table.
    let bytes = unsafe { rg_kernel_state_bytes(&*t) };
    let mut st = storage(bytes);
    let mut k: *mut rg_kernel = ptr::null_mut();
    // SAFETY: storage of `bytes` bytes, 8-aligned.
    let s = unsafe { rg_kernel_init(&*t, st.as_mut_ptr().cast(), bytes, &mut k) };
    assert_eq!(s, rg_status::RG_OK);
    let mut w = [0.0f32; 1];
    // SAFETY: one load, one output, a state of this table.
    let step = |k: *mut rg_kernel, load: f32, w: &mut [f32; 1]| unsafe {
        rg_kernel_step(&*t, k, &load, w.as_mut_ptr(), 1)
    };
    assert_eq!(step(k, 1e3, &mut w), rg_status::RG_OK);
    assert!(w[0].is_finite());
    // Loads near f32::MAX are finite, the displacements they sum to are not.
    let mut seen = false;
    for _ in 0..8 {
        let s = step(k, 3.4e38, &mut w);
        if w[0].is_finite() {
            assert_eq!(s, rg_status::RG_OK, "{w:?}");
        } else {
            assert_eq!(s, rg_status::RG_ERR_NON_FINITE_OUTPUT, "{w:?}");
            seen = true;
        }
    }
    assert!(seen, "no step overflowed");
    // The step was taken: the state counts it.
    // SAFETY: a state of this table.
    assert_eq!(unsafe { rg_kernel_steps(k) }, 9);
}
