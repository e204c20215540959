//! The free infinite Timoshenko rail: wavenumbers, point-force/moment Green's functions, transfer matrices.
//!
//! Harmonic time dependence `e^{i omega t}`. The state vector of a cross
//! section is `y = [w, theta, Q, M]` with shear force `Q = kappa mu S (w' -
//! theta)` and bending moment `M = E I theta'`; then `y' = A(omega) y` with
//!
//! ```text
//! w'     = Q / (kappa mu S) + theta
//! theta' = M / (E I)
//! Q'     = -m omega^2 w            (- f for a distributed load f)
//! M'     = -rho I omega^2 theta - Q
//! ```
//!
//! so a point force `F` makes `Q` jump by `-F` and a point moment `M0` makes
//! `M` jump by `-M0`.

use crate::model::track::Rail;
use nalgebra::{Matrix2, Matrix4, SMatrix};
use num_complex::Complex64;
use std::f64::consts::PI;

/// The rail as a Timoshenko beam (complex moduli when the rail has a loss factor).
#[derive(Debug, Clone, Copy)]
pub struct Beam {
    /// Shear stiffness `kappa mu S`, N.
    pub shear: Complex64,
    /// Bending stiffness `E I`, N m².
    pub bending: Complex64,
    /// Mass per length `m`, kg/m.
    pub mass: f64,
    /// Rotary inertia per length `rho I`, kg m.
    pub rotary: f64,
}

impl Beam {
    /// The beam of a rail (loss factor `eta` makes `E` and `mu` complex: `E (1 + i eta)`).
    pub fn new(rail: &Rail) -> Self {
        let loss = Complex64::new(1.0, rail.eta);
        Beam {
            shear: loss * (rail.kappa * rail.mu * rail.s),
            bending: loss * (rail.e * rail.i),
            mass: rail.m,
            rotary: rail.rho * rail.i,
        }
    }

    /// Shear cut-off frequency `sqrt(kappa mu S / (rho I)) / 2 pi`, Hz (above it both wave pairs propagate).
    pub fn cut_off_hz(&self) -> f64 {
        (self.shear.re / self.rotary).sqrt() / (2.0 * PI)
    }

    /// First bending frequency of a simply supported span of length `span_m` (the pinned-pinned mode), Hz.
    pub fn pinned_pinned_span_hz(&self, span_m: f64) -> f64 {
        // Dispersion relation with k = pi / span, a quadratic in omega^2; the lower root is bending.
        let (a, b) = (self.shear.re, self.bending.re);
        let k2 = (PI / span_m).powi(2);
        let qa = self.mass * self.rotary;
        let qb = (self.mass * b + a * self.rotary) * k2 + self.mass * a;
        let qc = a * b * k2 * k2;
        let disc = (qb * qb - 4.0 * qa * qc).sqrt();
        // Lower root without cancellation: 2c / (b + sqrt(disc)).
        let omega2 = 2.0 * qc / (qb + disc);
        omega2.sqrt() / (2.0 * PI)
    }

    /// The state matrix `A(omega)` of `y' = A y`.
    pub fn state_matrix(&self, omega: f64) -> Matrix4<Complex64> {
        let z = Complex64::from(0.0);
        let one = Complex64::from(1.0);
        let w2 = omega * omega;
        Matrix4::new(
            z,
            one,
            one / self.shear,
            z,
            z,
            z,
            z,
            one / self.bending,
            Complex64::from(-self.mass * w2),
            z,
            z,
            z,
            z,
            Complex64::from(-self.rotary * w2),
            -one,
            z,
        )
    }

