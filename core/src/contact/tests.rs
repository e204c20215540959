#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use super::*;
use crate::kernel::{Kernel, State};
use crate::table::Table;
use crate::test_table::{AlignedBuf, Spec, encode};
use core::f64::consts::TAU;
use num_complex::Complex64;
use std::vec::Vec;

const DT: f64 = 1e-4;
const L: usize = 1024;

/// Displacement impulse response of a single-mode rail (m/(N·s)):
/// mass 200 kg, stiffness 100 MN/m, damping ratio 0.3.
fn sdof(t: f64) -> f64 {
    let (m, k, zeta) = (200.0f64, 1e8f64, 0.3f64);
    let wn = (k / m).sqrt();
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    if t < 0.0 {
        0.0
    } else {
        (-zeta * wn * t).exp() * (wd * t).sin() / (m * wd)
    }
}

/// Hat-pulse weights W_l = ∫ h(l·dt − s) Λ(s/dt) ds (Simpson, 64 panels
/// per half hat; exact enough, and the tests use the table's own
/// receptance anyway).
fn hat_weights() -> Vec<f64> {
    let simpson = |f: &dyn Fn(f64) -> f64, a: f64, b: f64| {
        let n = 64;
        let h = (b - a) / n as f64;
        (0..=n)
            .map(|j| {
                let c = if j == 0 || j == n {
                    1.0
                } else if j % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                c * f(a + j as f64 * h)
            })
            .sum::<f64>()
            * h
            / 3.0
    };
    (0..L)
        .map(|l| {
            let t = l as f64 * DT;
            let rising = simpson(&|s| sdof(t - s) * (1.0 + s / DT), -DT, 0.0);
            let falling = if l == 0 {
                0.0
            } else {
                simpson(&|s| sdof(t - s) * (1.0 - s / DT), 0.0, DT)
            };
            rising + falling
        })
        .collect()
}

/// Phase-independent table: W_kk = SDOF, W_ki = `cross`·SDOF (k ≠ i).
fn table_bytes(n: usize, cross: f64) -> AlignedBuf {
    let h = hat_weights();
    let spec = Spec {
        n,
        p: 2,
        l: L,
        dt_s: DT,
        ..Spec::default()
    };
    let mut w = Vec::new();
    for _p in 0..2 {
        for k in 0..n {
            for i in 0..n {
                let c = if k == i { 1.0 } else { cross };
                w.extend(h.iter().map(|x| c * x));
            }
        }
    }
    AlignedBuf::new(&encode(&spec, &w))
}

fn wheel(q: f32) -> Wheel {
    Wheel {
        unsprung_mass_kg: 600.0,
        static_load_n: q,
        hertz_n_per_m1_5: 9.0e10,
    }
}

#[test]
fn zero_roughness_keeps_the_static_load() {
    let bytes = table_bytes(2, 0.3);
    let t = Table::from_bytes(bytes.as_slice()).unwrap();
    let q = [75e3f32, 80e3];
    let k = Kernel::new(&t);
    let mut storage = State::<2, { 2 * L }, 0>::new(&k).unwrap();
    let mut c = Coupling::new(k, storage.view(), [wheel(q[0]), wheel(q[1])], [0.0; 2], ()).unwrap();
    let mut max_rel = 0.0f64;
    let mut max_by_block = [0.0f64; 10];
    let mut mean = 0.0f64;
    for n in 0..20_000 {
        let s = c.step([0.0; 2], ()).unwrap();
        assert!(s.converged);
        for (p, q) in s.force_n.iter().zip(q) {
            max_rel = max_rel.max(f64::from((p - q).abs() / q));
            max_by_block[n / 2000] = max_by_block[n / 2000].max(f64::from((p - q).abs() / q));
        }
        mean += f64::from(s.force_n[0] - q[0]) / 20_000.0;
    }
    std::println!(
        "max |P − Q|/Q per 2000-step block: {:?}; mean P − Q (wheel 0) = {mean:.3} N",
        max_by_block.map(|x| (x * 1e7).round() / 1e7)
    );
    // no drift: the last blocks are no worse than the first ones
    assert!(
        max_by_block[5..].iter().fold(0.0f64, |m, x| m.max(*x))
            < 2.0 * max_by_block[..5].iter().fold(0.0f64, |m, x| m.max(*x))
    );
    std::println!("zero roughness, 20000 steps: max |P − Q|/Q = {max_rel:.2e}");
    // f32 round-off noise floor: the history sum of L = 1024 positive
    // terms w ≈ 1 mm is resolved to ≈ u·√L·|w| ≈ 2e-9 m (random-walk of
    // the lane roundings), which the contact stiffness k_H ≈ 1.3e9 N/m
    // turns into ≈ 2.5 N ≈ 3e-5·Q; z and s add ≈ ε·|z|·k_H ≈ 0.15 N.
    assert!(max_rel < 5e-5, "{max_rel:e}");
}