    /// The two wave exponents `lambda` (`w ~ e^{lambda x}`) of waves that decay or travel towards `+x`.
    ///
    /// `Re lambda <= 0`; a purely propagating wave (no loss) gets `lambda = -i k`,
    /// `k > 0` (radiation condition for `e^{i omega t}`). The two roots of the
    /// dispersion relation in `lambda^2`, in no particular order.
    pub fn wave_exponents(&self, omega: f64) -> [Complex64; 2] {
        let (a, b) = (self.shear, self.bending);
        let w2 = omega * omega;
        // a b p^2 + (m w^2 b + a rho I w^2) p - m w^2 (a - rho I w^2) = 0, p = lambda^2.
        let qa = a * b;
        let qb = (b * self.mass + a * self.rotary) * w2;
        let qc = -(a - self.rotary * w2) * (self.mass * w2);
        let disc = (qb * qb - qa * qc * 4.0).sqrt();
        let q = if (qb + disc).norm() >= (qb - disc).norm() {
            -(qb + disc) / 2.0
        } else {
            -(qb - disc) / 2.0
        };
        let p1 = q / qa;
        let p2 = if q.norm() > 0.0 {
            qc / q
        } else {
            Complex64::from(0.0)
        };
        [outgoing(p1), outgoing(p2)]
    }

    /// Rotation/displacement ratio `theta / w` of the wave `e^{lambda x}`.
    fn wave_ratio(&self, omega: f64, lambda: Complex64) -> Complex64 {
        lambda + self.mass * omega * omega / (self.shear * lambda)
    }

    /// Green's matrix of the free beam at `x` (source at 0), `omega > 0`:
    /// `[[w/F, w/M0], [theta/F, theta/M0]]` in m/N, m/(N m), rad/N, rad/(N m).
    ///
    /// Returns `None` at `omega = 0` (the free infinite beam has no static
    /// solution) and exactly at the shear cut-off.
    pub fn green(&self, omega: f64, x: f64) -> Option<Matrix2<Complex64>> {
        if omega <= 0.0 {
            return None;
        }
        let [l1, l2] = self.wave_exponents(omega);
        if l1.norm() == 0.0 || l2.norm() == 0.0 {
            return None;
        }
        let r1 = self.wave_ratio(omega, l1);
        let r2 = self.wave_ratio(omega, l2);
        let xa = x.abs();
        let e1 = (l1 * xa).exp();
        let e2 = (l2 * xa).exp();
        // Force: theta(0+) = 0, w'(0+) = -F / (2 kappa mu S).
        let df = (l1 * r2 - l2 * r1) * self.shear * 2.0;
        let (f1, f2) = (-r2 / df, r1 / df);
        // Moment: w(0+) = 0, theta'(0+) = -M0 / (2 E I).
        let dm = (r1 * l1 - r2 * l2) * self.bending * 2.0;
        let m1 = -1.0 / dm;
        let w_f = f1 * e1 + f2 * e2;
        let t_f = r1 * f1 * e1 + r2 * f2 * e2;
        let w_m = m1 * (e1 - e2);
        let t_m = m1 * (r1 * e1 - r2 * e2);
        let s = if x < 0.0 { -1.0 } else { 1.0 };
        // Force: w even, theta odd. Moment: w odd, theta even.
        let g = Matrix2::new(w_f, w_m * s, t_f * s, t_m);
        g.iter().all(|z| z.is_finite()).then_some(g)
    }

    /// Transfer matrix `exp(A(omega) len)` of a rail segment of length `len_m` (any sign, any `omega >= 0`).
    ///
    /// Scaling and squaring of a Taylor series; the scaling comes from the
    /// wave exponents so that the series converges in a few terms, and the
    /// static case (`A` nilpotent) is exact.
    pub fn transfer(&self, omega: f64, len_m: f64) -> Matrix4<Complex64> {
        let [l1, l2] = self.wave_exponents(omega);
        let radius = l1.norm().max(l2.norm()) * len_m.abs();
        let squarings = if radius > 0.25 {
            (radius / 0.25).log2().ceil() as i32
        } else {
            0
        };
        let x = self.state_matrix(omega) * Complex64::from(len_m / 2f64.powi(squarings));
        let mut term = Matrix4::<Complex64>::identity();
        let mut sum = term;
        for n in 1..=24 {
            // Real scaling: a complex division per entry would dominate the cost.
            term = mul(&term, &x);
            let inv_n = 1.0 / n as f64;
            term.iter_mut().for_each(|z| *z *= inv_n);
            sum += term;
            if n >= 4 && term.norm() <= 1e-18 * sum.norm() {
                break;
            }
        }
        for _ in 0..squarings {
            sum = mul(&sum, &sum);
        }
        sum
    }
}