#[test]
fn small_harmonic_roughness_follows_linear_theory() {
    let bytes = table_bytes(1, 0.0);
    let t = Table::from_bytes(bytes.as_slice()).unwrap();
    let w = wheel(75e3);
    let r_hat = 2e-6;
    for f in [40.0f64, 200.0, 700.0] {
        let omega = TAU * f;
        let k = Kernel::new(&t);
        let mut storage = State::<1, { 2 * L }, 0>::new(&k).unwrap();
        let mut c = Coupling::new(k, storage.view(), [w], [r_hat as f32], ()).unwrap();
        let roughness = |n: usize| (r_hat * (omega * n as f64 * DT).cos()) as f32;
        // settle 0.5 s, then project onto cos/sin over whole periods
        let settle = 5000;
        let periods = (0.5 * f).round();
        let samples = (periods / f / DT).round() as usize;
        let (mut re, mut im) = (0.0, 0.0);
        for n in 1..=settle + samples {
            let s = c.step([roughness(n)], ()).unwrap();
            assert!(s.converged);
            if n > settle {
                let x = f64::from(s.force_n[0]) - 75e3;
                let th = omega * n as f64 * DT;
                re += x * th.cos();
                im -= x * th.sin();
            }
        }
        let measured = Complex64::new(re, im) * (2.0 / samples as f64);
        // Linear theory of the discrete system: P̃ = −r̃ / (α_w + α_c + α_r).
        let wdt = omega * DT;
        let alpha_w = Complex64::from(
            -DT * DT / (4.0 * f64::from(w.unsprung_mass_kg) * (wdt / 2.0).tan().powi(2)),
        );
        let alpha_w_continuous = -1.0 / (f64::from(w.unsprung_mass_kg) * omega * omega);
        let k_h = 1.5 * 9.0e10f64.powf(2.0 / 3.0) * 75e3f64.cbrt();
        let alpha_c = Complex64::from(1.0 / k_h);
        let alpha_r: Complex64 = (0..L)
            .map(|l| {
                f64::from(t.row(0, 0, 0).unwrap().weight(l).unwrap())
                    * Complex64::from_polar(1.0, -wdt * l as f64)
            })
            .sum();
        let theory = -r_hat / (alpha_w + alpha_c + alpha_r);
        let rel = (measured - theory).norm() / theory.norm();
        std::println!(
            "f = {f} Hz: |P̃| measured {:.2} N, theory {:.2} N, complex rel. error {rel:.2e} \
             (α_w discrete {:.4e}, continuous {alpha_w_continuous:.4e} m/N)",
            measured.norm(),
            theory.norm(),
            alpha_w.re
        );
        assert!(rel < 0.01, "f = {f}: rel error {rel}");
        assert!(
            measured.norm() > 10.0 * 75e3 * 1e-6,
            "amplitude must be well above round-off"
        );
    }
}

#[test]
fn large_roughness_loses_and_regains_contact_without_nan() {
    let bytes = table_bytes(2, 0.3);
    let t = Table::from_bytes(bytes.as_slice()).unwrap();
    let k = Kernel::new(&t);
    let mut storage = State::<2, { 2 * L }, 0>::new(&k).unwrap();
    let mut c = Coupling::new(k, storage.view(), [wheel(75e3), wheel(75e3)], [0.0; 2], ()).unwrap();
    let (mut lost, mut landed, mut in_flight, mut max_p, mut unconverged) =
        (0usize, 0usize, false, 0.0f32, 0usize);
    for n in 0..20_000 {
        // 1 mm at 100 Hz under wheel 0, 0.5 mm at 73 Hz under wheel 1
        let tt = n as f64 * DT;
        let r = [
            (1e-3 * (TAU * 100.0 * tt).sin()) as f32,
            (0.5e-3 * (TAU * 73.0 * tt).sin()) as f32,
        ];
        let s = c.step(r, ()).unwrap();
        unconverged += usize::from(!s.converged);
        for (k, p) in s.force_n.iter().enumerate() {
            assert!(p.is_finite() && *p >= 0.0, "step {n}");
            assert!(s.wheel_m[k].is_finite() && s.rail_m[k].is_finite());
            max_p = max_p.max(*p);
        }
        let flying = s.force_n[0] == 0.0;
        if flying {
            assert!(
                s.compression_m[0] <= 1e-9,
                "no force only without compression"
            );
        }
        lost += usize::from(flying && !in_flight);
        landed += usize::from(!flying && in_flight);
        in_flight = flying;
    }
    std::println!(
        "large roughness: {lost} losses of contact, {landed} landings, max P = {max_p:.0} N, {unconverged} unconverged steps"
    );
    assert!(lost >= 10 && landed >= 10);
    assert!(max_p < 20.0 * 75e3);
    assert_eq!(unconverged, 0);
}

#[test]
fn bad_inputs_are_rejected_and_keep_the_state() {
    let bytes = table_bytes(1, 0.0);
    let t = Table::from_bytes(bytes.as_slice()).unwrap();
    let k = Kernel::new(&t);
    let mut storage = State::<1, { 2 * L }, 0>::new(&k).unwrap();
    for (bad, field) in [
        (
            Wheel {
                unsprung_mass_kg: 0.0,
                ..wheel(1e4)
            },
            "unsprung_mass_kg",
        ),
        (
            Wheel {
                static_load_n: f32::NAN,
                ..wheel(1e4)
            },
            "static_load_n",
        ),
        (
            Wheel {
                hertz_n_per_m1_5: -1.0,
                ..wheel(1e4)
            },
            "hertz_n_per_m1_5",
        ),
    ] {
        assert!(
            matches!(Coupling::new(k, storage.view(), [bad], [0.0], ()), Err(ContactError::OutOfRange { wheel: 0, field: f, .. }) if f == field)
        );
    }
    assert_eq!(
        Coupling::new(k, storage.view(), [wheel(1e4)], [f32::NAN], ()).unwrap_err(),
        ContactError::NonFiniteRoughness { wheel: 0 }
    );
    let mut c = Coupling::new(k, storage.view(), [wheel(1e4)], [0.0], ()).unwrap();
    c.step([1e-6], ()).unwrap();
    let before = (
        c.forces_n(),
        c.wheel_displacement_m(),
        c.wheel_velocity_m_per_s(),
        c.steps(),
    );
    assert_eq!(
        c.step([f32::INFINITY], ()),
        Err(ContactError::NonFiniteRoughness { wheel: 0 })
    );
    assert_eq!(
        before,
        (
            c.forces_n(),
            c.wheel_displacement_m(),
            c.wheel_velocity_m_per_s(),
            c.steps()
        )
    );
    // the static state: at rest on δ0 above the static deflection
    let w = wheel(1e4);
    let d0 = f64::from(w.static_compression_m());
    assert!((9.0e10 * d0.powf(1.5) - 1e4).abs() < 1e4 * 1e-5);
    assert!((f64::from(w.contact_stiffness_n_per_m()) - 1.5 * 9.0e10 * d0.sqrt()).abs() < 1e3);
}