/// `a · b` of small complex matrices, skipping the zero entries of `b`
/// (10 of the state matrix's 16 entries are zero).
///
/// Why not nalgebra's `*`: for complex entries it runs a generic strided
/// loop that was a third of a table build in the test profile. The sums run
/// in nalgebra's order (column by column, `k` ascending), so for finite
/// entries the result equals nalgebra's product; only the sign of an exact
/// zero may differ (nalgebra multiplies by `1 + 0i` on the way), and a
/// non-finite entry of `a` against a zero of `b` is skipped instead of
/// giving NaN. The paper tables at 20 and 80 m/s are byte-identical.
pub(crate) fn mul<const R: usize, const K: usize, const C: usize>(
    a: &SMatrix<Complex64, R, K>,
    b: &SMatrix<Complex64, K, C>,
) -> SMatrix<Complex64, R, C> {
    let zero = Complex64::new(0.0, 0.0);
    let mut out = SMatrix::<Complex64, R, C>::from_element(zero);
    for (mut out_col, b_col) in out.column_iter_mut().zip(b.column_iter()) {
        for (a_col, &c) in a.column_iter().zip(b_col.iter()) {
            if c != zero {
                for (y, &x) in out_col.iter_mut().zip(a_col.iter()) {
                    *y += x * c;
                }
            }
        }
    }
    out
}

/// The root of `lambda^2 = p` that decays or radiates towards `+x`.
fn outgoing(p: Complex64) -> Complex64 {
    let l = -p.sqrt();
    if l.re.abs() <= 1e-12 * l.norm() && l.im > 0.0 {
        Complex64::new(l.re, -l.im)
    } else {
        l
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::track::Track;

    /// `mul` equals nalgebra's product (`==`: exact zeros equal whatever
    /// their sign) for every shape it is used with, with and without zero
    /// entries, complex and real-valued (fixed seed).
    #[test]
    fn mul_equals_nalgebras_product() {
        use rand::{Rng, SeedableRng};
        fn random<const R: usize, const C: usize>(
            rng: &mut rand_chacha::ChaCha8Rng,
            (zero_share, real): (f64, bool),
        ) -> SMatrix<Complex64, R, C> {
            SMatrix::from_fn(|_, _| {
                if rng.random::<f64>() < zero_share {
                    Complex64::new(0.0, 0.0)
                } else {
                    let im = if real {
                        0.0
                    } else {
                        rng.random_range(-1e-3..1e-3)
                    };
                    Complex64::new(rng.random_range(-1e3..1e3), im)
                }
            })
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for case in 0..200 {
            // zero shares 0, 1/4, 1/2, 3/4; real-valued (an undamped rail) every other time
            let share = (f64::from(case % 4) / 4.0, case % 8 >= 4);
            let a: Matrix4<Complex64> = random(&mut rng, share);
            let b: Matrix4<Complex64> = random(&mut rng, share);
            assert_eq!(mul(&a, &b), a * b, "4x4 case {case}");
            let b2: SMatrix<Complex64, 4, 2> = random(&mut rng, share);
            assert_eq!(mul(&a, &b2), a * b2, "4x2 case {case}");
            let r: SMatrix<Complex64, 1, 4> = random(&mut rng, share);
            assert_eq!(mul(&r, &b), r * b, "1x4 case {case}");
            assert_eq!(mul(&r, &b2), r * b2, "1x4 by 4x2 case {case}");
            let v: SMatrix<Complex64, 2, 1> = random(&mut rng, share);
            assert_eq!(mul(&b2, &v), b2 * v, "4x2 by 2 case {case}");
        }
        let b = paper_beam();
        let x = b.state_matrix(2.0 * PI * 1067.0) * Complex64::from(0.01);
        let t = b.transfer(2.0 * PI * 900.0, 0.3);
        assert_eq!(mul(&t, &x), t * x);
    }

    fn paper_beam() -> Beam {
        Beam::new(&Track::paper().rail)
    }

    /// Second derivative by a 4th-order central difference.
    fn d2(f: &dyn Fn(f64) -> Complex64, x: f64, h: f64) -> Complex64 {
        (-f(x + 2.0 * h) + f(x + h) * 16.0 - f(x) * 30.0 + f(x - h) * 16.0 - f(x - 2.0 * h))
            / (12.0 * h * h)
    }

    fn d1(f: &dyn Fn(f64) -> Complex64, x: f64, h: f64) -> Complex64 {
        (-f(x + 2.0 * h) + f(x + h) * 8.0 - f(x - h) * 8.0 + f(x - 2.0 * h)) / (12.0 * h)
    }

    #[test]
    fn green_satisfies_the_odes_away_from_the_source() {
        let b = paper_beam();
        for f_hz in [20.0, 800.0, 3000.0, 8000.0] {
            let w = 2.0 * PI * f_hz;
            for col in 0..2 {
                let gw = |x: f64| b.green(w, x).unwrap()[(0, col)];
                let gt = |x: f64| b.green(w, x).unwrap()[(1, col)];
                for x in [-0.7, -0.2, 0.15, 0.9] {
                    let h = 1e-3;
                    let r1 = -b.mass * w * w * gw(x) - b.shear * (d2(&gw, x, h) - d1(&gt, x, h));
                    let r2 = -b.rotary * w * w * gt(x)
                        - b.bending * d2(&gt, x, h)
                        - b.shear * (d1(&gw, x, h) - gt(x));
                    let scale = b.mass * w * w * gw(x).norm() + b.shear.norm() * gt(x).norm();
                    assert!(r1.norm() < 1e-6 * scale, "eq1 f={f_hz} col={col} x={x}");
                    assert!(
                        r2.norm() < 1e-6 * (b.shear.norm() * gw(x).norm() * 10.0 + scale),
                        "eq2 f={f_hz} col={col} x={x}"
                    );
                }
            }
        }
    }

    #[test]
    fn green_has_the_right_jumps_at_the_source() {
        let b = paper_beam();
        let w = 2.0 * PI * 500.0;
        let e = 1e-7;
        let g = |x: f64| b.green(w, x).unwrap();
        let state = |x: f64, col: usize| {
            // [w, theta, Q, M] from one-sided differences just off the source.
            let h = 1e-5 * x.signum();
            let wv = g(x)[(0, col)];
            let th = g(x)[(1, col)];
            let wp = (g(x + h)[(0, col)] - g(x)[(0, col)]) / h;
            let tp = (g(x + h)[(1, col)] - g(x)[(1, col)]) / h;
            [wv, th, b.shear * (wp - th), b.bending * tp]
        };
        let (fr, fl) = (state(e, 0), state(-e, 0));
        assert!((fr[0] - fl[0]).norm() < 1e-6 * fr[0].norm());
        assert!(
            (fr[2] - fl[2] + 1.0).norm() < 1e-3,
            "shear jump {}",
            fr[2] - fl[2]
        );
        assert!((fr[3] - fl[3]).norm() < 1e-3);
        let (mr, ml) = (state(e, 1), state(-e, 1));
        assert!((mr[1] - ml[1]).norm() < 1e-6 * mr[1].norm());
        assert!(
            (mr[3] - ml[3] + 1.0).norm() < 1e-3,
            "moment jump {}",
            mr[3] - ml[3]
        );
        assert!((mr[2] - ml[2]).norm() < 1e-3);
    }

    #[test]
    fn green_is_reciprocal() {
        let b = paper_beam();
        let w = 2.0 * PI * 1200.0;
        for x in [0.1, 0.45, 1.3] {
            // rotation at x due to a force at 0 = displacement at 0 due to a moment at x.
            let t_f = b.green(w, x).unwrap()[(1, 0)];
            let w_m = b.green(w, -x).unwrap()[(0, 1)];
            assert!((t_f - w_m).norm() < 1e-12 * t_f.norm(), "{t_f} {w_m}");
        }
    }

    #[test]
    fn tends_to_euler_bernoulli_at_low_frequency() {
        let b = paper_beam();
        for f_hz in [1.0, 5.0, 20.0] {
            let w = 2.0 * PI * f_hz;
            let k = (b.mass * w * w / b.bending.re).powf(0.25);
            let eb = |x: f64| {
                let c = -1.0 / (4.0 * b.bending.re * k.powi(3));
                (Complex64::new(0.0, 1.0) * (Complex64::new(0.0, -k * x.abs())).exp()
                    + (-k * x.abs()).exp())
                    * c
            };
            for x in [0.0, 0.5, 2.0] {
                let t = b.green(w, x).unwrap()[(0, 0)];
                let e = (t - eb(x)).norm() / eb(0.0).norm();
                // Shear and rotary inertia correct Euler-Bernoulli by O(k^2 EI / kappa mu S).
                let shear = k * k * b.bending.re / b.shear.re;
                assert!(e < 2.0 * shear, "f={f_hz} x={x}: {e:e} vs {shear:e}");
            }
        }
    }

    #[test]
    fn transfer_propagates_the_green_function() {
        let b = paper_beam();
        for f_hz in [0.5, 300.0, 1074.0, 6000.0, 40e3] {
            let w = 2.0 * PI * f_hz;
            let g = |x: f64| b.green(w, x).unwrap();
            let state = |x: f64| {
                let h = 1e-6;
                let gx = g(x)[(0, 0)];
                let th = g(x)[(1, 0)];
                let wp = (g(x + h)[(0, 0)] - g(x - h)[(0, 0)]) / (2.0 * h);
                let tp = (g(x + h)[(1, 0)] - g(x - h)[(1, 0)]) / (2.0 * h);
                nalgebra::Vector4::new(gx, th, b.shear * (wp - th), b.bending * tp)
            };
            let (x0, len) = (0.2, 0.37);
            let y1 = b.transfer(w, len) * state(x0);
            let y_exact = state(x0 + len);
            for i in 0..2 {
                let e = (y1[i] - y_exact[i]).norm() / y_exact[i].norm();
                assert!(e < 1e-5, "f={f_hz} comp {i}: {e:e}");
            }
        }
    }

    #[test]
    fn transfer_is_a_group() {
        let b = paper_beam();
        for f_hz in [0.0, 50.0, 2000.0, 30e3] {
            let w = 2.0 * PI * f_hz;
            let t = b.transfer(w, 0.6);
            let t2 = b.transfer(w, 0.25) * b.transfer(w, 0.35);
            assert!((t - t2).norm() < 1e-10 * t.norm(), "f={f_hz}");
            // Compare in balanced units (m, rad, N / (EI/m^2), N m / (EI/m)) so all entries count.
            let scale = [1.0, 1.0, b.bending.re, b.bending.re];
            let id = b.transfer(w, 0.6) * b.transfer(w, -0.6);
            for i in 0..4 {
                for j in 0..4 {
                    let e = (id[(i, j)] - if i == j { 1.0 } else { 0.0 }) * scale[j] / scale[i];
                    assert!(e.norm() < 1e-9, "f={f_hz} ({i},{j}): {e}");
                }
            }
        }
    }

    #[test]
    fn pinned_pinned_span_of_the_paper_rail() {
        let b = paper_beam();
        let f = b.pinned_pinned_span_hz(0.6);
        // Euler-Bernoulli would give 1427 Hz; shear and rotary inertia lower it.
        assert!((1060.0..1085.0).contains(&f), "{f}");
        let eb = (PI / 0.6).powi(2) * (b.bending.re / b.mass).sqrt() / (2.0 * PI);
        assert!(f < eb);
        assert!((b.cut_off_hz() - 5130.0).abs() < 5.0, "{}", b.cut_off_hz());
    }
}
